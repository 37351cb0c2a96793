"""Rollouts: deterministic, independent of batching, world reuse identical to fresh worlds."""

import numpy as np
import pytest

from modules import Genome, World, build, evaluate_json, random_genome, simulate, snake
from modules.phenotype import head_poses


def gens(n, seed0=0):
    return [random_genome(np.random.default_rng(seed0 + s), max_modules=8, min_modules=4)
            for s in range(n)]


def test_same_genome_same_result_whatever_the_batch():
    gs = gens(4)
    batch = simulate(gs, 1.0)
    alone = [simulate([g], 1.0)[0] for g in gs]
    reordered = simulate(gs[::-1], 1.0)[::-1]
    for a, b, c in zip(batch, alone, reordered):
        assert a.to_dict() == b.to_dict() == c.to_dict()


def test_bodies_move_under_their_brains_and_not_without():
    g = snake(4)
    moved = simulate([g], 1.5, control=True)[0]
    still = simulate([g], 1.5, control=False)[0]
    path = np.asarray(moved.trajectory)
    assert np.abs(path[:, :2]).max() > 5e-3      # the CPG moves the head
    assert abs(still.distance) < 1e-3            # an unactuated body stays put
    assert moved.seconds == pytest.approx(1.5)


def test_speed_is_distance_over_time_after_settling():
    r = simulate([snake(4)], 2.0, settle=0.5)[0]
    assert r.speed == pytest.approx(r.distance / 1.5)
    assert r.speed_bl == pytest.approx(r.speed / r.body_length)
    assert r.body_length == pytest.approx(0.5)    # head + 4 modules in a row


def test_reset_world_equals_fresh_world():
    g = gens(1, 11)[0]
    w = World()
    try:
        finals = []
        for _ in range(2):
            r = build(g, w)
            for _ in range(120):
                w.step()
            finals.append(head_poses([r])[0][0].copy())
            w.reset()
        fresh = World()
        r = build(g, fresh)
        for _ in range(120):
            fresh.step()
        finals.append(head_poses([r])[0][0].copy())
        fresh.close()
    finally:
        w.close()
    assert np.array_equal(finals[0], finals[1]) and np.array_equal(finals[0], finals[2])


def test_evaluate_json_matches_simulate():
    gs = gens(2, 5)
    out = evaluate_json(([g.to_json() for g in gs], 1.0, 60.0, 0.5))
    assert out == [r.to_dict() for r in simulate(gs, 1.0)]
    assert [o["hash"] for o in out] == [g.hash() for g in gs]


def test_bad_durations():
    with pytest.raises(ValueError, match="settle"):
        simulate(gens(1), 1.0, settle=2.0)
    assert simulate([], 1.0) == []
    assert isinstance(Genome.from_json(gens(1)[0].to_json()), Genome)


def test_pooled_worlds_reused_after_other_rollouts_give_a_fresh_pools_results(monkeypatch):
    # simulate clears its pooled worlds after a rollout (World.clear, no resetSimulation); a
    # genome rolled out after many others must give what a brand-new pool gives.
    import importlib

    from modules.phenotype import WorldPool
    sim = importlib.import_module("modules.simulate")
    target, others = gens(2, 40), gens(9, 60)
    for k in range(0, 9, 3):
        simulate(others[k:k + 3], 0.8)
    reused = [r.to_dict() for r in simulate(target, 1.0)]
    monkeypatch.setattr(sim, "_worlds", WorldPool().take)
    fresh = [r.to_dict() for r in simulate(target, 1.0)]
    assert reused == fresh
