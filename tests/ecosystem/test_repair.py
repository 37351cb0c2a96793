import numpy as np
import pytest

import pybullet as pb

from ecosystem import Ecosystem, FaultSettings, detach, draw_fault, motion_mismatch
from ecosystem.control import dof_keys
from ecosystem.repair import (TRACK_SLACK, Window, assess, obstacle_ahead, repair_figures,
                              touching)
from modules.phenotype import World, build
from tests.ecosystem.conftest import tick_events, tiny
from modules import validate
from modules.genome import Genome, Node, layout


def _body():
    return Genome(Node("head", 0, (), {"front": Node("joint", 0, (0.5,) * 6,
                                                     {"front": Node("brick")}),
                                       "left": Node("joint", 0, (0.5,) * 6)}))


def test_a_lock_picks_a_free_dof_and_a_detach_a_leaf():
    rng = np.random.default_rng(0)
    body = _body()
    keys = set(dof_keys(body))
    locked = set(list(keys)[:3])
    locks = [draw_fault(body, locked, rng, FaultSettings(p_lock=1.0)) for _ in range(20)]
    assert all(f["kind"] == "lock" and tuple(f["dof"]) in keys - locked for f in locks)
    dets = [draw_fault(body, set(), rng, FaultSettings(p_lock=0.0)) for _ in range(20)]
    assert {f["path"] for f in dets} == {"root/front/front", "root/left"}
    # nothing to break on a head alone
    assert draw_fault(Genome(Node("head")), set(), rng, FaultSettings()) is None


def test_detach_removes_exactly_that_leaf_and_keeps_the_other_paths():
    body = _body()
    out, mtype = detach(body, "root/front/front")
    validate(out)
    assert mtype == "brick" and out.num_modules == body.num_modules - 1
    assert {p.path for p in layout(out)} == {p.path for p in layout(body)} - {"root/front/front"}
    with pytest.raises(ValueError, match="not a leaf"):
        detach(body, "root/front")
    with pytest.raises(ValueError, match="no detachable module"):
        detach(body, "root")


def test_motion_mismatch_on_slow_motion_or_lagging_joints():
    cfg = FaultSettings(speed_ratio=0.5)
    assert not motion_mismatch(0.06, 0.1, 0.1, 0.1, cfg)
    assert motion_mismatch(0.04, 0.1, 0.1, 0.1, cfg)                   # slower than half
    assert not motion_mismatch(0.004, 0.1, 0.01, 0.1, cfg)             # a drop within noise
    assert not motion_mismatch(0.1, 1.5 * 0.1 + TRACK_SLACK - 1e-9, 0.1, 0.1, cfg)
    assert motion_mismatch(0.1, 1.5 * 0.1 + TRACK_SLACK + 1e-6, 0.1, 0.1, cfg)


def test_faults_are_detected_relearned_and_logged_in_a_running_world():
    s = tiny(faults={"rate": 3.0, "p_lock": 1.0, "window": 0.5, "generations": 1},
             mating={"min_energy": 1000.0}, max_age=100.0)
    with Ecosystem(s, 3) as eco:
        events = tick_events(eco, 120)
    faults = [e for e in events if e["event"] == "fault"]
    repairs = [e for e in events if e["event"] == "repair" and e["fault"] != "none"]
    assert faults and repairs
    for r in repairs:
        f = [e for e in faults if e["id"] == r["id"] and e["tick"] == r["fault_tick"]]
        assert f and f[0]["speed_before"] == r["speed_before"]
        assert r["fault_tick"] < r["repair_tick"] < r["tick"]
        assert {"speed_after_fault", "speed_after_repair"} <= set(r)


# -- the detector: obstruction, stuck joints, free-space expectation --------------------------

KEYS = [("root/front", 0), ("root/front", 1)]


def _window(ticks=30, blocked=0, speed=0.1, lock=None, up=(0.0, 0.0, 1.0)):
    """A synthetic window: DOF 0 and 1 commanded through +-0.5 rad; ``lock`` (an index)
    does not move."""
    w = Window()
    for i in range(ticks):
        tgt = np.array([0.5, -0.5]) * np.sin(2 * np.pi * i / ticks)
        q = 0.9 * tgt
        if lock is not None:
            q[lock] = 0.2
        w.add(KEYS, q, tgt, i < blocked, speed, 0.1, np.asarray(up))
    return w


def test_slowness_is_a_fault_only_in_free_space_against_an_armed_expectation():
    cfg = FaultSettings(speed_ratio=0.4, obstructed_share=0.1)
    up = [0.0, 0.0, 1.0]
    assert assess(_window(speed=0.1), 0.1, 0.1, up, 2, set(), cfg).state == "healthy"
    slow_free = assess(_window(speed=0.01), 0.1, 0.1, up, 2, set(), cfg)
    assert slow_free.state == "abnormal" and slow_free.slow and slow_free.free
    # the same slowness while touching a wall for half the window: no verdict
    walled = assess(_window(speed=0.01, blocked=15), 0.1, 0.1, up, 2, set(), cfg)
    assert walled.state == "obstructed" and not walled.slow
    # an expectation of one window is not trusted yet; a fallen robot is not comparable
    assert assess(_window(speed=0.01), 0.1, 0.1, up, 1, set(), cfg).state == "healthy"
    fallen = assess(_window(speed=0.01, up=(1.0, 0.0, 0.0)), 0.1, 0.1, up, 2, set(), cfg)
    assert fallen.state == "obstructed" and fallen.tipped


def test_a_joint_that_does_not_follow_its_targets_is_stuck_even_against_a_wall():
    cfg = FaultSettings(track_error=0.25)
    up = [0.0, 0.0, 1.0]
    v = assess(_window(lock=1, blocked=30), 0.1, 0.1, up, 2, set(), cfg)
    assert v.state == "abnormal" and v.stuck == [KEYS[1]] and not v.free
    # one the robot already knows is locked is no news
    assert assess(_window(lock=1), 0.1, 0.1, up, 2, {KEYS[1]}, cfg).state == "healthy"
    # a joint asked to move less than the swing threshold says nothing
    assert not _window(lock=1).stuck(1.5, set())


def test_a_window_survives_a_checkpoint():
    w = _window(lock=0, blocked=4)
    w2 = Window.from_state(w.to_state())
    assert w2.keys == w.keys and w2.ticks == w.ticks and w2.blocked_share == w.blocked_share
    assert w2.speed == pytest.approx(w.speed) and np.allclose(w2.up, w.up)
    assert w2.stuck(0.25, set()) == w.stuck(0.25, set()) == [KEYS[0]]


def _wall(w, x):
    col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.05, 0.5, 0.1],
                                  physicsClientId=w.client)
    return pb.createMultiBody(0, col, -1, [x, 0.0, 0.1], physicsClientId=w.client)


def _settle(w, n=60):
    for _ in range(n):
        pb.stepSimulation(physicsClientId=w.client)


def test_touch_and_range_sensors_feel_walls_but_not_the_floor_or_their_own_body():
    tail = Genome(Node("head", 0, (), {"rear": Node("brick")}))      # nothing ahead
    with World() as w:
        r = build(tail, w, (0.0, 0.0), 0.0)
        _settle(w)
        assert not touching([r.body], w.client)[0]          # only the floor
        assert not obstacle_ahead([r], w.client, 0.5)[0]
        far = _wall(w, 0.35)
        assert obstacle_ahead([r], w.client, 0.5)[0] and not obstacle_ahead([r], w.client, 0.1)[0]
        pb.removeBody(far, physicsClientId=w.client)
        # a wall against its rear brick: felt, not seen
        lo, _ = pb.getAABB(r.body, 0, physicsClientId=w.client)
        _wall(w, lo[0] - 0.05 + 0.003)
        _settle(w, 2)
        assert touching([r.body], w.client)[0]
        assert not obstacle_ahead([r], w.client, 0.5)[0]
    with World() as w:
        # a module in front of the head blocks its rays: masked (the robot is blind ahead,
        # it does not take its own body for an obstacle)
        r = build(_body(), w, (0.0, 0.0), 0.0)
        _settle(w)
        assert not obstacle_ahead([r], w.client, 0.5)[0]


def _armed(eco, ind, speed=0.2):
    """Give ``ind`` a confident free-space expectation of ``speed`` m/s (faster than any
    robot of the tiny world goes), upright as it stands now."""
    ind.expected_speed, ind.expected_track, ind.learnt_windows = speed, 1.0, 5
    _, rot = pb.getBasePositionAndOrientation(ind.robot.body, physicsClientId=eco.world.client)
    m = np.array(pb.getMatrixFromQuaternion(rot)).reshape(3, 3)
    ind.expected_up = m[:, 2].tolist()


def _cage(eco, ind):
    """Static boxes touching ``ind``'s body on all four sides."""
    c = eco.world.client
    lo, hi = np.array(pb.getAABB(ind.robot.body, -1, physicsClientId=c))
    for j in range(pb.getNumJoints(ind.robot.body, physicsClientId=c)):
        a, b = pb.getAABB(ind.robot.body, j, physicsClientId=c)
        lo, hi = np.minimum(lo, a), np.maximum(hi, b)
    mid, half = (lo + hi) / 2, (hi - lo) / 2
    for ax in (0, 1):
        for sgn in (-1, 1):
            ext = [0.05, 0.05, 0.1]
            ext[1 - ax] = half[1 - ax] + 0.1
            pos = mid.copy()
            pos[ax] += sgn * (half[ax] + 0.05 - 0.004)          # just touching
            pos[2] = 0.1
            col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=ext, physicsClientId=c)
            pb.createMultiBody(0, col, -1, pos.tolist(), physicsClientId=c)


@pytest.mark.parametrize("caged", [False, True])
def test_a_healthy_robot_held_by_walls_is_not_flagged_but_the_same_robot_in_free_space_is(
        caged):
    """The same healthy robot with an expectation it cannot meet: in free space its
    slowness is a (false) alarm — which shows the check bites — against walls it is not."""
    s = tiny(initial_population=1, faults={"rate": 0.0, "window": 0.5},
             mating={"min_energy": 1000.0}, max_age=100.0, arena={"obstacles": 0})
    with Ecosystem(s, 2) as eco:
        ind = eco.living[0]
        while eco.tick_count < ind.calibrate_at + 1:
            eco.tick()
        _armed(eco, ind)
        if caged:
            _cage(eco, ind)
        for _ in range(5 * eco.window):
            eco.tick()
        assert ind.fault is None or ind.fault["kind"] == "none"
        assert eco.counts["repairs"] == (0 if caged else 1)
        assert eco.repair_figures()["false_alarms"] == (0 if caged else 1)


def test_a_locked_joint_in_free_space_is_detected_and_counted_as_a_hit():
    s = tiny(initial_population=1, faults={"rate": 0.0, "window": 0.5, "p_lock": 1.0,
                                           "generations": 1},
             mating={"min_energy": 1000.0}, max_age=100.0, arena={"obstacles": 0})
    with Ecosystem(s, 2) as eco:
        ind = eco.living[0]
        while ind.learnt_windows < 3:           # its free-space expectation is armed
            eco.tick()
        assert eco._inject(ind)
        eco._rebuild_batch()
        for _ in range(8 * eco.window):
            eco.tick()
        events = eco.drain_events()
        fault = [e for e in events if e["event"] == "fault"]
        ev = [e for e in events if e["event"] == "repair"]
        assert [e["fault"] for e in ev] == ["lock"]
        signs = ev[0]["signs"]                  # of the window that confirmed it
        assert signs["free"] and (signs["slow"] or signs["stuck"] == [fault[0]["dof"]])
        assert eco.repair_figures() == {
            "repair_precision": 1.0, "repair_recall": 1.0, "false_alarms": 0,
            "faults_injected": 1, "faults_detected": 1, "repairs_started": 1}


def test_precision_and_recall_from_a_hand_worked_history():
    # 5 faults injected; 4 repairs started: 3 on robots carrying a fault, 1 false alarm
    # (2 faults never detected)
    counts = {"faults": 5, "repairs": 4, "faults_detected": 3, "false_alarms": 1}
    f = repair_figures(counts)
    assert f["repair_precision"] == pytest.approx(3 / 4)
    assert f["repair_recall"] == pytest.approx(3 / 5)
    assert (f["false_alarms"], f["faults_injected"], f["faults_detected"]) == (1, 5, 3)
    # nothing happened: undefined, not 0 or 1
    none = repair_figures({"faults": 0, "repairs": 0})
    assert none["repair_precision"] is None and none["repair_recall"] is None
    # an old snapshot's counts (no detections recorded): every repair a false alarm
    assert repair_figures({"faults": 2, "repairs": 1})["false_alarms"] == 1
