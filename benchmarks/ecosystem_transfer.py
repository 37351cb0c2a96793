"""Does the locomotion a newborn learns in school last, and does the newborn test measure it?
Three variants of school and newborn test side by side on the same founders, in the same sandbox.

The ``ecosystem_evolution`` world's robots moved at 0.02-0.03 m/s (head positions every 15 s)
while school reported 0.1-0.2 m/s; this measures where the difference came from. Each of
``--bodies`` genomes (random viable founders drawn as :class:`ecosystem.Ecosystem` draws them,
without the organ bank's limits, from ``--seed``; or, with ``--run DIR``, the genomes of the
last births of that run's seed 0 evolution arm) is tested and schooled by each variant of
:data:`VARIANTS`, with the bundled ``ecosystem_evolution`` config's physics and substeps:

- ``from_build``: as the config was until the sandbox learnt to settle: every rollout and the
  newborn test measured from the build pose (``settle = 0``), 3 school stages;
- ``settled``: ``settle`` s of gait before each measured window, 2 stages of 0.8-s windows;
- ``settled_long``: the same settling, one ``move`` stage of 3-s windows (about the same
  simulated time a newborn as ``settled``).

Per body and variant: the newborn test's speed; the taught brain's speed over each window of
:data:`WINDOWS` s from the build pose (:func:`ecosystem.sandbox.rollout`: net horizontal
displacement of the head over the window / its length); and the **sustained** speed of the
untaught and of the taught brain, from 5 s to 15 s (``settle = 5``, ``seconds = 10``), which is
how fast a robot crosses the world. Summary per variant: mean speeds, and the Spearman rank
correlation of the newborn speed with the untaught brain's sustained speed (does the test
rank bodies by how they walk?).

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
from scipy.stats import spearmanr

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import write_results  # noqa: E402
from ecosystem.sandbox import rollout  # noqa: E402
from ecosystem.school import school_job  # noqa: E402
from ecosystem.viability import viability_test  # noqa: E402
from experiments.config import load  # noqa: E402
from experiments.kinds.ecosystem import to_settings  # noqa: E402
from modules.genome import Genome  # noqa: E402
from modules.operators import random_genome  # noqa: E402

#: rollout windows of the taught brain from the build pose, s
WINDOWS = (0.8, 1.5, 5.0, 15.0)
#: the sustained-speed window: from SUSTAINED[0] s to SUSTAINED[0] + SUSTAINED[1] s
SUSTAINED = (5.0, 10.0)
#: the variants: overrides of the bundled config's school and viability tables
VARIANTS = {
    "from_build": {"school": {"settle": 0.0, "stages": ["move", "source", "mate"]},
                   "viability": {"settle": 0.0}},
    "settled": {},
    "settled_long": {"school": {"stages": ["move"], "seconds": 3.0}},
}


def _settings(variant: str):
    _, _, cfg = load("ecosystem_evolution")
    d = cfg.model_dump(mode="json")
    for table, over in VARIANTS[variant].items():
        d[table].update(over)
    return to_settings(type(cfg).model_validate(d))


def _newborn_speed(g: Genome, s) -> tuple[bool, float]:
    """The viability test's verdict and speed (m/s) of ``g`` in the world ``s``."""
    v = viability_test(g, s.viability, substeps=s.substeps, max_modules=s.max_modules,
                       physics=s.physics)
    return v.viable, v.speed


def _sustained(g: Genome, s) -> float:
    return rollout([g], SUSTAINED[1], substeps=s.substeps, physics=s.physics,
                   settle=SUSTAINED[0])[0].speed


def _founders(s, n: int, seed: int) -> list[Genome]:
    rng = np.random.default_rng(seed)
    out: list[Genome] = []
    while len(out) < n:
        g = random_genome(rng, max_modules=s.max_modules, max_depth=s.max_depth, min_modules=2)
        viable, _ = _newborn_speed(g, s)
        if viable:
            out.append(g)
    return out


def _from_run(run: Path, n: int) -> list[Genome]:
    births = []
    for line in (run / "metrics.jsonl").open():
        r = json.loads(line)
        if (r.get("event") == "birth" and r.get("seed", 0) == 0 and r.get("parents")
                and r.get("arm", "evolution") == "evolution"):
            births.append(r)
    return [Genome.from_json(b["genome"]) for b in births[-n:]]


def _variant(genomes: list[Genome], s, raw_sustained: list[float]) -> dict:
    school_cfg, physics = s.school.model_dump(mode="json"), s.physics.model_dump(mode="json")
    rows = []
    for k, g in enumerate(genomes):
        newborn = _newborn_speed(g, s)[1]
        taught, reports = school_job((g.to_json(None), school_cfg, 1000 + k, s.substeps,
                                      physics))
        speeds = [rollout([taught], w, substeps=s.substeps, physics=s.physics)[0].speed
                  for w in WINDOWS]
        move = next((r.after for r in reports if r.stage == "move"), None)
        rows.append({"modules": g.num_modules, "newborn_speed": newborn, "move_after": move,
                     "speed": dict(zip([str(w) for w in WINDOWS], speeds)),
                     "sustained": _sustained(taught, s),
                     "untaught_sustained": raw_sustained[k]})
        print(f"  body {k}: {g.num_modules} modules, newborn {newborn:.3f}, school move "
              f"{move:.3f}, sustained untaught {raw_sustained[k]:.3f} taught "
              f"{rows[-1]['sustained']:.3f}", flush=True)
    col = lambda key: np.array([r[key] for r in rows], dtype=float)  # noqa: E731
    rho = spearmanr(col("newborn_speed"), col("untaught_sustained")).statistic
    return {"school": school_cfg, "viability": s.viability.model_dump(mode="json"),
            "bodies": rows,
            "mean_speed": {str(w): float(np.mean([r["speed"][str(w)] for r in rows]))
                           for w in WINDOWS},
            "mean_newborn_speed": float(col("newborn_speed").mean()),
            "mean_move_after": float(col("move_after").mean()),
            "mean_sustained_untaught": float(col("untaught_sustained").mean()),
            "mean_sustained_taught": float(col("sustained").mean()),
            "median_sustained_taught": float(np.median(col("sustained"))),
            "newborn_vs_sustained_spearman": float(rho)}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bodies", type=int, default=12)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--run", type=Path, default=None,
                    help="take the genomes of this run's last births instead of founders")
    ap.add_argument("--no-write", action="store_true")
    a = ap.parse_args(argv)
    settings = {v: _settings(v) for v in VARIANTS}
    base = settings["from_build"]
    t0 = time.process_time()
    # founders drawn viable by the test from the build pose, the wider pool: the settled
    # test also refuses bodies whose only motion is their fall
    genomes = _from_run(a.run, a.bodies) if a.run else _founders(base, a.bodies, a.seed)
    raw = [_sustained(g, base) for g in genomes]
    out = {"source": str(a.run) if a.run else f"founders of seed {a.seed}",
           "substeps": base.substeps, "physics": base.physics.model_dump(mode="json"),
           "windows_s": list(WINDOWS), "sustained_s": list(SUSTAINED), "variants": {}}
    for v, s in settings.items():
        print(v, flush=True)
        out["variants"][v] = _variant(genomes, s, raw)
    out["cpu_s"] = time.process_time() - t0
    print(json.dumps({v: {k: x for k, x in r.items() if k not in ("bodies", "school",
                                                                   "viability")}
                      for v, r in out["variants"].items()}, indent=1))
    if not a.no_write:
        print("wrote", write_results("ecosystem_transfer", out))


if __name__ == "__main__":
    main()
