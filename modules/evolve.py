"""Search loops over genomes: (mu + lambda) body+brain evolution, brain-only EA, random search.

The seed (slides 3.3, "EAs - evolutionary robot controllers", "morphology crossover") evolves a
population of candidate robots evaluated by running them. Here every loop takes a batch
fitness function ``evaluate(genomes) -> speeds`` (higher is better; the caller decides how it
is parallelised) and a budget of ``evaluations``, and reports each generation through
``on_generation(Generation)``.

- :func:`evolve_bodies` — co-evolution of body and brain: a (mu + lambda) EA over tree
  genomes; parents by tournament (size ``tournament``) on speed; a child is the subtree
  :func:`~modules.operators.crossover` of two parents with probability ``p_crossover`` (else a
  copy of one), then :func:`~modules.operators.mutate`; survivors are the best ``mu`` of
  parents and children (ties broken by age, older first, so the loop is deterministic).
- :func:`evolve_brain` — brain-only learning on a fixed body with the real-coded EA of
  :mod:`evolution.ea` (BLX-alpha, Gaussian mutation, tournament, one elite) over the body's
  parameter vector (:func:`~modules.operators.param_vector`); it minimises, so fitness is
  ``-speed``. Re-evaluated elites count against the budget.
- :func:`random_search` — the baseline: independent random genomes (body+brain from
  :func:`~modules.operators.random_genome`, or, with ``body``, uniform random parameters on that
  fixed body), in batches of ``batch`` so that its curve has the same resolution.

The last generation may be cut short so that exactly ``evaluations`` genomes are evaluated.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from evolution.ea import EA, EAConfig
from modules.genome import Genome
from modules.operators import crossover, mutate, param_bounds, param_vector, random_genome, with_params

__all__ = ["Generation", "SearchResult", "evolve_bodies", "evolve_brain", "random_search"]

BatchFitness = Callable[[list[Genome]], list[float]]


@dataclass
class Generation:
    """One generation's report: evaluations so far, best-so-far speed (m/s), the mean and
    best speed of the genomes evaluated in this generation, and the best genome so far."""

    index: int
    evaluations: int
    best: float
    mean: float
    gen_best: float
    best_genome: Genome


@dataclass
class SearchResult:
    """Outcome of a search: the best genome and speed, evaluations used, and the history."""

    best_genome: Genome
    best: float
    evaluations: int
    history: list[Generation] = field(default_factory=list)


def _check_budget(evaluations: int, batch: int) -> None:
    if not isinstance(evaluations, int) or evaluations < 1:
        raise ValueError(f"evaluations must be an int >= 1, got {evaluations!r}")
    if not isinstance(batch, int) or batch < 1:
        raise ValueError(f"population sizes must be ints >= 1, got {batch!r}")


@dataclass
class _Progress:
    """The loops' shared bookkeeping: evaluations used, the best genome so far and its speed,
    and one :class:`Generation` report per generation (to ``history`` and ``on_generation``)."""

    on_generation: Callable[[Generation], None] | None
    best: float = -np.inf
    best_genome: Genome | None = None
    used: int = 0
    history: list[Generation] = field(default_factory=list)

    def evaluated(self, genomes: list[Genome], f: np.ndarray) -> None:
        """Count ``genomes`` (speeds ``f``) and keep the first fastest if it beats the best."""
        self.used += len(genomes)
        i = int(np.argmax(f))
        if f[i] > self.best:
            self.best, self.best_genome = float(f[i]), genomes[i]

    def report(self, g: int, f: np.ndarray) -> None:
        """Report generation ``g``, whose genomes had speeds ``f``."""
        rep = Generation(g, self.used, self.best, float(np.mean(f)), float(np.max(f)), self.best_genome)
        self.history.append(rep)
        if self.on_generation is not None:
            self.on_generation(rep)

    def result(self) -> SearchResult:
        return SearchResult(self.best_genome, float(self.best), self.used, self.history)


def _tournament(fit: np.ndarray, k: int, rng: np.random.Generator) -> int:
    idx = rng.integers(len(fit), size=k)
    return int(idx[np.argmax(fit[idx])])


def evolve_bodies(evaluate: BatchFitness, rng: np.random.Generator, *, evaluations: int,
                  mu: int = 8, lam: int = 8, tournament: int = 3, p_crossover: float = 0.5,
                  max_modules: int = 10, max_depth: int = 5,
                  on_generation: Callable[[Generation], None] | None = None) -> SearchResult:
    """(mu + lambda) co-evolution of body and brain; see the module docstring."""
    _check_budget(evaluations, mu)
    _check_budget(evaluations, lam)
    n0 = min(mu, evaluations)
    pop = [random_genome(rng, max_modules=max_modules, max_depth=max_depth) for _ in range(n0)]
    fit = np.asarray(evaluate(pop), dtype=float)
    age = np.zeros(n0)
    b = int(np.argmax(fit))
    prog = _Progress(on_generation, float(fit[b]), pop[b], n0)
    prog.report(0, fit)
    g = 0
    while prog.used < evaluations:
        g += 1
        n = min(lam, evaluations - prog.used)
        kids = []
        for _ in range(n):
            a = pop[_tournament(fit, tournament, rng)]
            if rng.random() < p_crossover:
                c = crossover(a, pop[_tournament(fit, tournament, rng)], rng)
            else:
                c = a.copy()
            kids.append(mutate(c, rng))
        kf = np.asarray(evaluate(kids), dtype=float)
        prog.evaluated(kids, kf)
        allg = pop + kids
        allf = np.concatenate([fit, kf])
        alla = np.concatenate([age + 1, np.zeros(n)])
        order = np.lexsort((-alla, -allf))[:mu]
        pop = [allg[j] for j in order]
        fit, age = allf[order], alla[order]
        prog.report(g, kf)
    return prog.result()


def evolve_brain(evaluate: BatchFitness, body: Genome, rng: np.random.Generator, *,
                 evaluations: int, pop_size: int = 8, tournament: int = 3,
                 on_generation: Callable[[Generation], None] | None = None) -> SearchResult:
    """Brain-only EA (:class:`evolution.ea.EA`) on the fixed ``body``; see the module docstring."""
    _check_budget(evaluations, pop_size)
    bounds = param_bounds(body)
    ea = EA(bounds, rng, EAConfig(pop_size=max(2, pop_size), generations=0, elite=1,
                                  tournament=tournament, mutation_rate=0.2,
                                  mutation_sigma=0.1),
            init=param_vector(body))
    prog = _Progress(on_generation, best_genome=body)
    g = 0
    while prog.used < evaluations:
        x = ea.ask()
        n = min(len(x), evaluations - prog.used)
        genomes = [with_params(body, row) for row in x[:n]]
        f = np.asarray(evaluate(genomes), dtype=float)
        prog.evaluated(genomes, f)
        if n == len(x):
            ea.tell(-f)
        prog.report(g, f)
        g += 1
    return prog.result()


def random_search(evaluate: BatchFitness, rng: np.random.Generator, *, evaluations: int,
                  batch: int = 8, body: Genome | None = None, max_modules: int = 10,
                  max_depth: int = 5,
                  on_generation: Callable[[Generation], None] | None = None) -> SearchResult:
    """Random search with the same budget: random genomes (or random brains on ``body``)."""
    _check_budget(evaluations, batch)
    prog = _Progress(on_generation)
    g = 0
    bounds = param_bounds(body) if body is not None else None
    while prog.used < evaluations:
        n = min(batch, evaluations - prog.used)
        if body is None:
            genomes = [random_genome(rng, max_modules=max_modules, max_depth=max_depth)
                       for _ in range(n)]
        else:
            genomes = [with_params(body, rng.uniform(bounds[:, 0], bounds[:, 1]))
                       for _ in range(n)]
        f = np.asarray(evaluate(genomes), dtype=float)
        prog.evaluated(genomes, f)
        prog.report(g, f)
        g += 1
    return prog.result()
