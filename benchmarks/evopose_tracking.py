"""EvoPose tracking: the seed's Table 1 techniques against carry-over and a restart each frame,
at 8, 12 and 20 deg/frame of spin.

The ``pose`` kind's own ``run`` in this one process on the bundled
``experiments/configs/pose_tracking_ablation.toml`` (satellite, 30 frames, 1000 evaluations a
frame, pop 50, 0.5 px noise, 10 % missing corners, 0.2 false positives per corner; its static
part is one cube solve, the cheapest the schema allows — it cannot be switched off, and it
draws from the seed's generator before the trajectory, so keeping it keeps the figures those of
the bundled config) with ``tracking.spin_deg`` set per speed and ``tracking.methods`` as chosen.

In tolerance: a frame whose rotation error is < 5 deg (modulo the model's symmetries) and
translation error < 5 % of the distance — the kind's ``tracking.<method>.success_rate``, over
frames 1..N-1 (frame 0 is the same full solve for every method). Reported per method and speed:
the mean over seeds with a 95 % t interval, each seed's share, median rotation error, frames lost.

Run: ``python benchmarks/evopose_tracking.py [--seeds N (default 20)] [--spins 8 12 20] [--methods ...]``.
Results: ``benchmarks/results/evopose_tracking.json`` (with the machine they ran on).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import write_results  # noqa: E402

CONFIG = "pose_tracking_ablation"
CORE = ["evopose", "evopose_carry_over", "evopose_no_tracking"]
ONLY = ["only_new_random_gene", "only_biased_perturbation", "only_single_parent_crossover",
        "only_refining_function", "only_gifted_individuals"]


def load(spin: float, methods: list[str]):
    from experiments.config import find_config, parse_toml, validate

    src = find_config(CONFIG)
    data = parse_toml(src.text, src.name)
    data["tracking"] = {**data["tracking"], "spin_deg": float(spin), "methods": list(methods)}
    kind, cfg = validate(data, src.name)
    return kind, cfg, data


def ci95(v: list[float]) -> dict:
    from scipy import stats

    a = np.asarray(v, float)
    m = float(a.mean())
    if len(a) < 2:
        return {"mean": m, "lo": None, "hi": None, "n": len(a)}
    h = float(stats.t.ppf(0.975, len(a) - 1) * a.std(ddof=1) / np.sqrt(len(a)))
    return {"mean": m, "lo": max(0.0, m - h), "hi": min(1.0, m + h), "n": len(a)}


def main(argv=None) -> int:
    from experiments.runlog import SeedLog

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--spins", type=float, nargs="+", default=[8.0, 12.0, 20.0])
    ap.add_argument("--methods", nargs="+", default=CORE + ONLY)
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    table: dict = {}
    config = None
    for spin in args.spins:
        kind, cfg, data = load(spin, args.methods)
        config = data
        per = {m: [] for m in args.methods}
        for s in range(args.seeds):
            t1 = time.perf_counter()
            summ = kind.run(cfg, s, SeedLog(None, s, show_progress=False))
            for m in args.methods:
                per[m].append(summ["tracking"][m])
            print(f"  spin {spin:g} seed {s}: " + ", ".join(
                f"{m} {summ['tracking'][m]['success_rate']:.3f}" for m in args.methods)
                + f"  ({time.perf_counter() - t1:.0f} s)", flush=True)
        key = f"{spin:g}"
        table[key] = {}
        for m in args.methods:
            rates = [r["success_rate"] for r in per[m]]
            table[key][m] = {"in_tolerance": ci95(rates), "by_seed": rates,
                             "median_rot_err_deg": [r["median_rot_err_deg"] for r in per[m]],
                             "frames_lost": [r["frames_lost"] for r in per[m]],
                             "frames_scored": per[m][0]["n"],
                             "wall_s_per_frame": float(np.mean([r["wall_s"] for r in per[m]]))}
    wall = time.perf_counter() - t0
    print(f"\nshare of frames in tolerance, mean [95 % t interval] over {args.seeds} seeds")
    print(f"{'method':32s}" + "".join(f"{k + ' deg/frame':>22s}" for k in table))
    for m in args.methods:
        cells = []
        for k in table:
            c = table[k][m]["in_tolerance"]
            cells.append(f"{c['mean']:.3f} [{c['lo']:.3f}, {c['hi']:.3f}]" if c["lo"] is not None
                         else f"{c['mean']:.3f}")
        print(f"{m:32s}" + "".join(f"{c:>22s}" for c in cells))
    print(f"total wall {wall:.1f} s")
    if not args.no_write:
        cfg_out = dict(config)
        cfg_out["tracking"] = {**config["tracking"], "spin_deg": [float(s) for s in args.spins]}
        path = write_results("evopose_tracking", {
            "config": CONFIG, "config_used": cfg_out, "seeds": args.seeds,
            "tolerance": "rotation error < 5 deg (modulo symmetries) and translation error < 5 % "
                         "of distance, frames 1..N-1",
            "interval": "95 % Student t over seeds, clipped to [0, 1]",
            "table": table, "wall_s": wall})
        print(f"written {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
