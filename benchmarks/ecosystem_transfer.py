"""Does the locomotion a newborn learns in school last? Speed of school-taught brains over
the school's rollout length and over longer windows, in the same sandbox.

The ``ecosystem_evolution`` world's robots move at 0.02-0.03 m/s (head positions every 15 s),
while school reports 0.1-0.2 m/s; this measures where the difference comes from. For each of
``--bodies`` genomes (random viable founders drawn as :class:`ecosystem.Ecosystem` draws them,
without the organ bank's limits, from ``--seed``; or, with ``--run DIR``, the genomes of the last births of that run's seed 0
evolution arm), the newborn is schooled exactly as in the world (the bundled
``ecosystem_evolution`` config's school, physics and substeps, :func:`ecosystem.school.school_job`)
and the taught brain is then rolled out alone on flat ground for each window of
:data:`WINDOWS` s (:func:`ecosystem.sandbox.rollout`: net horizontal displacement of the head
over the window / its length). Also recorded: the viability test's speed (the newborn speed)
and the school's ``move`` fitness after learning.

Run: ``python benchmarks/ecosystem_transfer.py [--bodies 12] [--seed 0] [--run DIR]``;
JSON to ``benchmarks/results/ecosystem_transfer.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import write_results  # noqa: E402
from ecosystem.sandbox import rollout  # noqa: E402
from ecosystem.school import school_job  # noqa: E402
from ecosystem.viability import viability_test  # noqa: E402
from experiments.config import load  # noqa: E402
from experiments.kinds.ecosystem import to_settings  # noqa: E402
from modules.genome import Genome  # noqa: E402
from modules.operators import random_genome  # noqa: E402

#: rollout windows of the taught brain, s (the first is the school's rollout length)
WINDOWS = (0.8, 1.5, 5.0, 15.0)


def _newborn_speed(g: Genome, s) -> tuple[bool, float]:
    """The viability test's verdict and speed (m/s) of ``g`` in the world ``s``."""
    v = viability_test(g, s.viability, substeps=s.substeps, max_modules=s.max_modules,
                       physics=s.physics)
    return v.viable, v.speed


def _founders(s, n: int, seed: int) -> list[tuple[Genome, float]]:
    rng = np.random.default_rng(seed)
    out: list[tuple[Genome, float]] = []
    while len(out) < n:
        g = random_genome(rng, max_modules=s.max_modules, max_depth=s.max_depth, min_modules=2)
        viable, speed = _newborn_speed(g, s)
        if viable:
            out.append((g, speed))
    return out


def _from_run(run: Path, n: int) -> list[Genome]:
    births = []
    for line in (run / "metrics.jsonl").open():
        r = json.loads(line)
        if (r.get("event") == "birth" and r.get("seed", 0) == 0 and r.get("parents")
                and r.get("arm", "evolution") == "evolution"):
            births.append(r)
    return [Genome.from_json(b["genome"]) for b in births[-n:]]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bodies", type=int, default=12)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--run", type=Path, default=None,
                    help="take the genomes of this run's last births instead of founders")
    ap.add_argument("--no-write", action="store_true")
    a = ap.parse_args(argv)
    _, _, cfg = load("ecosystem_evolution")
    s = to_settings(cfg)
    t0 = time.process_time()
    if a.run:
        genomes = [(g, _newborn_speed(g, s)[1]) for g in _from_run(a.run, a.bodies)]
    else:
        genomes = _founders(s, a.bodies, a.seed)
    school_cfg, physics = s.school.model_dump(mode="json"), s.physics.model_dump(mode="json")
    rows = []
    for k, (g, newborn) in enumerate(genomes):
        taught, reports = school_job((g.to_json(None), school_cfg, 1000 + k, s.substeps,
                                      physics))
        speeds = [rollout([taught], w, substeps=s.substeps, physics=s.physics)[0].speed
                  for w in WINDOWS]
        move = next((r.after for r in reports if r.stage == "move"), None)
        rows.append({"modules": g.num_modules, "newborn_speed": newborn, "move_after": move,
                     "speed": dict(zip([str(w) for w in WINDOWS], speeds))})
        print(f"body {k}: {g.num_modules} modules, newborn {newborn:.3f}, school move "
              f"{move:.3f}, taught brain " + ", ".join(f"{w:g} s {v:.3f}"
                                                       for w, v in zip(WINDOWS, speeds)), flush=True)
    mean = {str(w): float(np.mean([r["speed"][str(w)] for r in rows])) for w in WINDOWS}
    med = {str(w): float(np.median([r["speed"][str(w)] for r in rows])) for w in WINDOWS}
    out = {"source": str(a.run) if a.run else f"founders of seed {a.seed}",
           "school": s.school.model_dump(mode="json"), "substeps": s.substeps,
           "physics": s.physics.model_dump(mode="json"), "windows_s": list(WINDOWS),
           "bodies": rows, "mean_speed": mean, "median_speed": med,
           "mean_newborn_speed": float(np.mean([r["newborn_speed"] for r in rows])),
           "mean_move_after": float(np.mean([r["move_after"] for r in rows])),
           "retained_15s_over_0_8s": mean["15.0"] / mean["0.8"] if mean["0.8"] > 0 else None,
           "cpu_s": time.process_time() - t0}
    print(json.dumps({k: v for k, v in out.items() if k not in ("bodies", "school", "physics")}))
    if not a.no_write:
        print("wrote", write_results("ecosystem_transfer", out))


if __name__ == "__main__":
    main()
