"""Experiment kind ``locomotion``: evolve modular robots for forward speed (seed 000, part 3).

Methods (config ``methods``, all run in the same run, each with the same budget
``evaluations``):

- ``coevolution`` — body and brain together: (mu + lambda) over tree genomes with subtree
  crossover and subtree mutation (:func:`modules.evolve_bodies`);
- ``brain_only`` — the brain alone on a fixed ``body`` ("snake" or "quadruped") with the
  real-coded EA of :mod:`evolution.ea` (:func:`modules.evolve_brain`);
- ``random`` — random body+brain genomes; ``random_brain`` — random brains on the fixed body:
  the random-search baselines with the same number of evaluations.

Fitness is the forward speed of the head (m/s, along its initial heading, after a settling
time) over a ``sim.seconds`` rollout (:func:`modules.simulate`). Populations are evaluated
through ``evolution.make_evaluator(log.backend, log.workers, None)`` in chunks of
``sim.batch`` genomes, each chunk one batched rollout; a genome's rollout does not depend on
the chunking or the evaluator, so records are the same on every backend.

Records: one per generation and method (``method``, ``generation``, ``evaluations``,
``best_speed`` so far, ``mean_speed`` and ``gen_best_speed`` of that generation) and one
``final`` record per method with the best genome (JSON), its speed in m/s and body lengths/s
and its head trajectory. Summary: ``best_speed`` (m/s), ``best_speed_bl``, ``evaluations``
and ``wall_s`` of the first method, the same under ``methods`` for each method, and, when
both an evolutionary method and its random baseline ran, ``<method>_beats_random`` and
``<method>_speed_gain`` (e.g. ``coevolution_speed_gain``: best speed minus the baseline's, m/s).
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from evolution import make_evaluator
from experiments.plotting import by_seed, first_seed, pyplot, save, seed_band
from experiments.registry import ExperimentConfig, Kind, StrictModel, register
from experiments.runlog import timer

METHODS = ("coevolution", "brain_only", "random", "random_brain")
BASELINE = {"coevolution": "random", "brain_only": "random_brain"}


class SimSettings(StrictModel):
    seconds: float = Field(3.0, gt=0.5, le=120.0, description="rollout length, simulated s")
    settle: float = Field(0.5, ge=0.0, le=10.0,
                          description="s at the start not counted in the speed")
    control_hz: float = Field(60.0, gt=0, le=240.0, description="brain update rate, Hz")
    batch: int = Field(8, ge=1, le=256, description="genomes per batched rollout (one job)")


class EvoSettings(StrictModel):
    population: int = Field(8, ge=2, le=1000, description="mu: parents kept (and EA pop size)")
    offspring: int = Field(8, ge=1, le=1000, description="lambda: children per generation")
    tournament: int = Field(3, ge=1, le=100, description="tournament size")
    p_crossover: float = Field(0.5, ge=0.0, le=1.0, description="share of children from "
                               "subtree crossover (the rest: mutated copies)")
    max_modules: int = Field(10, ge=2, le=64, description="module limit of evolved bodies (a head alone cannot move)")
    max_depth: int = Field(5, ge=0, le=16, description="tree depth limit of evolved bodies")


class LocomotionConfig(ExperimentConfig):
    kind: Literal["locomotion"] = "locomotion"
    evaluations: int = Field(200, ge=1, le=1_000_000,
                             description="rollouts per method (the budget)")
    methods: list[Literal["coevolution", "brain_only", "random", "random_brain"]] = Field(
        default_factory=lambda: ["coevolution", "random"],
        description="methods run side by side; the first gives the top-level summary")
    body: Literal["snake", "quadruped"] = Field(
        "snake", description="fixed body of brain_only and random_brain")
    sim: SimSettings = Field(default_factory=SimSettings)
    evolution: EvoSettings = Field(default_factory=EvoSettings)

    @field_validator("methods")
    @classmethod
    def _distinct(cls, v: list[str]) -> list[str]:
        if not v:
            raise ValueError(f"methods must name at least one of {list(METHODS)}")
        if len(set(v)) != len(v):
            raise ValueError(f"methods must be distinct, got {v}")
        return v

    @model_validator(mode="after")
    def _settle_short(self) -> "LocomotionConfig":
        if self.sim.settle >= self.sim.seconds:
            raise ValueError(f"sim.settle ({self.sim.settle}) must be shorter than "
                             f"sim.seconds ({self.sim.seconds})")
        return self


class _Fitness:
    """Batch fitness: genomes -> speeds, through an evaluator, remembering each result."""

    def __init__(self, evaluator, sim: SimSettings) -> None:
        self.evaluator = evaluator
        self.sim = sim
        self.results: dict[str, dict] = {}

    def __call__(self, genomes) -> list[float]:
        from modules.simulate import evaluate_json

        texts = [g.to_json(indent=None) for g in genomes]
        b = self.sim.batch
        jobs = [(texts[i:i + b], self.sim.seconds, self.sim.control_hz, self.sim.settle)
                for i in range(0, len(texts), b)]
        out = [r for chunk in self.evaluator.map(evaluate_json, jobs) for r in chunk]
        for r in out:
            self.results[r["hash"]] = r
        return [r["speed"] for r in out]


def run(cfg: LocomotionConfig, seed: int, log) -> dict:
    import modules

    t_run = timer()
    ss = np.random.SeedSequence(seed)
    method_seeds = dict(zip(METHODS, ss.spawn(len(METHODS))))  # fixed per method name
    evaluator = make_evaluator(log.backend, log.workers, None)
    ev = cfg.evolution
    figures: dict[str, dict] = {}
    try:
        with log.progress(cfg.evaluations * len(cfg.methods), "locomotion") as bar:
            for method in cfg.methods:
                rng = np.random.default_rng(method_seeds[method])
                fit = _Fitness(evaluator, cfg.sim)
                t0 = timer()
                last = [0]

                def on_gen(g, method=method, t0=t0, last=last) -> None:
                    log.record(method=method, generation=g.index, evaluations=g.evaluations,
                               best_speed=g.best, mean_speed=g.mean, gen_best_speed=g.gen_best,
                               wall_s=timer() - t0)
                    bar.update(g.evaluations - last[0])
                    last[0] = g.evaluations

                body = modules.fixed_body(cfg.body)
                if method == "coevolution":
                    res = modules.evolve_bodies(
                        fit, rng, evaluations=cfg.evaluations, mu=ev.population,
                        lam=ev.offspring, tournament=ev.tournament, p_crossover=ev.p_crossover,
                        max_modules=ev.max_modules, max_depth=ev.max_depth, on_generation=on_gen)
                elif method == "brain_only":
                    res = modules.evolve_brain(fit, body, rng, evaluations=cfg.evaluations,
                                               pop_size=ev.population,
                                               tournament=ev.tournament, on_generation=on_gen)
                elif method == "random":
                    res = modules.random_search(fit, rng, evaluations=cfg.evaluations,
                                                batch=ev.offspring, max_modules=ev.max_modules,
                                                max_depth=ev.max_depth, on_generation=on_gen)
                else:
                    res = modules.random_search(fit, rng, evaluations=cfg.evaluations,
                                                batch=ev.offspring, body=body,
                                                on_generation=on_gen)
                best = fit.results[res.best_genome.hash()]
                wall = timer() - t0
                log.record(method=method, final=True, evaluations=res.evaluations,
                           best_speed=best["speed"], best_speed_bl=best["speed_bl"],
                           body_length=best["body_length"], num_modules=best["num_modules"],
                           num_dof=best["num_dof"], trajectory=best["trajectory"],
                           best_genome=res.best_genome.to_json(indent=None), wall_s=wall)
                figures[method] = {"best_speed": best["speed"], "best_speed_bl": best["speed_bl"],
                                   "evaluations": res.evaluations, "wall_s": wall,
                                   "best_num_modules": best["num_modules"]}
    finally:
        evaluator.close()
    first = figures[cfg.methods[0]]
    out = {"best_speed": first["best_speed"], "best_speed_bl": first["best_speed_bl"],
           "evaluations": first["evaluations"], "wall_s": timer() - t_run, "methods": figures}
    for evo, base in BASELINE.items():
        if evo in figures and base in figures:
            out[f"{evo}_beats_random"] = figures[evo]["best_speed"] > figures[base]["best_speed"]
            out[f"{evo}_speed_gain"] = figures[evo]["best_speed"] - figures[base]["best_speed"]
    return out


# -- plots ---------------------------------------------------------------------------------

_COLORS = {"coevolution": "tab:blue", "brain_only": "tab:green", "random": "tab:gray",
           "random_brain": "tab:orange"}


def _finals(runs) -> list[dict]:
    return [r for run_ in runs for r in run_.records if r.get("final")]


def plot(runs, out_dir: Path) -> list[Path]:
    """fitness.png (best and mean speed vs evaluations per method: mean over seeds with a 95 %
    band), best_body.png (the fastest body found over all seeds, one box per module; its seed
    in the title), gait.png (head trajectories of each method's best robot, top view, of each
    run's first seed)."""
    plt = pyplot()

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []

    fig, ax = plt.subplots(figsize=(7, 4.5))
    multi = len(runs) > 1
    ls_of = ["-", "-.", (0, (5, 1)), (0, (1, 1))]
    for i, run_ in enumerate(runs):
        gens = [r for r in run_.records if "generation" in r]
        methods = list(dict.fromkeys(r["method"] for r in gens))
        for method in methods:
            per = by_seed(gens, lambda r, m=method: r["method"] == m)
            xs = [[r["evaluations"] for r in rs] for rs in per.values()]
            c = _COLORS.get(method, None)
            pre = f"{run_.label}: " if multi else ""
            seed_band(ax, xs, [[r["best_speed"] for r in rs] for rs in per.values()],
                      f"{pre}{method} best", c, lw=1.8, ls=ls_of[i % len(ls_of)], ragged="hold")
            seed_band(ax, xs, [[r["mean_speed"] for r in rs] for rs in per.values()],
                      f"{pre}{method} generation mean", c, lw=0.9, ls="--", alpha=0.1)
    ax.set_xlabel("evaluations")
    ax.set_ylabel("forward speed (m/s)")
    ax.set_title("locomotion: best-so-far and generation-mean speed")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    paths.append(save(fig, out_dir / "fitness.png", dpi=100))

    finals = _finals(runs)
    if finals:
        best = max(finals, key=lambda r: r["best_speed"])
        paths.append(_draw_body(best, out_dir / "best_body.png"))
        # a one-seed picture: each run's first seed
        fig, ax = plt.subplots(figsize=(6, 5))
        shown = []
        for run_ in runs:
            fs = [r for r in run_.records if r.get("final")]
            if not fs:
                continue
            seed = first_seed(run_)
            seed = seed if any(r["seed"] == seed for r in fs) else fs[0]["seed"]
            shown.append(f"{run_.label} seed {seed}" if multi else f"seed {seed}")
            for r in fs:
                if r["seed"] != seed:
                    continue
                tr = np.asarray(r["trajectory"], dtype=float)
                if tr.size:
                    ax.plot(tr[:, 0], tr[:, 1], color=_COLORS.get(r["method"]), lw=1.2,
                            label=f"{r['method']}: {r['best_speed']:.3f} m/s")
                    ax.plot(tr[-1, 0], tr[-1, 1], "o", color=_COLORS.get(r["method"]), ms=4)
        ax.set_xlabel("x, forward (m)")
        ax.set_ylabel("y (m)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"gait ({', '.join(shown)}): head trajectory of each method's best robot",
                     fontsize=9)
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
        paths.append(save(fig, out_dir / "gait.png", dpi=100))
    return paths


def _draw_body(final: dict, path: Path) -> Path:
    plt = pyplot()

    from modules import CELL, MODULE_TYPES, Genome, layout

    g = Genome.from_json(final["best_genome"])
    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    cells = []
    for p in layout(g):
        mt = MODULE_TYPES[p.node.type]
        x, y, z = (np.asarray(p.cell, dtype=float) - 0.45) * CELL
        s = 0.9 * CELL
        ax.bar3d(x, y, z, s, s, s, color=mt.color[:3], alpha=0.85, shade=True,
                 edgecolor="k", linewidth=0.3)
        cells.append(p.cell)
    c = np.asarray(cells, dtype=float) * CELL
    lo, hi = c.min() - CELL, c.max() + CELL
    ax.set_xlim(lo, hi)
    ax.set_ylim(lo, hi)
    ax.set_zlim(lo, hi)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    from matplotlib.patches import Patch

    ax.legend(handles=[Patch(color=m.color[:3], label=n) for n, m in MODULE_TYPES.items()],
              fontsize=7, loc="upper left")
    ax.set_title(f"best body ({final['method']}, seed {final['seed']}): "
                 f"{g.num_modules} modules, {final['best_speed']:.3f} m/s", fontsize=9)
    return save(fig, path, dpi=100)


KIND = register(Kind(
    name="locomotion",
    schema=LocomotionConfig,
    run=run,
    plot=plot,
    description="evolve modular robots (body+brain, or brain on a fixed body) for forward "
                "speed, against random search",
))


