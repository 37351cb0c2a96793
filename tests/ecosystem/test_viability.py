import pytest

from ecosystem import ViabilitySettings, rollout, viability_test
from modules.genome import Genome, Node

CFG = ViabilitySettings(seconds=0.5, min_speed=0.0)


def _bent(with_brick_below: bool) -> Genome:
    # a joint on the head's top, bent 30 deg by a constant offset, carrying a brick on its
    # right face; a second brick on the head's right face lies where that brick swings
    kids = {"top": Node("joint", 0, (0.0, 0.0, -0.5, 0.0, 0.0, -0.5), {"right": Node("brick")})}
    if with_brick_below:
        kids["right"] = Node("brick")
    return Genome(Node("head", 0, (), kids))


def test_a_module_in_the_way_of_a_bending_joint_is_a_self_collision():
    assert viability_test(_bent(True), CFG, substeps=8).reason == "self_collision"
    assert viability_test(_bent(False), CFG, substeps=8).viable


def test_a_head_alone_cannot_move():
    v = viability_test(Genome(Node("head")), ViabilitySettings(seconds=0.5), substeps=8)
    assert not v.viable and v.reason == "cannot_move" and v.speed < 0.01


def test_a_body_over_the_world_limit_cannot_be_built():
    g = _bent(True)
    v = viability_test(g, CFG, substeps=8, max_modules=g.num_modules - 1)
    assert v.reason == "cannot_build"


def test_an_invalid_genome_cannot_be_built():
    g = _bent(False)
    g.root.children["top"].rotation = 7
    assert viability_test(g, CFG, substeps=8).reason == "cannot_build"


def test_sandbox_results_do_not_depend_on_the_batch():
    a, b = _bent(False), _bent(True)
    both = rollout([a, b], 0.5, substeps=8, target="source")
    alone = rollout([b], 0.5, substeps=8, target="source")
    assert both[1] == alone[0]
    assert both[0].start_distance == pytest.approx(0.8)


def test_a_locked_joint_does_not_follow_the_brain():
    g = Genome(Node("head", 0, (), {"front": Node("joint", 0, (1.0, 0.0, 0.0, 1.0, 1.5, 0.0),
                                                  {"front": Node("brick")})}))
    free = rollout([g], 1.0, substeps=8)[0]
    locked = rollout([g], 1.0, substeps=8, locked=[{("root/front", 0), ("root/front", 1)}])[0]
    assert locked.displacement < 0.2 * free.displacement


def test_unknown_target_is_refused():
    with pytest.raises(ValueError, match="target must be one of"):
        rollout([_bent(False)], 0.5, substeps=8, target="food")


def test_sandbox_rollouts_in_reused_worlds_equal_rollouts_in_fresh_worlds(monkeypatch):
    # the sandbox clears its pooled worlds (modules.World.clear) instead of resetting them;
    # every result must be the one of fresh worlds, in any order of bodies and targets
    import numpy as np

    from ecosystem import sandbox
    from ecosystem.settings import PhysicsSettings
    from modules import World, random_genome
    from modules.operators import param_bounds, param_vector, with_params

    rng = np.random.default_rng(7)
    # a module on the head's front face is in the range sensors' view from the first tick
    front = Genome(Node("head", 0, (), {"front": Node("joint", 0, (0.8, 0.0, 0.0, 0.8, 1.5, 0.0),
                                                      {"front": Node("brick")})}))
    bodies = [random_genome(rng, max_modules=5, min_modules=3) for _ in range(2)] + [_bent(False),
                                                                                    front]
    brains = []
    for g in bodies:
        b, x = param_bounds(g), param_vector(g)
        brains.append([g] + [with_params(g, x + rng.normal(0, 0.2, x.shape) * (b[:, 1] - b[:, 0]))
                             for _ in range(2)])
    plan = [(0, None), (0, "source"), (1, "mate"), (0, "mate"), (2, None), (2, "source"),
            (1, None), (1, None), (3, None), (3, "mate"), (3, "mate")]
    ph = PhysicsSettings(time_step=1 / 120, solver_iterations=20)

    def run_plan():
        return [rollout(brains[i], 0.5, substeps=4, target=t, physics=ph,
                        check_self_collision=(i == 2)) for i, t in plan]

    reused = run_plan()
    opened = []

    def fresh_worlds(n, time_step, solver_iterations):
        ws = [World(time_step=time_step, solver_iterations=solver_iterations) for _ in range(n)]
        opened.extend(ws)
        return ws

    monkeypatch.setattr(sandbox, "_worlds", fresh_worlds)
    try:
        fresh = run_plan()
    finally:
        for w in opened:
            w.close()
    assert reused == fresh
    assert len({r.speed for rs in fresh for r in rs}) > 10   # the brains differ: a real test


def _toppling() -> Genome:
    # no joints, so no brain: the head stands on one brick and a two-brick arm on its right
    # pulls it over under gravity alone
    return Genome(Node("head", 0, (), {"bottom": Node("brick"),
                                       "right": Node("brick", 0, (), {"front": Node("brick")})}))


def test_a_fall_from_the_build_pose_is_not_speed_once_settled():
    g = _toppling()
    fell = rollout([g], 1.5, substeps=8)[0]
    settled = rollout([g], 1.5, substeps=8, settle=1.5)[0]
    assert fell.displacement > 0.05          # the fall, read as 0.05 m/s of "speed"
    assert settled.displacement < 1e-3       # lying still after it
    fast = ViabilitySettings(seconds=1.5, settle=0.0)
    assert viability_test(g, fast, substeps=8).viable
    v = viability_test(g, ViabilitySettings(seconds=1.5, settle=1.5), substeps=8)
    assert not v.viable and v.reason == "cannot_move"


def test_the_measured_window_starts_where_settling_ends():
    # same ticks, same physics: the distance to the target after `settle` s of one rollout is
    # the distance at the end of a rollout of `settle` s
    g = Genome(Node("head", 0, (), {"front": Node("joint", 0, (1.0, 0.0, 0.0, 1.0, 1.5, 0.0),
                                                  {"front": Node("brick")})}))
    first = rollout([g], 0.6, substeps=8, target="source")[0]
    window = rollout([g], 0.4, substeps=8, target="source", settle=0.6)[0]
    assert first.start_distance == pytest.approx(0.8)
    assert window.start_distance == first.end_distance
    assert window.start_distance != pytest.approx(0.8, abs=1e-3)


def test_a_negative_settle_is_refused():
    with pytest.raises(ValueError, match="settle must be >= 0"):
        rollout([_bent(False)], 0.5, substeps=8, settle=-1.0)
