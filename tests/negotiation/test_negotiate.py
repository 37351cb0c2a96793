"""Whole negotiations: agreement, the shrinking rule, multilateral covers, search, determinism."""

import itertools

import numpy as np
import pytest
import shapely

from agents import Negotiator, NegotiatorConfig, Robot
from agents.utility import PartStats, evaluate_part
from evolution import EAConfig
from negotiation import (AreaTask, CommRangeTask, ForagingTask, PerimeterTask, TargetPointsTask,
                         Task, centralized_plan, negotiate, plan_ratios)
from tests.negotiation.helpers import ScriptedAgent

RECT = [[0, 0], [60, 0], [60, 40], [0, 40]]
# the seed-literal path (no horizon: claims shrink by delta from the ideal dim, deadlines bind)
CFG = NegotiatorConfig(delta=0.9, ea=EAConfig(pop_size=14, generations=8))


def team(n):
    specs = [((0, 0), 2.0, 2.0), ((60, 40), 1.0, 2.0), ((60, 0), 1.5, 1.0), ((0, 40), 1.2, 2.5), ((30, -10), 2.5, 1.0)]
    return [Robot(f"r{i}", p, speed=v, sensor_width=w) for i, (p, v, w) in enumerate(specs[:n])]


@pytest.mark.parametrize("R", [2, 3])
def test_area_negotiation_agrees_on_a_disjoint_cover_near_the_optimum(R):
    task = AreaTask(RECT, deadline_s=500 if R == 2 else 420)
    robots = team(R)
    res = negotiate(task, robots, rng=0, config=CFG)
    assert res.agreed and res.reason == "agreed"
    parts = task.split(res.offer, R)
    assert shapely.union_all(parts).area == pytest.approx(task.total())
    assert all(a.intersection(b).area < 1e-6 for a, b in itertools.combinations(parts, 2))
    assert sum(res.dims.values()) == pytest.approx(task.total())
    assert all(res.feasible.values())
    plan = centralized_plan(task, robots)
    ratios = plan_ratios(plan, res.times_s, {r.name: res.times_s[r.name] for r in robots})
    assert 1.0 <= ratios["makespan_ratio"] < 1.2


def test_claims_shrink_by_delta_until_the_floor():
    task = AreaTask(RECT, deadline_s=1000)
    robots = team(2)
    ags = [Negotiator(r, task, i, 2, np.random.default_rng(i), NegotiatorConfig(delta=0.8, ea=CFG.ea))
           for i, r in enumerate(robots)]
    res = negotiate(task, robots, agents=ags)
    assert res.rounds >= 4
    for i, rec_name in enumerate(["r0", "r1"]):
        claims = [h["dims"][rec_name] for h in res.history if h["proposer"] == rec_name]
        d0 = ags[i].ideal_dim()
        floor = ags[i].floor_dim()
        expected = [max(0.8 ** k * d0, floor) for k in range(len(claims))]
        np.testing.assert_allclose(claims, np.minimum(expected, d0), rtol=1e-9)


def test_identical_seed_gives_identical_negotiation():
    task = AreaTask(RECT, deadline_s=500)
    a = negotiate(task, team(2), rng=3, config=CFG)
    b = negotiate(task, team(2), rng=3, config=CFG)
    np.testing.assert_array_equal(a.offer, b.offer)
    assert a.history == b.history and a.messages == b.messages


def test_robot_that_cannot_do_anything_gets_an_empty_part():
    task = AreaTask(RECT, deadline_s=500)
    robots = team(2) + [Robot("weak", (0, 0), speed=1.0, battery=10.0, power=100.0)]
    res = negotiate(task, robots, rng=0, config=CFG)
    assert res.agreed and res.dims["weak"] == pytest.approx(0.0, abs=1e-9)
    assert sum(res.dims.values()) == pytest.approx(task.total())


def test_five_robot_area_negotiation_agrees():
    task = AreaTask(RECT, deadline_s=240)
    res = negotiate(task, team(5), rng=0, config=CFG)
    assert res.agreed and len(res.dims) == 5
    assert sum(res.dims.values()) == pytest.approx(task.total())


def test_discrete_tasks_agree_on_a_full_assignment():
    pts = [[5, 5], [50, 35], [55, 5], [10, 30], [30, 20]]
    task = TargetPointsTask(pts, value_per_point=100.0, deadline_s=120)
    res = negotiate(task, team(3), rng=0, config=CFG)
    assert res.agreed and sum(res.dims.values()) == len(pts)
    assert sorted(sum(res.allocation.values(), [])) == list(range(len(pts)))
    objs = [[5, 5, 200], [50, 35, 150], [55, 5, 300], [10, 30, 120]]
    res = negotiate(ForagingTask(objs), team(2), rng=0, config=CFG)
    assert res.agreed and sum(res.dims.values()) == pytest.approx(770)


def test_relays_need_the_fly_skill_and_one_robot_each():
    relays = [[10, 10, 0, 30], [30, 20, 5, 30], [50, 30, 0, 30]]
    robots = [Robot("flyer", (0, 0), speed=2.0, skills=["fly"]), Robot("b", (60, 40), speed=1.0),
              Robot("c", (60, 0), speed=1.5)]
    res = negotiate(CommRangeTask(relays, value_per_relay=100.0), robots, rng=0, config=CFG)
    assert res.agreed
    assert res.allocation["flyer"] == [1]                 # the aerial relay
    assert all(len(v) == 1 for v in res.allocation.values())


def test_perimeter_negotiation_splits_the_curve():
    task = PerimeterTask(RECT, value_per_m=3.0, deadline_s=90)
    res = negotiate(task, team(3), rng=0, config=CFG)
    assert res.agreed and sum(res.dims.values()) == pytest.approx(200.0)


def test_target_points_use_complete_search():
    task = TargetPointsTask([[0, 0], [10, 0], [0, 10]], value_per_point=50.0)
    n = Negotiator(team(2)[0], task, 0, 2, np.random.default_rng(0), CFG)
    assert n._candidates is not None and len(n._candidates) == 8
    # complete search: the ideal part is the true best over all 8 assignments
    u, ok, _ = n.evaluate(n._candidates)
    n.ideal_dim()
    assert n._u_ideal == pytest.approx(np.max(np.where(ok, u, -np.inf)))


def test_search_warm_starts_from_the_last_best():
    area = AreaTask(RECT, deadline_s=1000)
    cfg = NegotiatorConfig(ea=EAConfig(pop_size=4, generations=0, elite=1))
    m = Negotiator(team(2)[0], area, 0, 2, np.random.default_rng(0), cfg)
    fs = [m._search("desired", 1000.0, use_claims=False)[1] for _ in range(6)]
    assert np.all(np.diff(fs) <= 1e-12)                 # never loses its last best
    assert m._memory["desired"].shape == (4, area.n_params(2))


def test_accepts_exactly_when_offered_at_least_its_next_demand():
    task = AreaTask(RECT, deadline_s=1000)
    r = team(2)[1]                                      # starts at (60, 40)
    n = Negotiator(r, task, 1, 2, np.random.default_rng(0), CFG)
    n.k = 3                                             # as after three own offers
    thr = n.desired_utility()
    assert thr < n._u_ideal
    # strips along x, seat 1 last (nearest to its start), of growing size
    offers = [np.array([0.0, 1 - f, f, 0.0, 1.0]) for f in np.linspace(0.05, 0.95, 19)]
    for x in offers:
        u = n.utility_of(x)
        assert n.respond(x, 0) == (np.isfinite(u) and u >= thr - 1e-9 * n._u_scale)
    assert any(n.respond(x, 0) for x in offers) and not all(n.respond(x, 0) for x in offers)


def test_negotiator_rejects_bad_setup():
    with pytest.raises(ValueError, match="delta"):
        NegotiatorConfig(delta=1.0)
    with pytest.raises(TypeError, match="Robot"):
        Negotiator({"speed": 1}, AreaTask(RECT), 0, 2, np.random.default_rng(0))
    with pytest.raises(ValueError, match="seat"):
        Negotiator(team(1)[0], AreaTask(RECT), 2, 2, np.random.default_rng(0))


def test_counter_offers_reduce_the_overlap_between_claims():
    """The claims' total overlap (area claimed by more than one robot) falls round by round."""
    task = AreaTask(RECT, deadline_s=600)
    robots = team(3)
    offers = []

    class Rec(Negotiator):
        def propose(self):
            x = super().propose()
            offers.append((self.seat, x))
            return x

    ags = [Rec(r, task, i, 3, np.random.default_rng(i), CFG) for i, r in enumerate(robots)]
    res = negotiate(task, robots, agents=ags)
    assert res.agreed
    last, overlaps = {}, []
    for s, x in offers:
        last[s] = x
        if len(last) == 3:
            count = np.sum([task.labels(last[j], 3)[0] == j for j in range(3)], axis=0)
            overlaps.append(float(np.maximum(count - 1, 0) @ task.element_weights))
    assert len(overlaps) >= 5
    assert np.all(np.diff(overlaps) <= 0.01 * task.total())
    assert overlaps[-1] < 0.25 * overlaps[0]


def test_history_read_after_the_run_equals_the_records_of_each_round():
    task = AreaTask(RECT, deadline_s=500)
    seen = []
    live = negotiate(task, team(2), rng=5, config=CFG, on_round=seen.append)
    later = negotiate(task, team(2), rng=5, config=CFG)
    assert len(later.history) == later.rounds == live.rounds
    assert later.history == seen == live.history
    assert later == later and later.history is later.history


class _ReusedBuffer(ScriptedAgent):
    """A test agent that writes every offer into the same array (conceding 1 % a round)."""

    def __init__(self, seat):
        self.seat, self.buf, self.k = seat, np.zeros(5), 0

    def propose(self):
        self.k += 1
        mine = max(0.0, 1.0 - 0.01 * self.k)
        self.buf[:] = [0.0, mine, 1.0 - mine, 0.0, 1.0] if self.seat == 0 else [0.0, 1.0 - mine, mine, 0.0, 1.0]
        return self.buf


def test_history_keeps_each_rounds_offer_when_an_agent_reuses_its_array():
    task = AreaTask(RECT, deadline_s=500)
    res = negotiate(task, team(2), agents=[_ReusedBuffer(0), _ReusedBuffer(1)], max_rounds=6)
    r0 = [h["dims"]["r0"] for h in res.history]
    assert res.reason == "round_limit" and len(set(r0)) == 6


class _Good1D(Task):
    """A 1-D divisible good (offer = [seat 0's share]) whose part stats are elementwise."""

    type = "good1d_test"
    divisible = True
    rowwise_stats = True

    def n_params(self, R):
        return 1

    def bounds(self, R):
        return np.array([[0.0, 1.0]])

    def total(self):
        return 1.0

    def dims(self, X, R):
        x = np.atleast_2d(X)[:, :1]
        return np.concatenate([x, 1.0 - x], axis=1)

    @property
    def element_weights(self):
        return np.full(10, 0.1)

    def labels(self, X, R):
        return ((np.arange(10) + 0.5)[None, :] / 10 >= np.atleast_2d(X)[:, :1]).astype(np.int64)

    calls = 0

    def part_stats(self, X, R, i, position):
        self.calls += 1
        d = self.dims(X, R)[:, i]
        # travel and a sweep so that speed and sensor width matter
        return PartStats(dim=d, reward=7.0 * d, travel_m=np.hypot(position[0], position[1]) * (d > 0),
                         path_m=np.zeros(len(d)), sweep_m2=3.0 * d)

    def describe_part(self, x, R, i):
        return {"share": float(x[0]) if i == 0 else 1.0 - float(x[0])}


class _Recorder(ScriptedAgent):
    """Concedes 3 % of the good a round from demanding it all; never accepts; keeps its offers."""

    def __init__(self, seat, offers):
        self.seat, self.offers, self.k = seat, offers, 0

    def propose(self):
        self.k += 1
        mine = 1.0 - 0.03 * self.k
        x = np.array([mine if self.seat == 0 else 1.0 - mine])
        self.offers.append(x.copy())
        return x


def _direct_history(task, robots, offers):
    """Each round's dims and utilities the plain way: one offer, one robot at a time."""
    R = len(robots)
    out = []
    for x in offers:
        X = np.asarray(x, dtype=float)[None, :]
        dims, utils = {}, {}
        for i, r in enumerate(robots):
            st = task.part_stats(X, R, i, r.position)
            dims[r.name] = float(st.dim[0])
            utils[r.name] = float(evaluate_part(r, st, task.deadline_s).utility[0])
        out.append((dims, utils))
    return out


@pytest.mark.parametrize("rowwise", [True, False])
def test_history_values_are_bitwise_those_of_a_direct_loop(rowwise):
    task = _Good1D(deadline_s=40.0) if rowwise else type("_PerRound", (_Good1D,), {"rowwise_stats": False})(
        deadline_s=40.0)
    robots = [Robot("a", (3.0, 4.0), speed=0.7, sensor_width=0.3, cost_per_s=0.11),
              Robot("b", (-1.0, 2.0), speed=1.3, sensor_width=0.9, cost_per_s=0.07)]
    offers = []
    res = negotiate(task, robots, agents=[_Recorder(0, offers), _Recorder(1, offers)], max_rounds=17)
    assert res.reason == "round_limit" and len(offers) == 17 == len(res.history)
    assert task.calls == (2 if rowwise else 2 * 17)      # all rounds in one call per robot, or each
    for k, (h, (dims, utils)) in enumerate(zip(res.history, _direct_history(task, robots, offers))):
        assert h["round"] == k + 1 and h["proposer"] == "ab"[k % 2]
        assert h["dims"] == dims and h["utilities"] == utils          # == on floats: bitwise here
        assert list(h) == ["round", "proposer", "dims", "utilities", "claims", "accepts", "messages"]
        assert all(type(v) is float for v in [*h["dims"].values(), *h["utilities"].values()])
        assert h["claims"] == {"a": None, "b": None} and h["accepts"] == 0
    # the values differ from round to round (the test would not see a misaligned record)
    assert len({h["utilities"]["a"] for h in res.history}) == 17


def test_rowwise_stats_of_the_test_good_hold_row_by_row():
    task = _Good1D()
    X = np.random.default_rng(0).random((9, 1))
    for i, pos in ((0, (3.0, 4.0)), (1, (-1.0, 2.0))):
        batch = task.part_stats(X, 2, i, pos)
        for k in range(len(X)):
            one = task.part_stats(X[k:k + 1], 2, i, pos)
            for f in ("dim", "reward", "travel_m", "path_m", "sweep_m2"):
                assert getattr(batch, f)[k] == getattr(one, f)[0]
