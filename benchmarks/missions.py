"""Executed missions: the negotiated split against the auction, CBBA and the centralized plan.

Runs the bundled ``mission``, ``search_and_rescue`` (a robot fails at 40 s and the survivors
re-negotiate its remaining work), ``cooperative_mapping`` and ``cooperative_transport`` configs
over seeds 0..N-1 through the ``mission`` kind's own ``run`` in this one process: every method
on the same map, team and seed, executed in the pymunk task world. Reports, per mission and
method, the mean executed completion time (s), how many seeds completed, the negotiated
split's ratios to the auction, CBBA and the centralized plan (means), its planned makespan
against the executed completion, negotiation rounds, messages and wall time, and the idle time
per robot (mean over seeds). No method reads anything another could not: the centralized
planner is the omniscient yardstick; the auction and CBBA use their documented defaults
(``auction_block_m`` = 4 m blocks, CBBA λ = 0.95 per τ = max_time_s / 10).

Run: ``python benchmarks/missions.py [--seeds N]`` (default 5). Results:
``benchmarks/results/missions.json`` (with the machine they ran on).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import write_results  # noqa: E402

MISSIONS = ("mission", "search_and_rescue", "cooperative_mapping", "cooperative_transport")


def run_mission(name: str, seeds: int) -> dict[int, dict]:
    """seed -> the kind's summary for the bundled config ``name``."""
    from experiments.config import find_config, parse_toml, validate
    from experiments.runlog import SeedLog

    src = find_config(name)
    kind, cfg = validate(parse_toml(src.text, src.name), src.name)
    return {s: kind.run(cfg, s, SeedLog(None, s, show_progress=False)) for s in range(seeds)}


def _mean(v):
    v = [x for x in v if x is not None]
    return float(np.mean(v)) if v else None


def report(per_seed: dict[int, dict]) -> dict:
    methods = list(next(iter(per_seed.values()))["completion_s"])
    comp = {m: [per_seed[s]["completion_s"][m] for s in per_seed] for m in methods}
    out = {"completion_s_mean": {m: _mean(c) for m, c in comp.items()},
           "completed": {m: sum(c is not None for c in cs) for m, cs in comp.items()},
           "completion_s": comp}
    neg = out["completion_s_mean"].get("negotiation")
    out["negotiation_ratio"] = {m: (neg / v if neg is not None and v else None)
                                for m, v in out["completion_s_mean"].items() if m != "negotiation"}
    names = list(next(iter(per_seed.values()))["idle_s_by_method"].get("negotiation", {}))
    out["idle_s_mean"] = {m: {n: _mean([per_seed[s]["idle_s_by_method"][m].get(n) for s in per_seed]) for n in names}
                          for m in methods}
    out["negotiation"] = {
        "rounds_mean": _mean([per_seed[s]["negotiation"]["rounds"] for s in per_seed]),
        "messages_mean": _mean([per_seed[s]["negotiation"]["messages"] for s in per_seed]),
        "agreed": sum(bool(per_seed[s]["negotiation"]["agreed"]) for s in per_seed),
        "wall_s_mean": _mean([per_seed[s].get("wall_negotiation_s") for s in per_seed]),
        "planned_makespan_s_mean": _mean([per_seed[s].get("planned_makespan_s", {}).get("negotiation")
                                          for s in per_seed]),
        "renegotiations": sum(per_seed[s]["renegotiations"].get("negotiation", 0) for s in per_seed)}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--missions", nargs="*", default=list(MISSIONS))
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    rows = {}
    for name in args.missions:
        rows[name] = report(run_mission(name, args.seeds))
        r = rows[name]
        print(f"{name} ({args.seeds} seeds): mean completion s " +
              ", ".join(f"{m} {v:.1f}" if v is not None else f"{m} -" for m, v in r["completion_s_mean"].items()))
        print("   negotiation / method: " + ", ".join(f"{m} {v:.3f}" for m, v in r["negotiation_ratio"].items() if v))
        print(f"   completed: {r['completed']}; renegotiations {r['negotiation']['renegotiations']}; "
              f"rounds {r['negotiation']['rounds_mean']:.1f}, messages {r['negotiation']['messages_mean']:.0f}, "
              f"negotiation wall {r['negotiation']['wall_s_mean']:.2f} s")
        print("   idle s (negotiation): " + ", ".join(f"{n} {v:.1f}" for n, v in r["idle_s_mean"]["negotiation"].items()))
    print(f"total wall {time.perf_counter() - t0:.1f} s")
    path = write_results("missions", {"seeds": args.seeds, "missions": rows})
    print(f"written {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
