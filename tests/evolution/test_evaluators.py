"""Evaluators: same ordered results from serial, process pool and Ray; clear errors."""

import builtins
import importlib.util

import numpy as np
import pytest

from evolution.evaluators import (
    ProcessPoolEvaluator,
    RayEvaluator,
    SerialEvaluator,
    make_evaluator,
)


def seeded_fitness(seed: int) -> float:
    """A deterministic but non-trivial function of its input (module level: picklable)."""
    rng = np.random.default_rng(seed)
    return float(rng.normal(size=50).sum() + seed)


ITEMS = [7, 3, 11, 0, 5, 2, 9, 1]
EXPECTED = [seeded_fitness(s) for s in ITEMS]   # the direct loop


def test_serial_matches_direct_loop():
    assert SerialEvaluator().map(seeded_fitness, ITEMS) == EXPECTED


def test_process_pool_same_results_in_order():
    with ProcessPoolEvaluator(2) as ev:
        assert ev.map(seeded_fitness, ITEMS) == EXPECTED
        assert ev.map(seeded_fitness, []) == []
        assert ev.map(seeded_fitness, ITEMS[::-1]) == EXPECTED[::-1]


def _fails(x: int) -> int:
    raise ValueError(f"bad item {x}")


def test_submit_gives_futures_of_the_same_results():
    futs = [SerialEvaluator().submit(seeded_fitness, x) for x in ITEMS]
    assert [f.result() for f in futs] == EXPECTED
    with pytest.raises(ValueError, match="bad item 4"):
        SerialEvaluator().submit(_fails, 4).result()
    with ProcessPoolEvaluator(2) as ev:
        futs = [ev.submit(seeded_fitness, x) for x in ITEMS]
        assert [f.result() for f in futs] == EXPECTED
        with pytest.raises(ValueError, match="bad item 4"):
            ev.submit(_fails, 4).result()


@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="ray not importable")
def test_ray_same_results_in_order():
    ev = RayEvaluator(num_cpus=2)
    try:
        assert ev.map(seeded_fitness, ITEMS) == EXPECTED
    finally:
        ev.close()


def test_make_evaluator_kinds():
    assert isinstance(make_evaluator("local", 1, None), SerialEvaluator)
    ev = make_evaluator("local", 3, None)
    assert isinstance(ev, ProcessPoolEvaluator) and ev.workers == 3
    ev.close()


@pytest.mark.parametrize("backend,workers,exc", [("gpu", 1, ValueError), ("local", 0, ValueError),
                                                 ("local", 1.5, TypeError)])
def test_make_evaluator_bad_input(backend, workers, exc):
    with pytest.raises(exc, match="backend|workers"):
        make_evaluator(backend, workers, None)


def test_ray_missing_gives_clear_error(monkeypatch):
    real_import = builtins.__import__

    def fake_import(name, *args, **kw):
        if name == "ray" or name.startswith("ray."):
            raise ImportError("No module named 'ray'")
        return real_import(name, *args, **kw)

    monkeypatch.setattr(builtins, "__import__", fake_import)
    with pytest.raises(ImportError, match="backend='local'"):
        make_evaluator("ray", 2, None)
