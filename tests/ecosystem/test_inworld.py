"""In-world learning (ecosystem/inworld.py): the (1+1)-ES windows by hand, its mutation step,
and a world whose robots learn as they live and resume exactly from a snapshot."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from ecosystem import Ecosystem, settings_from_dict
from ecosystem.inworld import Learner, advance, start, window_fitness
from modules.operators import param_vector
from tests.ecosystem.conftest import tiny

BOUNDS = np.array([[0.0, 1.0], [-2.0, 2.0]])


def test_windows_alternate_incumbent_and_trial_by_hand():
    rng = np.random.default_rng(0)
    l0 = start(np.array([0.5, 0.0]), 0, np.zeros(2), 0.0)
    assert not l0.trial and l0.fitness is None and l0.running == (0.5, 0.0)
    l1 = advance(l0, 0.2, rng, BOUNDS, 0.05, 30, np.zeros(2), 0.0)     # first window measured
    assert (l1.incumbent, l1.fitness, l1.n, l1.trial) == ((0.5, 0.0), 0.2, 1, True)
    assert l1.running != l1.incumbent and all(lo <= v <= hi for v, (lo, hi) in
                                              zip(l1.running, BOUNDS))
    l2 = advance(l1, 0.1, rng, BOUNDS, 0.05, 60, np.zeros(2), 0.0)     # worse trial: dropped
    assert (l2.incumbent, l2.fitness, l2.n, l2.trial) == ((0.5, 0.0), 0.2, 1, False)
    assert l2.running == l2.incumbent
    l3 = advance(l2, 0.4, rng, BOUNDS, 0.05, 90, np.zeros(2), 0.0)     # incumbent re-measured
    assert l3.fitness == pytest.approx((0.2 + 0.4) / 2) and l3.n == 2 and l3.trial
    l4 = advance(l3, 0.35, rng, BOUNDS, 0.05, 120, np.ones(2), 3.0)    # beats the mean 0.3
    assert (l4.incumbent, l4.fitness, l4.n) == (l3.running, 0.35, 1)
    assert (l4.start_tick, l4.start_xy, l4.start_gathered) == (120, (1.0, 1.0), 3.0)
    assert Learner.from_state(l4.to_state()) == l4


def test_trial_step_is_sigma_of_each_range():
    rng = np.random.default_rng(1)
    lr = advance(start(np.array([0.5, 0.0]), 0, np.zeros(2), 0.0), 0.0, rng, BOUNDS, 0.05, 1,
                 np.zeros(2), 0.0)
    inc = np.array(lr.incumbent)
    steps = []
    for _ in range(2000):     # every trial is drawn from the same incumbent
        dropped = advance(lr, -1.0, rng, BOUNDS, 0.05, 2, np.zeros(2), 0.0)
        nxt = advance(dropped, 0.0, rng, BOUNDS, 0.05, 3, np.zeros(2), 0.0)
        steps.append(np.array(nxt.running) - inc)
    sd = np.std(steps, axis=0)
    assert sd == pytest.approx([0.05 * 1.0, 0.05 * 4.0], rel=0.08)


def test_window_fitness_displacement_and_intake():
    lr = start(np.zeros(2), 0, np.array([1.0, 2.0]), 5.0)
    assert window_fitness(lr, "displacement", np.array([4.0, 6.0]), 9.0, 10.0) == pytest.approx(0.5)
    assert window_fitness(lr, "intake", np.array([4.0, 6.0]), 9.0, 10.0) == pytest.approx(0.4)
    with pytest.raises(ValueError, match="displacement"):
        window_fitness(lr, "speed", np.zeros(2), 0.0, 1.0)


@pytest.mark.parametrize("bad", [{"window": 0.0}, {"sigma": 0.0}, {"fitness": "speed"}])
def test_bad_inworld_settings_are_refused_naming_the_key(bad):
    with pytest.raises(ValidationError, match=next(iter(bad))):
        settings_from_dict({"inworld": {"enabled": True, **bad}})


def _run(s, ticks, eco=None):
    events = []
    for _ in range(ticks):
        eco.tick()
        events += eco.drain_events()
    return events, eco.stats()


def test_robots_learn_in_the_world_and_resume_exactly():
    s = tiny(inworld={"enabled": True, "window": 0.5}, max_age=100.0)
    with Ecosystem(s, 0) as eco:
        released = {i.id: param_vector(i.body) for i in eco.living}
        _run(s, 60, eco)
        st = eco.canonicalize()
        assert any(i.learner is not None and i.learner.n >= 1 for i in eco.living)
        assert any(not np.array_equal(param_vector(i.body), released[i.id])
                   for i in eco.living if i.id in released)
        a = _run(s, 60, eco)
        windows = eco.counts["inworld_windows"]
    assert a[1]["inworld_windows"] == windows > 0
    with Ecosystem(s, 0, state=st) as resumed:
        b = _run(s, 60, resumed)
    assert a == b


def test_without_inworld_learning_brains_stay_as_released():
    s = tiny(max_age=100.0)
    with Ecosystem(s, 0) as eco:
        released = {i.id: param_vector(i.body) for i in eco.living}
        _, st = _run(s, 60, eco)
        assert all(np.array_equal(param_vector(i.body), released[i.id])
                   for i in eco.living if i.id in released)
        assert all(i.learner is None for i in eco.living)
    assert "inworld_windows" not in st
