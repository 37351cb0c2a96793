"""Gaits stay the same under the fast physics of the evolution config.

A fixed dozen of random bodies (2-6 modules, random CPG brains, viable under the default
physics) is rolled out for 3 s in the sandbox under the default physics (1/240 s, 50 solver
iterations, 8 substeps) and under the faster settings at the same tick of 1/30 s (1/120 s,
4 substeps, 20 or 10 iterations). Nothing may blow up and the speeds must agree.

Measured on this dozen (pybullet 3.2.7, deterministic, so the figures are exact here):

=================  ========  ===================  ======================
physics            Spearman  median |rel. diff.|  mean speed fast / dflt
=================  ========  ===================  ======================
1/120 s, 20 it     0.93      0.072                0.978
1/120 s, 10 it     0.94      0.045                0.926
1/120 s, 4 it      0.85      0.14                 0.75  (fails the ratio)
=================  ========  ===================  ======================

For scale: the default against a finer engine (1/480 s, 50 iterations) on 33 viable bodies
gives Spearman 0.91, median relative difference 0.03 and a mean ratio of 1.12; the fast
physics on the same 33: 0.91, 0.12 and 1.03. Six other seeds of a dozen gave Spearman 0.73-0.99
and median differences 0.04-0.12 for 20 iterations. The bounds below leave that margin.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import spearmanr

from ecosystem.sandbox import rollout
from ecosystem.settings import PhysicsSettings, ViabilitySettings
from ecosystem.viability import viability_test
from modules.operators import random_genome

SECONDS = 3.0
DEFAULT = (PhysicsSettings(), 8)                                             # 1/240 s x 8
FAST = (PhysicsSettings(time_step=1 / 120, solver_iterations=20), 4)         # evolution config
FAST10 = (PhysicsSettings(time_step=1 / 120, solver_iterations=10), 4)

MIN_SPEARMAN = 0.8            # measured 0.93 (20 it), 0.94 (10 it)
MAX_MEDIAN_REL = 0.15         # measured 0.072, 0.045
MEAN_RATIO = (0.85, 1.15)     # measured 0.978, 0.926 (4 iterations: 0.75)
MAX_SPEED = 0.5               # m/s; the fastest of the dozen goes 0.2


def _dozen():
    """Twelve random bodies of 2-6 modules that pass the viability test (default physics)."""
    rng = np.random.default_rng(0)
    genomes = []
    while len(genomes) < 12:
        g = random_genome(rng, max_modules=6, max_depth=3, min_modules=2)
        if viability_test(g, ViabilitySettings(), substeps=8).viable:
            genomes.append(g)
    return genomes


@pytest.fixture(scope="module")
def speeds() -> dict[str, np.ndarray]:
    genomes = _dozen()
    out = {}
    for name, (physics, substeps) in (("default", DEFAULT), ("fast", FAST), ("fast10", FAST10)):
        assert substeps * physics.time_step == pytest.approx(1 / 30)
        res = rollout(genomes, SECONDS, substeps=substeps, physics=physics)
        assert not any(r.exploded for r in res), name
        out[name] = np.array([r.speed for r in res])
    out["sizes"] = np.array([g.num_modules for g in genomes])
    return out


def test_bodies_span_sizes(speeds):
    assert speeds["sizes"].min() == 2 and speeds["sizes"].max() == 6


@pytest.mark.parametrize("name", ["fast", "fast10"])
def test_gaits_agree_under_fast_physics(speeds, name):
    a, b = speeds["default"], speeds[name]
    assert np.all(np.isfinite(b)) and b.max() < MAX_SPEED
    rho = spearmanr(a, b)[0]
    rel = np.abs(b - a) / np.maximum(a, 0.01)
    ratio = b.mean() / a.mean()
    assert rho >= MIN_SPEARMAN, (rho, a, b)
    assert np.median(rel) <= MAX_MEDIAN_REL, (np.median(rel), a, b)
    assert MEAN_RATIO[0] <= ratio <= MEAN_RATIO[1], (ratio, a, b)


def test_rollouts_are_deterministic(speeds):
    # the same dozen again under the fast physics: bit-identical speeds (pooled worlds reset)
    res = rollout(_dozen(), SECONDS, substeps=FAST[1], physics=FAST[0])
    assert np.array_equal(np.array([r.speed for r in res]), speeds["fast"])
