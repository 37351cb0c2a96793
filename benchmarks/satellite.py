"""Satellite approach: docking with a tumbling target's port, V-bar and R-bar, over many seeds.

The ``satellite`` kind's own ``run`` on the bundled ``experiments/configs/satellite.toml``
(V-bar) and ``satellite_rbar.toml`` (R-bar), target tumbling at 1 deg/s about a random axis,
``mission.guidance`` and ``methods`` set per variant, the same seeds for every variant (a seed
fixes the target's attitude, tumble axis and the chaser's start):

- ``attitude-aware``: EvoPose (tracking) in the loop, ``guidance = "attitude"`` — the chaser
  turns with the target's *estimated* attitude in the alignment and final-approach phases and
  points its docking axis into the estimated port;
- ``position-only``: EvoPose in the loop, ``guidance = "position"`` — the old behaviour, down
  the LVLH axis on the estimated position only, docking axis at the target;
- ``ground-truth bound``: the true pose every frame (method ``ground_truth``), attitude guidance;
- ``ground-truth, position-only``: the true pose with the old guidance (the guidance's own limit).

Docking success (one contact per mission, judged on the truth; see
:mod:`experiments.kinds.satellite`): at contact the chaser is within ``capture_tolerance``
(0.5 m) of the port's capture point in range and laterally, its speed relative to the target's
surface is below ``capture_speed`` (0.1 m/s) and its docking axis is within
``attitude_tolerance_deg`` (5 deg) of the port axis. Reported per approach and variant: the
docking rate with a 95 % Wilson score interval, the attitude error at contact (median, 90th
percentile, over missions that reached contact), the contact position error (chaser to the
port's capture point), the chaser's own position-estimate error at contact, the mission time
and delta-v (medians), and the failure reasons.

Run: ``python benchmarks/satellite.py [--seeds N (default 20)] [--workers W (default 2)]``.
Results: ``benchmarks/results/satellite.json`` (with the machine they ran on).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import write_results  # noqa: E402

CONFIGS = {"vbar": "satellite", "rbar": "satellite_rbar"}
VARIANTS = {
    "attitude-aware": ("evopose", "attitude"),
    "position-only": ("evopose", "position"),
    "ground-truth bound": ("ground_truth", "attitude"),
    "ground-truth, position-only": ("ground_truth", "position"),
}


def load(approach: str, method: str, guidance: str):
    from experiments.config import find_config, parse_toml, validate

    src = find_config(CONFIGS[approach])
    data = parse_toml(src.text, src.name)
    data["methods"] = [method]
    data["mission"] = {**data["mission"], "guidance": guidance}
    kind, cfg = validate(data, src.name)
    return kind, cfg, data


def wilson(k: int, n: int, z: float = 1.959964) -> list[float]:
    """95 % Wilson score interval of a binomial proportion ``k / n``."""
    if n == 0:
        return [0.0, 1.0]
    p = k / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return [float(max(0.0, centre - half)), float(min(1.0, centre + half))]


def _one(job):
    from experiments.runlog import SeedLog

    approach, variant, seed = job
    method, guidance = VARIANTS[variant]
    kind, cfg, _ = load(approach, method, guidance)
    t0 = time.perf_counter()
    out = kind.run(cfg, seed, SeedLog(None, seed, show_progress=False))[method]
    out = {k: v for k, v in out.items() if k != "per_phase"}
    out["mission_wall_s"] = time.perf_counter() - t0
    return approach, variant, seed, out


def _stats(v) -> dict:
    a = np.asarray([x for x in v if x is not None], float)
    if not len(a):
        return {"median": None, "p90": None, "n": 0}
    return {"median": float(np.median(a)), "p90": float(np.percentile(a, 90)), "n": int(len(a))}


def summarise(runs: list[dict]) -> dict:
    n = len(runs)
    k = sum(bool(r["docked"]) for r in runs)
    reasons = Counter(x for r in runs if r["dock_failure"] for x in r["dock_failure"].split(","))
    return {
        "docked": k, "n": n, "docking_rate": k / n, "wilson95": wilson(k, n),
        "reached_contact": sum(bool(r["contact"]) for r in runs),
        "attitude_error_deg": _stats([r["attitude_error_deg"] for r in runs]),
        "contact_position_error_m": _stats([r["contact_position_error_m"] for r in runs]),
        "position_estimate_error_m": _stats([r["position_estimate_error_m"] for r in runs]),
        "port_estimate_error_deg": _stats([r["port_estimate_error_deg"] for r in runs]),
        "duration_s": _stats([r["duration_s"] for r in runs]),
        "delta_v": _stats([r["delta_v"] for r in runs]),
        "failures": dict(sorted(reasons.items())),
        "collisions": sum(bool(r["collision"]) for r in runs),
        "mission_wall_s": float(np.mean([r["mission_wall_s"] for r in runs])),
    }


def _fmt(s: dict, key: str, digits: int = 2) -> str:
    d = s[key]
    if d["median"] is None:
        return "-"
    return f"{d['median']:.{digits}f} / {d['p90']:.{digits}f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--approaches", nargs="+", default=list(CONFIGS), choices=list(CONFIGS))
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)
    if args.seeds < 1:
        ap.error("--seeds must be >= 1")
    t0 = time.perf_counter()
    jobs = [(a, v, s) for a in args.approaches for v in args.variants for s in range(args.seeds)]
    per: dict = {a: {v: {} for v in args.variants} for a in args.approaches}
    with ProcessPoolExecutor(max_workers=max(1, args.workers)) as pool:
        for a, v, s, out in pool.map(_one, jobs):
            per[a][v][s] = out
            print(f"  {a} {v:28s} seed {s:2d}: docked {out['docked']!s:5s} "
                  f"attitude {out['attitude_error_deg'] if out['attitude_error_deg'] is None else round(out['attitude_error_deg'], 2)} "
                  f"deg  {out['dock_failure'] or ''}  ({out['mission_wall_s']:.0f} s)", flush=True)
    table = {a: {v: summarise([per[a][v][s] for s in range(args.seeds)]) for v in args.variants}
             for a in args.approaches}
    wall = time.perf_counter() - t0
    print(f"\n{args.seeds} seeds; attitude error at contact and contact position error: median / p90")
    print(f"{'approach':8s} {'variant':28s} {'docked':>7s} {'Wilson 95 %':>14s} {'att. err, deg':>14s} "
          f"{'pos. err, m':>12s} {'time, s':>8s}  failures")
    for a in args.approaches:
        for v in args.variants:
            s = table[a][v]
            lo, hi = s["wilson95"]
            print(f"{a:8s} {v:28s} {s['docked']:>3d}/{s['n']:<3d} [{lo:.2f}, {hi:.2f}]  "
                  f"{_fmt(s, 'attitude_error_deg'):>14s} {_fmt(s, 'contact_position_error_m'):>12s} "
                  f"{s['duration_s']['median']:>8.0f}  {s['failures']}")
    print(f"total wall {wall:.1f} s")
    if not args.no_write:
        _, cfg, _ = load(args.approaches[0], "evopose", "attitude")
        m = cfg.mission
        path = write_results("satellite", {
            "configs": {a: CONFIGS[a] for a in args.approaches}, "seeds": args.seeds,
            "variants": {v: {"method": VARIANTS[v][0], "guidance": VARIANTS[v][1]} for v in args.variants},
            "docking_success": (f"one contact per mission, judged on the truth: range and lateral offset to the "
                                f"port's capture point <= {m.capture_tolerance} m, speed relative to the target's "
                                f"surface <= {m.capture_speed} m/s, docking axis within "
                                f"{m.attitude_tolerance_deg} deg of the port axis; no contact by "
                                f"{m.max_time_s} s is a failure (timeout)"),
            "interval": "95 % Wilson score interval of the docking rate",
            "spin_deg_s": cfg.target.spin_deg_s,
            "table": table,
            "per_seed": {a: {v: {str(s): per[a][v][s] for s in range(args.seeds)} for v in args.variants}
                         for a in args.approaches},
            "wall_s": wall, "workers": args.workers})
        print(f"written {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
