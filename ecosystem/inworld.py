"""In-world learning: a living robot goes on improving its brain from what it does in the world
(issue 14 item 3, "continued in-world learning"; seed 000, slides 3.3: lifetime learning of
the controllers of 2-DOF modules).

Why: the school's rollouts are short (0.8 s in ``ecosystem_evolution``), and what they reward
is a start-up lunge more than a gait. A taught brain's speed falls from 0.23 m/s over 0.8 s to
0.04 m/s over 15 s (``benchmarks/ecosystem_transfer.py``), and world speed is 0.02-0.03 m/s.
The world's own steps are long rollouts that cost nothing extra, so a robot can learn from
them.

The rule (choice: the sandbox school's elitist ES, one candidate at a time, made robust to
noisy measurements by re-measuring the incumbent): each robot with ``inworld.enabled`` runs a
(1+1)-ES over its brain parameters (:func:`modules.param_vector`) in consecutive windows of
``inworld.window`` s of its own life, alternating

- an *incumbent* window: the current best brain is run and measured again; its fitness is the
  mean of all its measurements;
- a *trial* window: the incumbent with the Gaussian mutation of :func:`evolution.ea.
  gaussian_mutation` (step ``inworld.sigma`` of each parameter's range, every gene, drawn from
  the world's generator) reflected to the bounds; a trial whose window fitness beats the
  incumbent's mean becomes the incumbent (with that one measurement).

The first window measures the brain the robot was released with. Window fitness
(``inworld.fitness``): ``"displacement"``, the head's net horizontal displacement over the
window / its length (m/s: sustained locomotion in the world, walls and neighbours included), or
``"intake"``, the energy eaten over the window / its length (J/s). When anything else changes
the brain during a window (a repair's re-learning, a rebuilt body), that window is dropped and
the learner starts again from the brain the robot has then. Changing a brain keeps the
oscillators' phases. Lamarckian children inherit the brain their parent runs when it mates
(:meth:`ecosystem.individual.Individual.learned`), which may be a trial.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from evolution.ea import gaussian_mutation, reflect_to_bounds

__all__ = ["Learner", "start", "window_fitness", "advance"]


@dataclass(frozen=True)
class Learner:
    """A robot's in-world (1+1)-ES: the ``incumbent`` parameters, the mean ``fitness`` of its
    ``n`` measurements (None before the first), the parameters ``running`` in the current
    window (a ``trial`` or the incumbent) and where the window began (tick, head ``xy`` in m,
    energy ``gathered`` so far in J)."""

    incumbent: tuple[float, ...]
    fitness: float | None
    n: int
    running: tuple[float, ...]
    trial: bool
    start_tick: int
    start_xy: tuple[float, float]
    start_gathered: float

    def to_state(self) -> dict[str, Any]:
        return {"incumbent": list(self.incumbent), "fitness": self.fitness, "n": self.n,
                "running": list(self.running), "trial": self.trial,
                "start_tick": self.start_tick, "start_xy": list(self.start_xy),
                "start_gathered": self.start_gathered}

    @classmethod
    def from_state(cls, d: dict[str, Any] | None) -> "Learner | None":
        if d is None:
            return None
        return cls(incumbent=tuple(float(v) for v in d["incumbent"]), fitness=d["fitness"],
                   n=int(d["n"]), running=tuple(float(v) for v in d["running"]),
                   trial=bool(d["trial"]), start_tick=int(d["start_tick"]),
                   start_xy=(float(d["start_xy"][0]), float(d["start_xy"][1])),
                   start_gathered=float(d["start_gathered"]))


def start(params: np.ndarray, tick: int, xy: np.ndarray, gathered: float) -> Learner:
    """A learner whose first window measures ``params`` (the brain the robot runs now)."""
    p = tuple(float(v) for v in params)
    return Learner(p, None, 0, p, False, int(tick), (float(xy[0]), float(xy[1])),
                   float(gathered))


def window_fitness(learner: Learner, fitness: str, xy: np.ndarray, gathered: float,
                   seconds: float) -> float:
    """The fitness of the window that ends now, ``seconds`` long (see the module docstring):
    m/s for ``"displacement"``, J/s for ``"intake"``."""
    if fitness == "displacement":
        return float(np.hypot(xy[0] - learner.start_xy[0], xy[1] - learner.start_xy[1])) / seconds
    if fitness == "intake":
        return (float(gathered) - learner.start_gathered) / seconds
    raise ValueError(f"unknown in-world fitness {fitness!r}; use 'displacement' or 'intake'")


def advance(learner: Learner, f: float, rng: np.random.Generator, bounds: np.ndarray,
            sigma: float, tick: int, xy: np.ndarray, gathered: float) -> Learner:
    """Score the window that ends now with fitness ``f`` and begin the next one at ``tick``:
    after a trial (or the first window) the incumbent runs next, after an incumbent window a
    new trial; ``bounds`` ``(n, 2)`` of the parameters; see the module docstring."""
    inc, fit, n = learner.incumbent, learner.fitness, learner.n
    if learner.trial:
        if fit is None or f > fit:
            inc, fit, n = learner.running, float(f), 1
    else:
        fit = float(f) if fit is None else (fit * n + float(f)) / (n + 1)
        n += 1
    trial = not learner.trial
    if trial:
        x = np.asarray(inc, dtype=float)[None, :]
        x = reflect_to_bounds(gaussian_mutation(x, sigma, 1.0, bounds, rng), bounds)[0]
        running = tuple(float(v) for v in x)
    else:
        running = inc
    return Learner(inc, fit, n, running, trial, int(tick), (float(xy[0]), float(xy[1])),
                   float(gathered))
