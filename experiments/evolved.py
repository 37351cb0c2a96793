"""Evolved robots join a team from a run's records: which genome, then its measured record.

:func:`load_genome` reads a genome from a run directory — the best body of a ``locomotion``
or ``ecosystem`` run, picked by individual id — and :func:`evolved_capabilities` takes that
genome (or a genome JSON file) to :func:`ecosystem.walker_capabilities`, which measures its
gait on flat and rough ground (:func:`modules.gait.measure_gait`; the energy model and the
terrain are described there) and returns the robot's :class:`agents.Robot` record. This module
only reads run logs; the simulation and the conversion live in the library.

Individual ids:

- ``locomotion`` runs (``final`` records of ``metrics.jsonl``): ``"best"`` (fastest final over
  methods and seeds), a method name (``"coevolution"``; the fastest seed of it),
  ``"<method>:<seed>"``, or a genome hash;
- ``ecosystem`` runs (``birth`` events with ``id`` and ``genome``): an individual ``id``
  (integer or its text), or ``"best"`` — the born robot whose ``school`` record reports the
  highest fitness after its ``move`` stage (forward speed, m/s), else an error asking for an id.
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

from agents.robot import Robot
from agents.skill_registry import MissingRunError
from ecosystem.capabilities import walker_capabilities
from modules.gait import ROUGH_SEEDS
from modules.genome import Genome, InvalidGenome

__all__ = ["load_genome", "evolved_capabilities"]


def _read_records(run: Path) -> list[dict]:
    p = run / "metrics.jsonl"
    if not p.is_file():
        raise MissingRunError(f"run directory {str(run)!r} has no metrics.jsonl")
    out = []
    with p.open() as f:
        for line in f:
            line = line.strip()
            if line:
                out.append(json.loads(line))
    return out


def _run_kind(run: Path) -> str:
    if not run.is_dir():
        raise MissingRunError(f"run directory {str(run)!r} does not exist")
    cp = run / "config.toml"
    if not cp.is_file():
        raise MissingRunError(f"{str(run)!r} is not a run directory (no config.toml)")
    kind = tomllib.loads(cp.read_text()).get("kind")
    if kind not in ("locomotion", "ecosystem"):
        raise ValueError(f"{str(run)!r} is a {kind!r} run; evolved robots come from 'locomotion' or 'ecosystem' runs")
    return kind


def load_genome(run: str | Path, individual: str | int = "best") -> tuple[Genome, dict]:
    """The genome of ``individual`` in run directory ``run`` and where it came from (see module
    docstring for the ids). Clear errors for a missing run or an unknown individual."""
    run = Path(run)
    kind = _run_kind(run)
    recs = _read_records(run)
    ind = str(individual)
    if kind == "locomotion":
        finals = [r for r in recs if r.get("final") and "best_genome" in r]
        if not finals:
            raise ValueError(f"locomotion run {str(run)!r} has no final records (is it finished?)")
        methods = sorted({r["method"] for r in finals})
        if ind == "best":
            pick = max(finals, key=lambda r: r["best_speed"])
        elif ind in methods:
            pick = max((r for r in finals if r["method"] == ind), key=lambda r: r["best_speed"])
        elif ":" in ind and ind.split(":")[0] in methods:
            m, s = ind.split(":", 1)
            sel = [r for r in finals if r["method"] == m and str(r.get("seed")) == s]
            if not sel:
                raise ValueError(f"locomotion run {str(run)!r}: no seed {s!r} for method {m!r}; seeds: "
                                 f"{sorted({str(r.get('seed')) for r in finals if r['method'] == m})}")
            pick = sel[0]
        else:
            by_hash = [r for r in finals if Genome.from_json(r["best_genome"]).hash() == ind]
            if not by_hash:
                raise ValueError(f"locomotion run {str(run)!r} has no individual {ind!r}; allowed: 'best', "
                                 f"a method {methods}, '<method>:<seed>', or a best genome's hash")
            pick = by_hash[0]
        g = Genome.from_json(pick["best_genome"])
        return g, {"run": str(run), "kind": kind, "individual": ind, "method": pick["method"],
                   "seed": str(pick.get("seed")), "logged_speed": f"{pick['best_speed']:.6g}", "hash": g.hash()}
    births = {str(r["id"]): r for r in recs if r.get("event") == "birth" and "genome" in r}
    if not births:
        raise ValueError(f"ecosystem run {str(run)!r} has no birth records with genomes")
    if ind == "best":
        school = {}
        for r in recs:
            if r.get("event") == "school" and str(r.get("id")) in births:
                stages = [st for st in r.get("stages", []) if isinstance(st, dict)]
                move = [st["after"] for st in stages if st.get("stage") == "move" and "after" in st]
                if move:
                    school[str(r["id"])] = float(move[-1])
        if not school:
            raise ValueError(f"ecosystem run {str(run)!r}: no school fitness to rank individuals; "
                             f"name an id (e.g. {sorted(births, key=lambda s: (len(s), s))[:5]})")
        ind = max(school, key=lambda k: (school[k], k))
    if ind not in births:
        raise ValueError(f"ecosystem run {str(run)!r} has no individual {ind!r}; "
                         f"{len(births)} born, ids like {sorted(births, key=lambda s: (len(s), s))[:5]}")
    g = Genome.from_json(births[ind]["genome"])
    return g, {"run": str(run), "kind": kind, "individual": ind, "hash": g.hash()}


def evolved_capabilities(name: str, position, *, run: str | Path | None = None, individual: str | int = "best",
                         genome: str | Path | None = None, terrain=("flat", "rough"), sensor_range: float = 2.0,
                         footprint: float = 0.5, payload: float = 1.0, battery: float = math.inf,
                         cost_per_s: float = 1.0, seconds: float = 3.0, control_hz: float = 60.0,
                         settle: float = 0.5, rough_seeds: tuple[int, ...] = ROUGH_SEEDS) -> Robot:
    """The capabilities record of an evolved robot (``run`` + ``individual``, or a ``genome``
    JSON file), with speed and energy per metre measured from its own gait on flat ground and,
    when ``terrain`` names ``"rough"``, on the heightfield (pooled over ``rough_seeds``; see
    :func:`ecosystem.walker_capabilities`); the other capabilities (sensing, payload) come from
    the arguments."""
    if (run is None) == (genome is None):
        raise ValueError("an evolved robot needs exactly one of run (with individual) or genome (a JSON file)")
    if run is not None:
        g, origin = load_genome(run, individual)
    else:
        p = Path(genome)
        if not p.is_file():
            raise MissingRunError(f"evolved robot {name!r}: genome file {str(p)!r} does not exist")
        try:
            g = Genome.from_json(p.read_text())
        except (InvalidGenome, ValueError) as e:
            raise ValueError(f"evolved robot {name!r}: {str(p)!r} is not a valid genome: {e}") from None
        origin = {"genome": p.name, "hash": g.hash()}
    return walker_capabilities(name, position, g, origin, terrain=terrain, sensor_range=sensor_range,
                               footprint=footprint, payload=payload, battery=battery, cost_per_s=cost_per_s,
                               seconds=seconds, control_hz=control_hz, settle=settle, rough_seeds=rough_seeds)
