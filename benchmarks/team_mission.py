"""The team mission executed in the task world: the negotiation against the auction, CBBA, the
centralized planner and skills ignored, on the same team, world and seed.

Two sets, both through the ``team_mission`` kind's own ``run`` in this one process:

- ``bundled`` — the bundled config (fixed job sites) over seeds 0..N-1 (what varies: the inspect
  targets' attitudes, every skill outcome — EvoPose on the projected points, PPF on the rendered
  bins — and so the robots' timing);
- ``random`` — the same team and jobs with ``random_layout = true``: every job site and drop
  point drawn anew per seed (seeds 0..M-1).

Every method prices jobs from the same measured capability figures
(``agents/data/skill_figures.json``) and is executed in the pymunk world with the skills' code
called at every use. The sequential auction and CBBA are the capability-aware peers (CBBA: λ =
0.95 per τ = 60 s, its module's defaults for the kind); the centralized planner knows every
figure and searches every per-phase assignment for the least expected phase makespan — the
omniscient reference. The headline is the negotiation's completion over the better of the
auction and CBBA, per seed; reported as median, mean and worst with the seeds that completed.

Run: ``python benchmarks/team_mission.py [--seeds N] [--random M]`` (defaults 5 and 12).
Results: ``benchmarks/results/team_mission.json`` (with the machine they ran on).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import write_results  # noqa: E402

METHODS = ("negotiation", "auction", "cbba", "centralized", "skills_ignored")


def run_set(seeds: range, random_layout: bool) -> dict[int, dict]:
    """seed -> the kind's summary for the bundled config (optionally with random sites)."""
    from experiments.config import find_config, parse_toml, validate
    from experiments.runlog import SeedLog

    src = find_config("team_mission")
    data = parse_toml(src.text, src.name)
    if random_layout:
        data["random_layout"] = True
    kind, cfg = validate(data, src.name)
    out = {}
    for s in seeds:
        t0 = time.perf_counter()
        out[s] = kind.run(cfg, s, SeedLog(None, s, show_progress=False))
        c = out[s]["completion_s"]
        print(f"  seed {s}: " + ", ".join(f"{m} {c[m]:.1f}" if c[m] is not None else f"{m} -" for m in c)
              + f"  ({time.perf_counter() - t0:.0f} s)", flush=True)
    return out


def _stats(v) -> dict | None:
    v = [x for x in v if x is not None]
    if not v:
        return None
    return {"median": float(np.median(v)), "mean": float(np.mean(v)), "worst": float(np.max(v)),
            "best": float(np.min(v)), "n": len(v)}


def report(per_seed: dict[int, dict]) -> dict:
    comp = {m: [per_seed[s]["completion_s"].get(m) for s in per_seed] for m in METHODS}
    ratio = {}
    for m in ("auction", "cbba", "centralized", "skills_ignored"):
        ratio[m] = [n / b if n is not None and b is not None else None
                    for n, b in zip(comp["negotiation"], comp[m])]
    best = [per_seed[s]["headline"]["ratio"] for s in per_seed]
    calls = {k: {f: int(sum(per_seed[s]["skill_calls"].get(k, {}).get(f, 0) for s in per_seed))
                 for f in ("calls", "successes")} for k in ("pose", "binpick")}
    return {"completion_s": comp,
            "completion_s_mean": {m: _stats(c)["mean"] if _stats(c) else None for m, c in comp.items()},
            "completed": {m: sum(c is not None for c in cs) for m, cs in comp.items()},
            "negotiation_over_best_peer": _stats(best), "negotiation_over_best_peer_by_seed": best,
            "negotiation_over": {m: _stats(r) for m, r in ratio.items()},
            "skill_calls": calls,
            "recoveries": {m: int(sum(per_seed[s]["recoveries"][m] for s in per_seed)) for m in METHODS},
            "wall_s_per_seed": _stats([per_seed[s]["wall_s"] for s in per_seed])}


def _print(name: str, r: dict) -> None:
    print(f"{name}: mean completion s " + ", ".join(
        f"{m} {v:.1f}" if v is not None else f"{m} -" for m, v in r["completion_s_mean"].items()))
    h = r["negotiation_over_best_peer"]
    if h:
        print(f"   negotiation / best of auction, CBBA: median {h['median']:.3f}, mean {h['mean']:.3f}, "
              f"worst {h['worst']:.3f} over {h['n']} seeds")
    print("   negotiation / method (median): " + ", ".join(
        f"{m} {v['median']:.3f}" for m, v in r["negotiation_over"].items() if v))
    print(f"   completed {r['completed']}; recoveries {r['recoveries']}; skill calls {r['skill_calls']}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--random", type=int, default=12)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    rows = {}
    if args.seeds:
        print("bundled layout")
        rows["bundled"] = report(run_set(range(args.seeds), False))
        _print("bundled", rows["bundled"])
    if args.random:
        print("random layouts")
        rows["random"] = report(run_set(range(args.random), True))
        _print("random", rows["random"])
    print(f"total wall {time.perf_counter() - t0:.1f} s")
    path = write_results("team_mission", {"seeds": args.seeds, "random_seeds": args.random, "sets": rows,
                                          "peers": {"auction": "sequential single-item, MiniMax bids",
                                                    "cbba": "lambda 0.95 per tau 60 s",
                                                    "centralized": "exhaustive per phase (<= 4096 assignments), "
                                                                   "least expected phase makespan"}})
    print(f"written {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
