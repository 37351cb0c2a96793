"""Phenotype: bodies build with the genome's joints and limits, sensors are ray casts, no leaks."""

import math

import numpy as np
import pybullet as pb
import pytest

from modules import (CELL, HEAD, JOINT, BrainParams, Genome, Node, World, WorldPool, apply_targets,
                     build, joint_states, random_genome, read_ranges, remove, snake)
from modules.phenotype import read_ranges_apart


@pytest.fixture
def world():
    w = World()
    yield w
    w.close()


def test_links_and_joints_match_the_genome(world):
    g = random_genome(np.random.default_rng(3), max_modules=10, min_modules=6)
    r = build(g, world)
    n_joint = sum(p.node.type == "joint" for p in g.nodes())
    n_brick = sum(p.node.type == "brick" for p in g.nodes())
    assert pb.getNumJoints(r.body, physicsClientId=world.client) == 2 * n_joint + n_brick
    assert r.num_dof == 2 * n_joint == g.num_dof
    for j in r.joints:
        assert pb.getJointInfo(r.body, j, physicsClientId=world.client)[2] == pb.JOINT_REVOLUTE
    mass = sum(pb.getDynamicsInfo(r.body, k, physicsClientId=world.client)[0]
               for k in range(-1, r.links))
    expected = sum({"head": HEAD.mass, "joint": JOINT.mass, "brick": 0.06}[p.node.type]
                   for p in g.nodes())
    assert mass == pytest.approx(expected)


def test_rest_pose_places_modules_on_their_lattice_cells(world):
    g = snake(3)
    r = build(g, world)
    # the snake hangs off the head's rear: module k's centre is k cells behind the head
    head = np.asarray(pb.getBasePositionAndOrientation(r.body, physicsClientId=world.client)[0])
    bodies = [j for j in r.joints[1::2]]    # the second link of each joint module is its body
    for k, link in enumerate(bodies, start=1):
        com = np.asarray(pb.getLinkState(r.body, link, physicsClientId=world.client)[0])
        assert com == pytest.approx(head + np.array([-k * CELL, 0, 0]), abs=1e-6)


def test_joints_respect_limits_and_speed(world):
    r = build(snake(3), world)
    peak_v = 0.0
    for k in range(480):
        apply_targets(r, np.full(r.num_dof, 5.0 if k < 240 else -5.0))
        world.step()
        q, dq = joint_states(r)
        free = np.abs(q) < JOINT.joint_limit - 0.05     # away from the end stops
        if k < 240 and free.any():   # the first swing, before any end-stop impact
            peak_v = max(peak_v, float(np.abs(dq[free]).max()))
        assert np.all(np.abs(q) <= JOINT.joint_limit + 0.02)
    q, _ = joint_states(r)
    assert q == pytest.approx(-np.full(r.num_dof, JOINT.joint_limit), abs=0.05)
    assert JOINT.max_speed * 0.9 <= peak_v <= JOINT.max_speed * 1.02


def test_hard_joint_limits_hold_against_the_motor(world):
    # bypass the servo's clipping: drive every joint at full torque towards +inf
    r = build(snake(3), world)
    pb.setJointMotorControlArray(r.body, r.joints, pb.VELOCITY_CONTROL,
                                 targetVelocities=[5.0] * r.num_dof,
                                 forces=r.max_torque.tolist(), physicsClientId=world.client)
    for _ in range(360):
        world.step()
        q, _ = joint_states(r)
        assert np.all(q <= JOINT.joint_limit + 0.03)    # the stop yields ~1 degree on impact
    assert q == pytest.approx(np.full(r.num_dof, JOINT.joint_limit), abs=0.03)


def test_range_sensor_reads_distance_to_a_wall(world):
    g = Genome(Node("head"), BrainParams())
    r = build(g, world)
    wall_x = 1.0
    col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.05, 3, 1], physicsClientId=world.client)
    pb.createMultiBody(0, col, -1, [wall_x + 0.05, 0, 0.5], physicsClientId=world.client)
    ranges = read_ranges([r])[0]
    a = HEAD.sensor_angles[0]
    start = (HEAD.size / 2 + 0.002) * math.cos(a)
    expected = (wall_x - start) / math.cos(a)       # along the ray at 20 degrees off axis
    assert ranges == pytest.approx([expected, expected], abs=1e-3)
    # no wall: the full range
    remove(r)
    w2 = World()
    try:
        r2 = build(g, w2)
        assert read_ranges([r2])[0] == pytest.approx([HEAD.sensor_range] * 2)
    finally:
        w2.close()


def test_build_and_remove_many_times_does_not_leak(world):
    c = world.client
    base_bodies = pb.getNumBodies(physicsClientId=c)
    base_cons = pb.getNumConstraints(physicsClientId=c)
    for s in range(60):
        g = random_genome(np.random.default_rng(s), max_modules=10)
        r = build(g, world)
        assert pb.getNumBodies(physicsClientId=c) == base_bodies + 1
        world.step(2)
        remove(r)
        remove(r)   # idempotent
        assert pb.getNumBodies(physicsClientId=c) == base_bodies
        assert pb.getNumConstraints(physicsClientId=c) == base_cons
    assert len(world._shapes) <= 3      # one shape set per module type, reused
    assert world.robots == []


def test_worlds_close_their_client():
    w = World()
    c = w.client
    assert pb.isConnected(physicsClientId=c)
    w.close()
    assert not pb.isConnected(physicsClientId=c)


def test_a_world_pool_reuses_its_worlds_sets_their_physics_and_closes_them():
    pool = WorldPool()
    two = pool.take(2)
    assert len(two) == 2 and pool.take(1)[0] is two[0] and list(pool) == two
    three = pool.take(3, time_step=1 / 120, solver_iterations=20)
    assert three[:2] == two and all((w.time_step, w.solver_iterations) == (1 / 120, 20) for w in three)
    clients = [w.client for w in three]
    pool.close()
    assert list(pool) == [] and not any(pb.isConnected(physicsClientId=c) for c in clients)


def _rss_mb() -> float:
    import os
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6


def test_memory_is_bounded_over_build_remove_reset_cycles(world):
    # pybullet itself keeps ~6 kB per removed multibody until resetSimulation; World.reset
    # (run after every rollout) releases it, so repeated rounds do not grow the process.
    gs = [random_genome(np.random.default_rng(s), max_modules=10) for s in range(20)]

    def round_():
        for i in range(300):
            remove(build(gs[i % 20], world))
        world.reset()

    round_()
    before = _rss_mb()
    for _ in range(3):
        round_()
    assert _rss_mb() - before < 3.0
    assert pb.getNumBodies(physicsClientId=world.client) == 1   # the ground only


def _driven_run(world, g, obstacle, steps=48):
    """Build ``g``, add a static box ahead when
    ``obstacle``, drive the joints with a fixed sinusoid for ``steps`` steps (hold them at 0
    when there is no obstacle: a body at rest keeps its contacts) and return every link's
    position, orientation and velocities and the head's range readings at every step."""
    r = build(g, world)
    c = world.client
    if obstacle:
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.05] * 3, physicsClientId=c)
        pb.createMultiBody(0, col, -1, [0.25, 0.0, 0.055], physicsClientId=c)
    rows = []
    links = list(range(r.links))
    for k in range(steps):
        ranges = read_ranges([r])[0].tolist()
        if r.joints:
            apply_targets(r, r.limits * np.sin(0.2 * k + np.arange(r.num_dof)) * obstacle)
        world.step()
        st = pb.getLinkStates(r.body, links, computeLinkVelocity=1, physicsClientId=c)
        base = pb.getBasePositionAndOrientation(r.body, physicsClientId=c)
        rows.append([x for s in st for v in (s[0], s[1], s[6], s[7]) for x in v]
                    + list(base[0]) + list(base[1]) + ranges)
    return np.array(rows)


def _cases():
    gs = [random_genome(np.random.default_rng(s), max_modules=6, min_modules=3)
          for s in (21, 22, 23)]
    cases = [(g, obstacle) for g in gs for obstacle in (False, True)]
    fresh = []
    for g, obstacle in cases:
        with World(time_step=1 / 120, solver_iterations=20) as w:
            fresh.append(_driven_run(w, g, obstacle))
    return cases, fresh


def test_a_rollout_in_a_cleared_world_equals_one_in_a_fresh_world():
    # World.clear removes the bodies but keeps the ground and the shapes (no resetSimulation);
    # every link state at every step must match a fresh world's bit for bit, whatever ran
    # there before (other bodies, obstacles left standing, a reset on the way).
    cases, fresh = _cases()
    w = World(time_step=1 / 120, solver_iterations=20)
    try:
        for rnd in range(2):
            for i in (range(len(cases)) if rnd == 0 else reversed(range(len(cases)))):
                w.clear()
                assert pb.getNumBodies(physicsClientId=w.client) == 1 and w.robots == []
                got = _driven_run(w, *cases[i])
                assert np.array_equal(got, fresh[i]), f"case {i}, round {rnd}"
    finally:
        w.close()


def test_clear_resets_after_many_removals_or_new_physics():
    w = World()
    try:
        g = random_genome(np.random.default_rng(4), max_modules=4)
        for _ in range(5):
            remove(build(g, w))
        shapes = dict(w._shapes)
        w.clear(max_removed=5)
        assert w._shapes == shapes and w._removed == 5           # kept: no reset
        build(g, w)
        w.clear(max_removed=5)                                  # 6 removed > 5: a reset
        assert w._removed == 0 and w._shapes == {} and w.robots == []
        w.time_step = 1 / 120                                   # new physics: a reset
        build(g, w)
        w.clear()
        assert w._removed == 0
        assert pb.getPhysicsEngineParameters(physicsClientId=w.client)["fixedTimeStep"] \
            == pytest.approx(1 / 120)
        assert pb.getNumBodies(physicsClientId=w.client) == 1
    finally:
        w.close()


def test_ranges_of_robots_apart_are_those_of_each_alone():
    worlds = [World() for _ in range(3)]
    try:
        gs = [random_genome(np.random.default_rng(s), max_modules=5) for s in range(3)]
        robots = [build(g, w, yaw=0.3 * i) for i, (g, w) in enumerate(zip(gs, worlds))]
        before = read_ranges_apart(robots)
        c = worlds[1].client                            # a wall in front of the second robot
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.05, 3, 1], physicsClientId=c)
        pb.createMultiBody(0, col, -1, [0.8, 0, 0.5], physicsClientId=c)
        apart = read_ranges_apart(robots)
        alone = np.concatenate([read_ranges([r]) for r in robots])
        assert np.array_equal(apart, alone)
        assert (apart[1] < before[1]).any()             # the wall is seen in its own world only
        assert np.array_equal(apart[[0, 2]], before[[0, 2]])
    finally:
        for w in worlds:
            w.close()
