"""Evolved robots join a team: a modular body's measured gait as a capabilities record.

:func:`evolved_capabilities` loads a genome — the best body of a ``locomotion`` or
``ecosystem`` run directory, picked by individual id, or a genome JSON file — rolls it out in
pybullet with its own brain (the rollout of :func:`modules.simulate`, same control rate and
settling time) and returns an :class:`agents.capabilities.Capabilities` whose locomotion is
*measured*: ``speed`` (m/s, forward speed of the head after settling, exactly
:func:`modules.simulate`'s figure) and ``energy_per_m`` (J/m) from the joints' work.
``agents`` never sees the genome: the record is plain numbers (plus its origin for reports).

Individual ids:

- ``locomotion`` runs (``final`` records of ``metrics.jsonl``): ``"best"`` (fastest final over
  methods and seeds), a method name (``"coevolution"``; the fastest seed of it),
  ``"<method>:<seed>"``, or a genome hash;
- ``ecosystem`` runs (``birth`` events with ``id`` and ``genome``): an individual ``id``
  (integer or its text), or ``"best"`` — the born robot whose ``school`` record reports the
  highest fitness after its ``move`` stage (forward speed, m/s), else an error asking for an id.

Energy (choice; the modules' simulator has no energy model): the mechanical power of the
joints ``Σ |τ_k ω_k|`` (N m × rad/s, the applied motor torque and joint velocity read every
control step) integrated over the measuring window (after ``settle``), divided by a drive
efficiency ``efficiency`` (0.5, a small geared servo), plus ``idle_w`` per module of
electronics (0.2 W), divided by the distance walked. A body that does not walk forward
(speed <= 0) cannot be a team member: a clear error says so.

Terrain: the flat figures come from a rollout on the plane; the rough figures
(``rough_speed``, ``rough_energy_per_m``) from the same rollout, same brain, same energy model,
on the heightfield of :mod:`modules.terrain` (:data:`ROUGH`: 2 cm RMS bumps about one module
wide, the body built on a flat start pad just larger than its reach, :func:`rough_terrain_for`),
pooled over the terrain seeds :data:`ROUGH_SEEDS` (one heightfield is one sample of the ground;
the walker's speed on single seeds varies by some ±20 %). Which terrain a robot *may* cross is
still the config's (default ``["flat", "rough"]`` for legged bodies); a robot allowed rough
ground whose measured rough speed is <= 0 loses ``"rough"`` (the origin says why): measured,
it cannot cross it.
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np

from agents.capabilities import Capabilities, Locomotion, Sensing
from agents.skill_registry import MissingRunError
from modules.genome import Genome, InvalidGenome
from modules.terrain import RoughTerrain

__all__ = ["load_genome", "measure_gait", "evolved_capabilities", "GaitFigures", "ROUGH", "ROUGH_SEEDS",
           "body_reach", "rough_terrain_for"]

EFFICIENCY = 0.5
IDLE_W_PER_MODULE = 0.2
#: the heightfield of the rough-terrain rollout (2 cm RMS bumps one module wide, seed 0, a flat
#: start pad of 0.35 m radius at the origin; :mod:`modules.terrain`)
ROUGH = RoughTerrain()
#: terrain seeds an evolved robot's rough figures are pooled over
ROUGH_SEEDS = (0, 1, 2)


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


class GaitFigures(dict):
    """speed (m/s), distance_m (m), seconds measured (s), mechanical_j, energy_j, energy_per_m
    (J/m; inf when it did not move forward), terrain ("flat" or "rough")."""


def body_reach(genome: Genome) -> float:
    """Horizontal reach (m) of ``genome``'s rest pose from its head's centre: the farthest
    module cell centre plus a module's half diagonal (the start pad must hold the whole body)."""
    from modules.genome import layout
    from modules.parts import CELL

    cells = np.array([p.cell for p in layout(genome)], dtype=float)
    return float(np.hypot(cells[:, 0], cells[:, 1]).max() * CELL + CELL / math.sqrt(2))


def rough_terrain_for(genome: Genome, seed: int = 0, base: RoughTerrain | None = None) -> RoughTerrain:
    """The heightfield a rough rollout of ``genome`` runs on: ``base`` (default :data:`ROUGH`)
    with terrain seed ``seed`` and a start pad at least the body's reach (:func:`body_reach`)
    plus 5 cm, so the body is built on level ground and meets the bumps as soon as it walks."""
    base = ROUGH if base is None else base
    return replace(base, seed=int(seed), pad_radius_m=max(base.pad_radius_m, body_reach(genome) + 0.05))


def _rollout(genome: Genome, world, seconds: float, control_hz: float, settle: float) -> tuple[float, float, float]:
    """One rollout in ``world``: (forward distance after settling m, measured time s, joint work J)."""
    import pybullet as pb

    from modules.brain import BrainBatch, sensor_inputs
    from modules.parts import HEAD
    from modules.phenotype import apply_targets, build, head_poses, joint_states, read_ranges, remove

    robot = build(genome, world)
    steps_per_ctrl = max(1, int(round(1.0 / (control_hz * world.time_step))))
    ctrl_dt = steps_per_ctrl * world.time_step
    n_ctrl = int(round(seconds / ctrl_dt))
    settle_k = int(round(settle / ctrl_dt))
    brains = BrainBatch([genome], ctrl_dt)
    start = np.array(robot.start)
    x_settle = 0.0
    work = 0.0
    for k in range(n_ctrl):
        pos, rot = head_poses([robot])
        ranges = read_ranges([robot], (pos, rot))
        targets = brains.step(sensor_inputs(ranges, rot, HEAD.sensor_range))
        if robot.joints:
            apply_targets(robot, targets[0, : robot.num_dof], joint_states(robot)[0])
        world.step(steps_per_ctrl)
        if robot.joints and k >= settle_k:
            st = pb.getJointStates(robot.body, robot.joints, physicsClientId=world.client)
            work += sum(abs(s[1] * s[3]) for s in st) * ctrl_dt
        if k + 1 == settle_k:
            x_settle = float(head_poses([robot])[0][0, 0] - start[0])
    final = head_poses([robot])[0][0]
    dur = n_ctrl * ctrl_dt - settle_k * ctrl_dt
    dist = float(final[0] - start[0] - x_settle)
    if not math.isfinite(dist) or np.abs(final - start).max() > 50.0:
        raise ValueError(f"genome {genome.hash()}: the rollout blew up (physics)")
    remove(robot)
    return dist, dur, work


def measure_gait(genome: Genome, seconds: float = 3.0, *, control_hz: float = 60.0, settle: float = 0.5,
                 efficiency: float = EFFICIENCY, idle_w_per_module: float = IDLE_W_PER_MODULE,
                 terrain: str = "flat", rough: RoughTerrain | None = None,
                 rough_seeds: tuple[int, ...] = (0,)) -> GaitFigures:
    """Roll ``genome`` out (as :func:`modules.simulate` does) and measure its speed and the
    energy it spends per metre (see module docstring).

    ``terrain="flat"``: one rollout on the plane. ``terrain="rough"``: one rollout per seed of
    ``rough_seeds`` on the heightfield ``rough`` (default :func:`rough_terrain_for` the body:
    :data:`ROUGH` with a start pad that holds it) re-seeded with that seed, pooled: speed =
    total forward distance / total measured time, energy_per_m = total energy / total distance
    (``per_seed_speed`` lists each rollout's speed)."""
    from modules.phenotype import World

    if not seconds > 0 or not 0 <= settle < seconds:
        raise ValueError(f"need seconds > 0 and 0 <= settle < seconds, got {seconds}, {settle}")
    if terrain not in ("flat", "rough"):
        raise ValueError(f"terrain must be 'flat' or 'rough', got {terrain!r}")
    if rough is not None and terrain != "rough":
        raise ValueError("a rough terrain spec was given for a flat rollout (pass terrain='rough')")
    seeds = tuple(rough_seeds) if terrain == "rough" else (None,)
    if not seeds:
        raise ValueError("rough_seeds must name at least one terrain seed")
    dists, durs, works = [], [], []
    for sd in seeds:
        spec = None
        if sd is not None:
            spec = rough_terrain_for(genome, sd) if rough is None else replace(rough, seed=int(sd))
        world = World(terrain=spec)
        try:
            d, t, w = _rollout(genome, world, seconds, control_hz, settle)
        finally:
            world.close()
        dists.append(d); durs.append(t); works.append(w)
    dist, dur, work = float(sum(dists)), float(sum(durs)), float(sum(works))
    energy = work / efficiency + idle_w_per_module * genome.num_modules * dur
    out = GaitFigures(speed=dist / dur, distance_m=dist, seconds=dur, mechanical_j=work, energy_j=energy,
                      energy_per_m=energy / dist if dist > 0 else math.inf, terrain=terrain)
    if terrain == "rough":
        out["per_seed_speed"] = [d / t for d, t in zip(dists, durs)]
        out["terrain_seeds"] = list(seeds)
    return out


def evolved_capabilities(name: str, position, *, run: str | Path | None = None, individual: str | int = "best",
                         genome: str | Path | None = None, terrain=("flat", "rough"), sensor_range: float = 2.0,
                         footprint: float = 0.5, payload: float = 1.0, battery: float = math.inf,
                         cost_per_s: float = 1.0, seconds: float = 3.0, control_hz: float = 60.0,
                         settle: float = 0.5, rough_seeds: tuple[int, ...] = ROUGH_SEEDS) -> Capabilities:
    """The capabilities record of an evolved robot (``run`` + ``individual``, or a ``genome``
    JSON file), with speed and energy per metre measured from its own gait on flat ground and,
    when ``terrain`` names ``"rough"``, on the heightfield (pooled over ``rough_seeds``; see
    module docstring); the other capabilities (sensing, payload) come from the arguments."""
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
    gait = measure_gait(g, seconds, control_hz=control_hz, settle=settle)
    if not gait["speed"] > 0:
        raise ValueError(f"evolved robot {name!r} (genome {g.hash()}) does not walk forward: measured speed "
                         f"{gait['speed']:.4f} m/s")
    origin = {**origin, "measured_speed": f"{gait['speed']:.6g}", "modules": str(g.num_modules)}
    kinds = set(terrain)
    rough_speed = rough_epm = None
    if "rough" in kinds:
        rg = measure_gait(g, seconds, control_hz=control_hz, settle=settle, terrain="rough",
                          rough_seeds=tuple(rough_seeds))
        origin["measured_rough_speed"] = f"{rg['speed']:.6g}"
        origin["rough_terrain_seeds"] = ",".join(str(x) for x in rg["terrain_seeds"])
        if rg["speed"] > 0:
            rough_speed, rough_epm = rg["speed"], rg["energy_per_m"]
        else:                          # measured: it does not make headway on rough ground
            kinds.discard("rough")
            origin["rough"] = "no forward progress on the heightfield: cannot cross rough terrain"
    return Capabilities(name=name, position=tuple(position),
                        locomotion=Locomotion(gait["speed"], gait["energy_per_m"], frozenset(kinds),
                                              rough_speed=rough_speed, rough_energy_per_m=rough_epm),
                        sensing=Sensing(sensor_range, footprint), payload_kg=payload, battery_j=battery,
                        cost_per_s=cost_per_s, origin=tuple(origin.items()))
