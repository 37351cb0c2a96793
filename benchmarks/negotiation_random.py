"""Negotiation quality on the bundled random set: negotiated makespan against the optimum T*.

Runs every seed of ``experiments/configs/negotiate_random.toml`` (60 instances: 15 each of
areas, foraging, target points and perimeters, 2–6 robots, no deadline; see
:mod:`negotiation.instances`) through the ``negotiate`` kind's own ``run`` function in this one
process — the EA negotiation (:func:`negotiation.negotiate`) and the omniscient planner
(:func:`negotiation.centralized_plan`) — and reports, per task type and over the whole set:
median / 90th percentile / worst makespan ratio (negotiated makespan / T*, agreed instances
only), agreements, instances where a robot got nothing while the plan gives it >= 5 % of the
work ("starved"), median rounds and messages, and the wall time (median and worst) and CPU time
per negotiation. There is no peer here: the yardstick is the planner's optimum.

Then every other bundled ``negotiate_*`` config (no deadline in any) over seeds 0..2, the same
way. Run: ``python benchmarks/negotiation_random.py [--seeds N] [--bundled-seeds K]``.
Results: ``benchmarks/results/negotiation_random.json`` (with the machine they ran on).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import write_results  # noqa: E402

CONFIG = "negotiate_random"


def run_set(n_seeds: int | None = None) -> tuple[dict, dict[int, dict], dict[int, dict]]:
    """(config as run, seed -> the kind's figures, seed -> timings) over the bundled set."""
    from experiments.config import find_config, parse_toml, validate
    from experiments.runlog import SeedLog

    src = find_config(CONFIG)
    kind, cfg = validate(parse_toml(src.text, src.name), src.name)
    seeds = list(cfg.seeds)[: n_seeds or None]
    per_seed, timing = {}, {}
    for s in seeds:
        w0, c0 = time.perf_counter(), time.process_time()
        per_seed[s] = kind.run(cfg, s, SeedLog(None, s, show_progress=False))
        timing[s] = {"wall_s": time.perf_counter() - w0, "cpu_s": time.process_time() - c0}
    return cfg.model_dump(mode="json", exclude_none=True), per_seed, timing


def run_bundled(seeds: int) -> dict[str, dict]:
    """Every bundled ``negotiate_*`` config but the random set, seeds 0..seeds-1: makespan / T*
    (mean and worst over the seeds) and rounds."""
    from experiments.config import find_config, parse_toml, validate
    from experiments.runlog import SeedLog

    out = {}
    for path in sorted((Path(__file__).resolve().parents[1] / "experiments" / "configs").glob("negotiate*.toml")):
        if path.stem == CONFIG:
            continue
        src = find_config(path.stem)
        kind, cfg = validate(parse_toml(src.text, src.name), src.name)
        figs = [kind.run(cfg, s, SeedLog(None, s, show_progress=False)) for s in range(seeds)]
        ratios = [f["makespan_ratio"] for f in figs if f["agreed"]]
        out[path.stem] = {"agreed": len(ratios), "seeds": seeds,
                          "makespan_ratio_mean": float(np.mean(ratios)) if ratios else None,
                          "makespan_ratio_worst": float(np.max(ratios)) if ratios else None,
                          "rounds_mean": float(np.mean([f["rounds"] for f in figs]))}
    return out


def _stats(values: list[float]) -> dict:
    x = np.asarray([v for v in values if v is not None], dtype=float)
    x = x[np.isfinite(x)]
    if not len(x):
        return {"median": None, "p90": None, "worst": None}
    return {"median": float(np.median(x)), "p90": float(np.percentile(x, 90)), "worst": float(x.max())}


def report(per_seed: dict[int, dict], timing: dict[int, dict]) -> dict:
    """Per task type (and ``all``): counts, makespan-ratio quantiles, rounds, messages, times."""
    groups: dict[str, list[int]] = {}
    for s, f in per_seed.items():
        groups.setdefault(f["task_type"], []).append(s)
    groups["all"] = sorted(per_seed)
    out = {}
    for t, seeds in groups.items():
        fs = [per_seed[s] for s in seeds]
        neg = [f["wall_negotiation_s"] for f in fs]
        out[t] = {"instances": len(fs), "agreed": sum(bool(f["agreed"]) for f in fs),
                  "starved": sum(bool(f.get("starved")) for f in fs),
                  "robots": [min(f["n_robots"] for f in fs), max(f["n_robots"] for f in fs)],
                  "makespan_ratio": _stats([f["makespan_ratio"] for f in fs if f["agreed"]]),
                  "cost_ratio": _stats([f["cost_ratio"] for f in fs if f["agreed"]]),
                  "rounds_median": float(np.median([f["rounds"] for f in fs])),
                  "messages_median": float(np.median([f["messages"] for f in fs])),
                  "wall_negotiation_s": {"median": float(np.median(neg)), "worst": float(np.max(neg))},
                  "cpu_s_per_instance_median": float(np.median([timing[s]["cpu_s"] for s in seeds])),
                  "wall_s_total": float(sum(timing[s]["wall_s"] for s in seeds)),
                  "seeds": seeds}
    return out


def _fmt(v) -> str:
    return "   -  " if v is None else f"{v:6.2f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=None, help="run only the first N seeds of the set")
    ap.add_argument("--bundled-seeds", type=int, default=3, help="seeds of each bundled negotiate config")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    cfg, per_seed, timing = run_set(args.seeds)
    rows = report(per_seed, timing)
    print(f"{CONFIG}: {len(per_seed)} instances, makespan ratio = negotiated makespan / T* (agreed only)")
    print(f"  {'task type':14s} {'n':>3s} {'agreed':>6s} {'starved':>7s}  {'median':>6s} {'p90':>6s} "
          f"{'worst':>6s}  {'rounds':>6s} {'msgs':>6s}  {'neg. wall s (med/worst)':>23s}")
    for t, r in rows.items():
        m = r["makespan_ratio"]
        print(f"  {t:14s} {r['instances']:3d} {r['agreed']:6d} {r['starved']:7d}  {_fmt(m['median'])} "
              f"{_fmt(m['p90'])} {_fmt(m['worst'])}  {r['rounds_median']:6.0f} {r['messages_median']:6.0f}  "
              f"{r['wall_negotiation_s']['median']:11.3f} / {r['wall_negotiation_s']['worst']:.3f}")
    bundled = run_bundled(args.bundled_seeds)
    print(f"bundled negotiate configs, seeds 0-{args.bundled_seeds - 1}: makespan / T* (mean, worst), rounds (mean)")
    for name, r in bundled.items():
        print(f"  {name:28s} {r['makespan_ratio_mean']:6.3f} {r['makespan_ratio_worst']:6.3f}  {r['rounds_mean']:5.1f}")
    total = time.perf_counter() - t0
    print(f"total wall {total:.1f} s")
    results = {"config": CONFIG, "random": cfg.get("random"), "seeds_run": sorted(per_seed),
               "bundled": bundled,
               "by_task_type": rows, "total_wall_s": total,
               "per_seed": {str(s): {k: per_seed[s][k] for k in
                                     ("task_type", "n_robots", "agreed", "reason", "rounds", "messages",
                                      "makespan_ratio", "cost_ratio", "optimal_makespan_s", "makespan_s",
                                      "starved", "wall_negotiation_s")} | timing[s]
                            for s in sorted(per_seed)}}
    print(f"written {write_results('negotiation_random', results)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
