"""The seed's 5-DOF arm: DH kinematics (seed 001 appendix A1.1-A1.7), inverse kinematics with
reachability, joint trajectories and a repeatability report (Tables 3-5).

Joint structure from the appendix: base yaw (alpha_1 = +90 deg, A1.2), shoulder and elbow
pitch (alpha_2 = alpha_3 = 0, A1.3-A1.4), wrist pitch (alpha_4 = -90 deg, A1.5) and tool roll
(A1.6, a_5 = 0, d_5 = d_tool). A1.1 as printed has ``-sin(theta) sin(alpha)`` at (1, 3) (and
A1.2 inherits it as ``-sin(theta_1)``); with that sign the matrix is not orthonormal (columns 1
and 3 have dot product ``-2 sin(theta) cos(theta) sin(alpha)``), so this module uses the
standard DH matrix ``Rz(theta) Tz(d) Tx(a) Rx(alpha)``, whose (1, 3) entry is
``+sin(theta) sin(alpha)``; every other entry agrees with A1.1-A1.6.

The seed gives no link lengths; these are chosen for a bench-top cell whose bin sits 0.30-0.55 m
in front of the base (metres):

====  ======  ========  ======  =============================  ==================
 i     a_i    alpha_i    d_i    role                            limits (deg)
====  ======  ========  ======  =============================  ==================
 1    0.040   +90        0.250  base yaw                        -170 .. 170
 2    0.300    0         0      shoulder pitch                  -10 .. 190
 3    0.260    0         0      elbow pitch                     -160 .. 160
 4    0.000   -90        0      wrist pitch                     -180 .. 180
 5    0.000    0         0.160  tool roll (d_tool, to TCP)      -180 .. 180
====  ======  ========  ======  =============================  ==================

The tool frame's z axis is the approach direction (out of the gripper), its x axis the
direction in which the fingers close. A 5-DOF arm cannot set all six degrees of freedom of a
grasp: its approach axis always lies in the vertical plane through the base axis. Grasps here
are therefore *top-down* (approach straight down) with a free yaw about the vertical, which
every position in the workspace admits: :func:`top_down_ik` solves them in closed form and
:func:`solve_ik` (damped least squares, any target) checks any other pose numerically; both
return an :class:`IKResult` whose ``reachable`` flag and ``reason`` say why a grasp fails.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "DHLink",
    "Arm",
    "SEED_ARM",
    "dh_transform",
    "forward_kinematics",
    "IKResult",
    "top_down_pose",
    "top_down_ik",
    "solve_ik",
    "choose_reachable_grasp",
    "joint_trajectory",
    "JOINT_MAX_SPEED",
    "HOME_Q",
    "GRIPPER_CLOSE_S",
    "quintic_duration",
    "pick_motion_time",
    "repeatability_report",
]


@dataclass(frozen=True)
class DHLink:
    """One row of the DH table (m, rad) with the joint's limits (rad)."""

    a: float
    alpha: float
    d: float
    lower: float
    upper: float


@dataclass(frozen=True)
class Arm:
    """A serial arm of revolute joints given by its DH table."""

    links: tuple[DHLink, ...]

    @property
    def dof(self) -> int:
        return len(self.links)

    @property
    def lower(self) -> np.ndarray:
        return np.array([l.lower for l in self.links])

    @property
    def upper(self) -> np.ndarray:
        return np.array([l.upper for l in self.links])


_D = np.deg2rad
SEED_ARM = Arm((
    DHLink(0.040, _D(90), 0.250, _D(-170), _D(170)),
    DHLink(0.300, 0.0, 0.0, _D(-10), _D(190)),
    DHLink(0.260, 0.0, 0.0, _D(-160), _D(160)),
    DHLink(0.000, _D(-90), 0.0, _D(-180), _D(180)),
    DHLink(0.000, 0.0, 0.160, _D(-180), _D(180)),
))


def dh_transform(theta: float, a: float, alpha: float, d: float) -> np.ndarray:
    """``^{i-1}T_i`` of eq. (A1.1) in its standard, orthonormal form (see the module notes)."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, a * ct],
                     [st, ct * ca, -ct * sa, a * st],
                     [0.0, sa, ca, d],
                     [0.0, 0.0, 0.0, 1.0]])


def _check_q(q: np.ndarray, arm: Arm) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.shape != (arm.dof,):
        raise ValueError(f"joint vector must have shape ({arm.dof},), got {q.shape}")
    if not np.all(np.isfinite(q)):
        raise ValueError("joint angles must be finite")
    return q


def forward_kinematics(q: np.ndarray, arm: Arm = SEED_ARM, *, all_frames: bool = False):
    """Tool pose ``^0_tool T`` (4x4, m) for joint angles ``q`` (rad), eq. (A1.7); with
    ``all_frames`` the list ``[^0T_1, ^0T_2, ...]``."""
    q = _check_q(q, arm)
    T = np.eye(4)
    frames = []
    for th, l in zip(q, arm.links):
        T = T @ dh_transform(th, l.a, l.alpha, l.d)
        frames.append(T)
    return frames if all_frames else T


@dataclass
class IKResult:
    """Joint angles (rad) for a target, whether they reach it, the residual errors (m, rad) and,
    when not reachable, why."""

    q: np.ndarray
    reachable: bool
    position_error: float
    rotation_error: float
    reason: str = ""
    candidate: int = field(default=-1)


def _rot_err(A: np.ndarray, B: np.ndarray) -> float:
    c = (np.trace(A[:3, :3].T @ B[:3, :3]) - 1) / 2
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


def top_down_pose(position: np.ndarray, yaw: float) -> np.ndarray:
    """Tool pose approaching straight down (tool z = -world z) at ``position`` (m), fingers
    closing along ``(cos yaw, sin yaw, 0)``."""
    T = np.eye(4)
    x = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    z = np.array([0.0, 0.0, -1.0])
    T[:3, 0], T[:3, 1], T[:3, 2] = x, np.cross(z, x), z
    T[:3, 3] = position
    return T


def _wrap(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def top_down_ik(position: np.ndarray, yaw: float, arm: Arm = SEED_ARM,
                tol: float = 1e-4) -> IKResult:
    """Closed-form IK of a top-down grasp (elbow up). The roll joint takes ``yaw`` or
    ``yaw + pi`` (a two-finger grasp is the same either way), whichever is within limits."""
    p = np.asarray(position, float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"position must be 3 finite numbers (m), got {position!r}")
    l1, l2, l3, l4, l5 = arm.links
    q = np.zeros(5)
    q[0] = np.arctan2(p[1], p[0])
    w = p + np.array([0.0, 0.0, l5.d])                  # wrist centre above the TCP
    r = np.hypot(w[0], w[1]) - l1.a
    h = w[2] - l1.d
    c3 = (r * r + h * h - l2.a ** 2 - l3.a ** 2) / (2 * l2.a * l3.a)
    if abs(c3) > 1:
        reach = l2.a + l3.a
        return IKResult(q, False, float(np.hypot(r, h) - reach), 0.0,
                        f"unreachable grasp: wrist centre {np.hypot(r, h):.3f} m from the "
                        f"shoulder, the arm reaches {abs(l2.a - l3.a):.3f}..{reach:.3f} m")
    q[2] = -np.arccos(c3)                               # elbow up
    q[1] = np.arctan2(h, r) - np.arctan2(l3.a * np.sin(q[2]), l2.a + l3.a * np.cos(q[2]))
    frames = forward_kinematics(np.r_[q[:3], 0.0, 0.0], arm, all_frames=True)
    u = frames[2][:3, :3].T @ np.array([0.0, 0.0, -1.0])
    q[3] = np.arctan2(-u[0], u[1])
    best = None
    for yy in (yaw, yaw + np.pi):
        q4 = forward_kinematics(np.r_[q[:4], 0.0], arm, all_frames=True)[3]
        v = q4[:3, :3].T @ np.array([np.cos(yy), np.sin(yy), 0.0])
        qq = q.copy()
        qq[4] = np.arctan2(v[1], v[0])
        qq = _wrap(qq)
        inside = bool(np.all(qq >= arm.lower - 1e-9) and np.all(qq <= arm.upper + 1e-9))
        T = forward_kinematics(qq, arm)
        target = top_down_pose(p, yy)
        pe, re = float(np.linalg.norm(T[:3, 3] - p)), _rot_err(T, target)
        res = IKResult(qq, inside and pe < tol and re < 1e-3, pe, re)
        if not inside:
            bad = np.nonzero((qq < arm.lower - 1e-9) | (qq > arm.upper + 1e-9))[0]
            res.reason = ("unreachable grasp: joint(s) " + ", ".join(str(int(j) + 1) for j in bad)
                          + " beyond their limits")
        if res.reachable:
            return res
        best = best or res
    return best


def solve_ik(target: np.ndarray, arm: Arm = SEED_ARM, q0: np.ndarray | None = None, *,
             position_tol: float = 1e-3, rotation_tol: float = np.deg2rad(1.0),
             iterations: int = 150, damping: float = 1e-4, rotation_weight: float = 0.2,
             restarts: int = 8) -> IKResult:
    """Damped-least-squares IK for a full 4x4 tool pose; ``reachable`` only when the residual
    is within ``position_tol`` (m) and ``rotation_tol`` (rad) with the joints within limits.
    Rotation errors count ``rotation_weight`` m/rad against position errors. The search starts
    from ``q0`` (if given), the middle of the joint ranges and ``restarts`` fixed pseudo-random
    configurations (a fixed generator: the result is deterministic), and keeps the best; a
    target that approaches nearly straight down also starts from :func:`top_down_ik`."""
    target = np.asarray(target, float)
    if target.shape != (4, 4) or not np.all(np.isfinite(target)):
        raise ValueError(f"target must be a finite 4x4 pose, got shape {target.shape}")
    lo, hi = arm.lower, arm.upper

    def err(qv):
        T = forward_kinematics(qv, arm)
        e_p = target[:3, 3] - T[:3, 3]
        Re = target[:3, :3] @ T[:3, :3].T
        w = 0.5 * np.array([Re[2, 1] - Re[1, 2], Re[0, 2] - Re[2, 0], Re[1, 0] - Re[0, 1]])
        s = np.linalg.norm(w)
        ang = np.arctan2(s, (np.trace(Re) - 1) / 2)
        e_r = w / s * ang if s > 1e-12 else np.zeros(3)
        return np.r_[e_p, rotation_weight * e_r]

    def descend(q):
        for _ in range(iterations):
            e = err(q)
            if np.linalg.norm(e) < 1e-7:
                break
            J = np.zeros((6, arm.dof))
            h = 1e-6
            for j in range(arm.dof):
                dq = np.zeros(arm.dof)
                dq[j] = h
                J[:, j] = (e - err(q + dq)) / h
            step = J.T @ np.linalg.solve(J @ J.T + damping * np.eye(6), e)
            q = np.clip(q + step, lo, hi)
        return q

    starts = [] if q0 is None else [_check_q(q0, arm).copy()]
    if target[2, 2] < -0.9:
        # near top-down: the closed form of the nearest top-down pose is a good start
        guess = top_down_ik(target[:3, 3], float(np.arctan2(target[1, 0], target[0, 0])), arm)
        starts.append(guess.q)
    starts.append((lo + hi) / 2)
    gen = np.random.default_rng(12345)
    starts += [gen.uniform(lo, hi) for _ in range(restarts)]
    best = None
    for q in starts:
        q = descend(q)
        c = float(np.linalg.norm(err(q)))
        if best is None or c < best[1]:
            best = (q, c)
        T = forward_kinematics(q, arm)
        if np.linalg.norm(T[:3, 3] - target[:3, 3]) <= position_tol and \
                _rot_err(T, target) <= rotation_tol:
            break
    q = best[0]
    T = forward_kinematics(q, arm)
    pe = float(np.linalg.norm(T[:3, 3] - target[:3, 3]))
    re = _rot_err(T, target)
    ok = pe <= position_tol and re <= rotation_tol
    reason = "" if ok else (f"unreachable grasp: best joint solution misses by {pe * 1000:.1f} mm "
                            f"and {np.rad2deg(re):.1f} deg (a 5-DOF arm cannot set every pose)")
    return IKResult(q, ok, pe, re, reason)


def choose_reachable_grasp(grasps: list[tuple[np.ndarray, float]], arm: Arm = SEED_ARM
                           ) -> IKResult:
    """The first reachable top-down grasp among ``[(position, yaw), ...]`` (in order of
    preference); ``candidate`` is its index. If none is reachable the result of the first is
    returned with ``reachable=False`` and its reason."""
    if not grasps:
        raise ValueError("no grasp candidates given")
    first = None
    for k, (pos, yaw) in enumerate(grasps):
        res = top_down_ik(np.asarray(pos, float), float(yaw), arm)
        res.candidate = k
        if res.reachable:
            return res
        first = first or res
    first.reason = f"all {len(grasps)} grasp candidates unreachable; first: {first.reason}"
    return first


def joint_trajectory(q0: np.ndarray, q1: np.ndarray, duration: float, dt: float) -> np.ndarray:
    """Joint positions ``(N, dof)`` from ``q0`` to ``q1`` (rad) with a quintic time scaling
    (zero velocity and acceleration at both ends), sampled every ``dt`` s, both ends included."""
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
    if q0.shape != q1.shape:
        raise ValueError(f"q0 and q1 differ in shape: {q0.shape} vs {q1.shape}")
    if not (duration > 0 and dt > 0):
        raise ValueError(f"duration and dt must be > 0, got {duration}, {dt}")
    n = max(2, int(np.ceil(duration / dt)) + 1)
    s = np.linspace(0.0, 1.0, n)
    blend = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
    return q0 + blend[:, None] * (q1 - q0)


#: Maximum speed of each joint of :data:`SEED_ARM` (rad/s). The seed gives none; 1 rad/s is a
#: bench-top 5-DOF arm's servo speed (57 deg/s), the same for all five joints.
JOINT_MAX_SPEED = np.full(5, 1.0)

#: The arm's rest configuration (rad), arm folded up and back over its base; the same as
#: ``envs.bin_pick.BinPickEnv.home`` (a pick starts and ends there).
HOME_Q = np.array([0.0, np.deg2rad(110), np.deg2rad(-100), np.deg2rad(-100), 0.0])

#: Time (s) the gripper takes to close on a part, as ``envs.bin_pick.BinPickEnv.execute_pick``.
GRIPPER_CLOSE_S = 0.8

#: Peak of the quintic time scaling's speed ``ds/dt`` for a move of unit length and duration:
#: ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` peaks at ``tau = 1/2`` with ``30/16 = 1.875``.
QUINTIC_PEAK = 1.875


def quintic_duration(q0: np.ndarray, q1: np.ndarray, max_speed=JOINT_MAX_SPEED,
                     min_duration: float = 0.25) -> float:
    """Duration (s) of the quintic joint move of :func:`joint_trajectory` from ``q0`` to ``q1``
    (rad) that keeps every joint within its speed limit ``max_speed`` (rad/s, one per joint or a
    scalar): joint ``j`` peaks at ``1.875 |dq_j| / T``, so ``T = max(min_duration,
    1.875 max_j |dq_j| / max_speed_j)``. ``min_duration`` (s) is the shortest move the controller
    plans (settling), so even a tiny move costs it. Angles are not wrapped: a revolute joint
    with limits travels the real difference."""
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
    if q0.shape != q1.shape or q0.ndim != 1:
        raise ValueError(f"q0 and q1 must be joint vectors of one shape, got {q0.shape}, {q1.shape}")
    if not (np.all(np.isfinite(q0)) and np.all(np.isfinite(q1))):
        raise ValueError("joint angles must be finite")
    v = np.broadcast_to(np.asarray(max_speed, float), q0.shape)
    if not np.all(v > 0) or not min_duration >= 0:
        raise ValueError(f"max_speed must be > 0 rad/s and min_duration >= 0 s, got {max_speed}, "
                         f"{min_duration}")
    return float(max(min_duration, QUINTIC_PEAK * float(np.max(np.abs(q1 - q0) / v))))


def pick_motion_time(q_above: np.ndarray, q_grasp: np.ndarray, q_lift: np.ndarray,
                     q_home: np.ndarray = HOME_Q, *, max_speed=JOINT_MAX_SPEED,
                     close_s: float = GRIPPER_CLOSE_S, min_duration: float = 0.25) -> dict:
    """Seconds of each stage of a top-down pick, the sequence of
    ``envs.bin_pick.BinPickEnv.execute_pick``: home -> above -> grasp, close the gripper
    (``close_s``), grasp -> lift -> home, each move a speed-limited quintic
    (:func:`quintic_duration`). Returns ``{"home_above", "above_grasp", "close",
    "grasp_lift", "lift_home", "total"}`` (s)."""
    if close_s < 0:
        raise ValueError(f"close_s must be >= 0 s, got {close_s}")

    def move(a, b):
        return quintic_duration(a, b, max_speed, min_duration)

    out = {"home_above": move(q_home, q_above), "above_grasp": move(q_above, q_grasp),
           "close": float(close_s), "grasp_lift": move(q_grasp, q_lift),
           "lift_home": move(q_lift, q_home)}
    out["total"] = float(sum(out.values()))
    return out


def repeatability_report(q: np.ndarray, rng: np.random.Generator, arm: Arm = SEED_ARM,
                         repeats: int = 20, joint_sigma: float = np.deg2rad(0.005),
                         backlash: float = np.deg2rad(0.01)) -> dict:
    """Tool position error per axis over ``repeats`` moves to the same joint command (the
    seed's Tables 3-5: mean and max absolute error in mm for X, Y, Z). Each move lands with
    Gaussian servo error ``joint_sigma`` plus a backlash offset of ``+-backlash/2`` depending
    on the approach direction (random per move)."""
    q = _check_q(q, arm)
    T0 = forward_kinematics(q, arm)[:3, 3]
    errs = np.empty((repeats, 3))
    for k in range(repeats):
        side = rng.choice([-0.5, 0.5], size=arm.dof)
        qa = q + rng.normal(0.0, joint_sigma, arm.dof) + side * backlash
        errs[k] = np.abs(forward_kinematics(qa, arm)[:3, 3] - T0) * 1000
    return {"errors_mm": errs.tolist(), "mean_mm": errs.mean(axis=0).tolist(),
            "max_mm": errs.max(axis=0).tolist()}
