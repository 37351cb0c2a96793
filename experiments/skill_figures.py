"""Regenerate the bundled skill figures (``agents/data/skill_figures.json``) in one command.

Usage::

    python -m experiments.skill_figures [--out agents/data/skill_figures.json] [--trials 100]
                                        [--runs runs/skill_figures] [--variant SKILL:VARIANT]...
    make skill-figures

For every variant in :data:`VARIANTS` the measuring kind is run through the normal runner
(:func:`experiments.runner.start`, one seed, a fresh run directory under ``--runs``) with the
kind's **schema defaults** plus the variant's overrides — never a bundled config, so the file
always reflects the kinds' current defaults — and the figures are read from the run's
per-trial records (``metrics.jsonl``):

- ``pose_estimation:default`` — the ``pose`` kind with only ``evopose`` and tracking off;
  ``static.trials`` is raised until the static grid (models x noise x missing x false
  positives) holds at least ``--trials`` solves. One use = one solve; its time and its compute
  time are the solve's wall time.
- ``bin_picking:default`` — the ``binpick`` kind with ``task.trials_per_shape`` raised until
  shapes x clutter levels x trials >= ``--trials`` (20 per shape for the five shapes).
- ``bin_picking:coarse`` — the same with coarse vision (a bin of 8, PPF sampling step 0.12,
  8 angle bins, 6 calibration pairs): a cheaper, less reliable set-up.

Per variant the file holds ``success_rate``, ``ci95`` (Wilson 95 % interval of the success
rate), ``time_per_use_s`` (mean per attempt; bin picking: the vision host's compute wall time
plus the simulated arm motion, as the kind's ``mean_pick_s``), ``time_per_use_s_ci95`` (mean
± 1.96 sd / sqrt(n) over trials, sd with n - 1), ``compute_s`` (mean compute wall time per
attempt: pose, the solve; bin picking, capture + pre-processing + matching + planning, without
the arm motion, which a mission adds from its own trajectory) with ``compute_s_ci95``,
``trials`` and ``source`` (kind, run name, resolved config as JSON, ``skill_settings`` — the
skill's own defaults that the config does not name, see :func:`skill_settings` — git commit,
run start, date). Top level: ``produced_by`` (the exact command), ``machine``, ``date``,
``trials_requested``. The format stays readable by
:func:`agents.skill_registry.load_figures_file`.

Choices: one seed per variant (the trials within a run are independent draws of scene and
solver seed; more seeds would only add calibrations). Wall-clock figures depend on the machine
and its load; ``machine`` says where they were measured. :func:`expected_config` rebuilds the
config a variant would be run with today; ``tests/agents/test_skill_figures_file.py`` compares
it (and :func:`skill_settings`) with what the shipped file stores, so a changed default of the
kind or of the skill fails the tests until the file is regenerated.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import os
import platform
import shlex
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from agents.skill_registry import BUNDLED_FIGURES, figure_from_run, skill_spec

__all__ = ["Variant", "VARIANTS", "Z95", "wilson_interval", "mean_interval", "variant_sets", "expected_config",
           "config_json", "skill_settings", "measure", "figures_from_run", "stale_fields", "main"]

#: the two-sided 95 % normal quantile
Z95 = 1.959963984540054

#: keys of a resolved config that do not change what is measured
IGNORED_KEYS = ("description",)


@dataclass(frozen=True)
class Variant:
    """One measured set-up: ``skill`` and ``variant`` name the entry in the figures file,
    ``kind`` the measuring kind, ``sets`` the ``--set`` overrides on the kind's defaults."""

    skill: str
    variant: str
    kind: str
    sets: tuple[str, ...] = ()

    @property
    def key(self) -> str:
        return f"{self.skill}:{self.variant}"


VARIANTS: tuple[Variant, ...] = (
    Variant("pose_estimation", "default", "pose", ('methods=["evopose"]', "tracking.enabled=false")),
    Variant("bin_picking", "default", "binpick", ()),
    Variant("bin_picking", "coarse", "binpick",
            ("task.clutter=[8]", "vision.sampling_step=0.12", "vision.angle_bins=8", "calibration.pairs=6")),
)


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (successes of n), clipped to [0, 1]."""
    if n <= 0:
        return (0.0, 1.0)
    p = successes / n
    d = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / d
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (max(0.0, centre - half), min(1.0, centre + half))


def mean_interval(xs: list[float], z: float = Z95) -> tuple[float, float, float]:
    """(mean, lo, hi): mean ± z * sd / sqrt(n), sd with n - 1 (0 for a single value)."""
    n = len(xs)
    if n == 0:
        raise ValueError("no values")
    m = sum(xs) / n
    sd = math.sqrt(sum((x - m) ** 2 for x in xs) / (n - 1)) if n > 1 else 0.0
    h = z * sd / math.sqrt(n)
    return m, m - h, m + h


def _trials_sets(v: Variant, trials: int, schema=None) -> list[str]:
    """The override that makes the variant's run hold at least ``trials`` attempts."""
    from experiments.config import apply_overrides, validate

    data = apply_overrides({"kind": v.kind}, list(v.sets))
    if schema is None:
        cfg = validate(data, v.key)[1]
    else:
        cfg = schema.model_validate(data)
    if v.kind == "pose":
        st = cfg.static
        cells = len(st.models) * len(st.noise_px) * len(st.missing_rate) * len(st.false_positive_rate)
        return [f"static.trials={math.ceil(trials / cells)}"]
    if v.kind == "binpick":
        per = len(cfg.task.shapes) * len(cfg.task.clutter)
        return [f"task.trials_per_shape={math.ceil(trials / per)}"]
    raise ValueError(f"no trial count rule for kind {v.kind!r}")


def variant_sets(v: Variant, trials: int, schema=None) -> list[str]:
    """All ``--set`` overrides of the variant at ``trials`` attempts."""
    return [*v.sets, *_trials_sets(v, trials, schema)]


def expected_config(v: Variant, trials: int, schema=None):
    """The validated config the command runs for ``v`` today: the kind's schema defaults
    (``schema`` overrides the registered one, for tests) plus the variant's overrides."""
    from experiments.config import apply_overrides, validate

    data = apply_overrides({"kind": v.kind}, variant_sets(v, trials, schema))
    if schema is None:
        return validate(data, v.key)[1]
    return schema.model_validate(data)


def expected_config_from(v: Variant, data: Mapping[str, Any]):
    """A stored (resolved) config of variant ``v``'s kind, validated again."""
    from experiments.config import validate

    return validate(dict(data), v.key)[1]


def config_json(cfg) -> str:
    """A resolved config as the figures file stores it: the run's ``config.toml`` as compact,
    key-sorted JSON (the same text the runner writes, read back)."""
    from experiments.config import to_toml

    return json.dumps(tomllib.loads(to_toml(cfg)), sort_keys=True, separators=(",", ":"))


def skill_settings(v: Variant, cfg) -> dict:
    """The skill's own settings that the kind's config does not name but the measurement
    depends on: for ``pose``, the :class:`~agents.skills.evopose.EvoPoseConfig` the kind builds
    for ``evopose`` (its defaults plus the config's ``pop_size`` and ``budget``); for
    ``binpick``, the keyword defaults of :class:`~agents.skills.bin_picking.BinPickingSkill`
    that the kind leaves alone (voxel, floor margin, gripper opening)."""
    import dataclasses
    import inspect

    if v.kind == "pose":
        from agents.skills.evopose import EvoPoseConfig

        d = dataclasses.asdict(EvoPoseConfig(pop_size=cfg.pop_size, budget=cfg.budget))
    elif v.kind == "binpick":
        from agents.skills.bin_picking import BinPickingSkill

        named = {"sampling_step", "distance_step", "angle_bins", "model_points", "seed"}
        d = {k: p.default for k, p in inspect.signature(BinPickingSkill.__init__).parameters.items()
             if p.kind is inspect.Parameter.KEYWORD_ONLY and k not in named}
    else:
        d = {}
    return json.loads(json.dumps(d, sort_keys=True))


def _flatten(d: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(d, Mapping):
        out: dict[str, Any] = {}
        for k, x in d.items():
            out.update(_flatten(x, f"{prefix}{k}."))
        return out
    return {prefix[:-1]: d}


def stale_fields(stored: str | Mapping[str, Any], expected: str | Mapping[str, Any]) -> list[str]:
    """Config keys (dotted) whose stored value differs from today's, as ``key: stored -> now``
    lines; keys in :data:`IGNORED_KEYS` are skipped. Empty when the file is current."""
    a = _flatten(json.loads(stored) if isinstance(stored, str) else stored)
    b = _flatten(json.loads(expected) if isinstance(expected, str) else expected)
    out = []
    for k in sorted(set(a) | set(b)):
        if k.split(".")[0] in IGNORED_KEYS:
            continue
        if a.get(k, "<missing>") != b.get(k, "<missing>"):
            out.append(f"{k}: {a.get(k, '<missing>')!r} -> {b.get(k, '<missing>')!r}")
    return out


def _records(run: Path) -> list[dict]:
    with open(run / "metrics.jsonl", encoding="utf-8") as f:
        return [json.loads(line) for line in f if line.strip()]


def _r(x: float) -> float:
    return float(f"{x:.6g}")


def figures_from_run(v: Variant, run: str | Path) -> dict:
    """The figures-file entry of variant ``v`` from a finished run directory of its kind."""
    run = Path(run)
    recs = _records(run)
    if v.kind == "pose":
        rows = [r for r in recs if r.get("part") == "static" and r.get("method") == "evopose"]
        times = [float(r["wall_s"]) for r in rows]
        compute = times
    elif v.kind == "binpick":
        rows = [r for r in recs if r.get("phase") == "trial"]
        times = [float(r["wall_pick_s"]) for r in rows]
        compute = [sum(float(r[f"wall_{s}_s"]) for s in ("capture", "preprocess", "matching", "planning"))
                   for r in rows]
    else:
        raise ValueError(f"no per-trial reader for kind {v.kind!r}")
    if not rows:
        raise ValueError(f"{run}: no trial records for {v.key}")
    n = len(rows)
    k = sum(bool(r["success"]) for r in rows)
    # the summary reader of the skill registry must agree with the records
    check = figure_from_run(v.skill, run)
    if check.trials != n or abs(check.success_rate - k / n) > 1e-9:
        raise RuntimeError(f"{run}: summary ({check.success_rate} over {check.trials}) and records "
                           f"({k}/{n}) disagree")
    t, tlo, thi = mean_interval(times)
    c, clo, chi = mean_interval(compute)
    lo, hi = wilson_interval(k, n)
    meta = json.loads((run / "meta.json").read_text())
    cfg = tomllib.loads((run / "config.toml").read_text())
    entry = {
        "success_rate": _r(k / n), "successes": k, "trials": n,
        "ci95": [_r(lo), _r(hi)],
        "time_per_use_s": _r(t), "time_per_use_s_ci95": [_r(tlo), _r(thi)],
        "compute_s": _r(c), "compute_s_ci95": [_r(clo), _r(chi)],
        "source": {"kind": v.kind, "run": run.name,
                   "config": json.dumps(cfg, sort_keys=True, separators=(",", ":")),
                   "skill_settings": json.dumps(skill_settings(v, expected_config_from(v, cfg)), sort_keys=True,
                                                separators=(",", ":")),
                   "git_commit": str(meta.get("git_commit")), "started": str(meta.get("started")),
                   "date": str(meta.get("ended") or meta.get("started"))},
    }
    if v.kind == "binpick":
        entry["motion_s"] = _r(mean_interval([float(r["motion_s"]) for r in rows])[0])
    return entry


def machine() -> str:
    """Where the wall-clock figures were measured."""
    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (f"{os.cpu_count()}-core {platform.machine()} ({cpu or 'unknown CPU'}), {platform.system()} "
            f"{platform.release()}, Python {platform.python_version()}; times are wall clock on this "
            "machine (pose solve; bin-picking vision stages), bin-picking arm motion is simulated time")


def measure(v: Variant, trials: int, runs_root: Path) -> Path:
    """Run variant ``v`` through the normal runner; returns its run directory."""
    from experiments.registry import get_kind
    from experiments.runner import start

    cfg = expected_config(v, trials)
    name = f"{v.skill}-{v.variant}"
    return start(get_kind(v.kind), cfg, name, out_root=runs_root)


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.skill_figures",
                                 description="Regenerate the skill figures file from fresh runs of the skills' kinds.")
    ap.add_argument("--out", default=str(BUNDLED_FIGURES.relative_to(Path.cwd()) if BUNDLED_FIGURES.is_relative_to(Path.cwd())
                                         else BUNDLED_FIGURES), help="figures file to write")
    ap.add_argument("--trials", type=int, default=100, help="at least this many attempts per variant (default 100)")
    ap.add_argument("--runs", default="runs/skill_figures", help="where the run directories go")
    ap.add_argument("--variant", action="append", default=None, metavar="SKILL:VARIANT",
                    help="measure only these (repeatable); the other entries of --out are kept")
    ap.add_argument("--from-runs", nargs="*", default=None, metavar="SKILL:VARIANT=RUN_DIR",
                    help="read finished run directories instead of running (their configs must be today's); writes only these variants")
    args = ap.parse_args(argv)
    if args.trials < 1:
        ap.error("--trials must be >= 1")
    by_key = {v.key: v for v in VARIANTS}
    chosen = args.variant or list(by_key)
    bad = [k for k in chosen if k not in by_key]
    if bad:
        ap.error(f"unknown variant(s) {bad}; known: {sorted(by_key)}")
    given: dict[str, Path] = {}
    for item in args.from_runs or []:
        key, _, run = item.partition("=")
        if key not in by_key or not run:
            ap.error(f"--from-runs expects SKILL:VARIANT=RUN_DIR with a known variant, got {item!r}")
        given[key] = Path(run)
    if args.from_runs is not None:
        chosen = list(given)
    out = Path(args.out)
    data: dict[str, Any] = {"skills": {}}
    if args.variant and out.is_file():
        old = json.loads(out.read_text())
        data["skills"] = old.get("skills", {})
    for key in chosen:
        v = by_key[key]
        skill_spec(v.skill)
        if key in given:
            run = given[key]
            stale = stale_fields(tomllib.loads((run / "config.toml").read_text()),
                                 config_json(expected_config(v, args.trials)))
            if stale:
                print(f"{key}: {run} was not run with today's settings: {'; '.join(stale)}", file=sys.stderr)
                return 2
        else:
            print(f"[skill_figures] {key}: running {v.kind} with "
                  f"{' '.join(variant_sets(v, args.trials)) or '(defaults)'}", flush=True)
            run = measure(v, args.trials, Path(args.runs))
        entry = figures_from_run(v, run)
        data["skills"].setdefault(v.skill, {})[v.variant] = entry
        print(f"[skill_figures] {key}: success {entry['success_rate']} {entry['ci95']} over "
              f"{entry['trials']}, time {entry['time_per_use_s']} s, compute {entry['compute_s']} s "
              f"({run})", flush=True)
    cmd = ["python -m experiments.skill_figures", *(shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv))]
    data.update({"produced_by": " ".join(cmd), "machine": machine(), "date": _now(),
                 "trials_requested": args.trials,
                 "variants": {v.key: {"kind": v.kind, "sets": variant_sets(v, args.trials)} for v in VARIANTS}})
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(out.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    tmp.replace(out)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
