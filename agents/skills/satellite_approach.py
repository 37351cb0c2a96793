"""A servicing chaser's vision-guided approach to a tumbling target, with a pose method in the
guidance loop (the seed's satellite servicing mission): the phases, their references and the
flight loop :func:`fly_approach`. The world it flies in (CW orbit, tumbling body, camera,
filters, docking geometry) is :mod:`agents.skills.satellite_world`.

Units: SI (m, s, m/s, m/s^2, rad/s); fields named ``_deg`` or ``_deg_s`` are degrees and
degrees per second, camera fields are px. The parameters are plain dataclasses
(:class:`ApproachPlan` and its parts); their defaults are the bundled ``satellite`` config's.

**Phases** (:data:`PHASES`): ballistic (coast for ``ballistic_s``), reaching (to a hold point
at ``inspection_range`` on the approach axis, ``-y`` for V-bar, ``-x`` for R-bar), inspection
(a fly-around of ``flyaround_deg`` at ``flyaround_rate_deg`` in the orbit plane), alignment
(attitude guidance only), final approach (to ``capture_range`` at ``approach_speed``, braking
exponentially at :data:`APPROACH_BRAKING` at the end: :func:`approach_profile`), then
captured or contact_failed. A phase ends when the estimated position is within
``reach_tolerance`` of its reference (reaching also needs an estimated speed below 0.1 m/s).

**Guidance.** A PD law with CW feed-forward on the *estimated* relative state,
``a = a_ff + bw^2 (r_ref - r_hat) + 2 bw (v_ref - v_hat) - cw_accel(r_hat, v_hat)``,
saturated at ``max_accel``, from an alpha-beta filter over the pose method's position fixes
(:class:`~agents.skills.satellite_world.AlphaBeta`, with lock-in and gating). Before lock-in
the chaser coasts. A frame without a confident fix keeps the filter's prediction. With
``guidance = "position"`` the final approach goes down the fixed V-bar or R-bar axis and the
docking axis points at the target. With ``"attitude"`` an *alignment* fly-around at
``inspection_range`` follows a great circle in the target's body frame (at
``align_rate_deg_s``) onto the axis of the port facing the chaser, and the final approach goes
down that axis as it turns with the target (:func:`~agents.skills.satellite_world.synchronised_reference`
on the attitude and rate of :class:`~agents.skills.satellite_world.AttitudeFilter`, never the
truth), with the PD at ``dock_bandwidth``; the docking axis slews (at most
``slew_rate_deg_s``) onto the estimated port axis one step ahead. The panels sweeping through
a corridor other than the port axes are not modelled beyond the ``keep_out`` sphere.

**Cameras.** A far camera (``focal_px``) and a wide-angle near camera (``near_focal_px``) on
one boresight; the near one images while the estimated range is below ``near_range_m`` (1 m
hysteresis), and the pose track carries over the switch
(:meth:`agents.skills.evopose.PoseTracker.set_intrinsics`).

**Contact** (one per mission, judged on the truth): on the final approach, at the first step
whose estimated range is within 0.1 m of ``capture_range`` and, for attitude guidance, whose
go / no-go on the estimates passes — an attitude fix at most :data:`FRESH_FIX_S` s old, the
docking axis within half ``attitude_tolerance_deg`` of the estimated port axis, the estimated
lateral offset from it below half ``capture_tolerance``. It docks when, with ``p`` the true
axis of the port facing the chaser, the range error along ``p`` and the lateral offset from
it are <= ``capture_tolerance``, the speed relative to the target's surface ``|v - w x r|`` is
<= ``capture_speed`` and the docking axis is within ``attitude_tolerance_deg`` of ``-p``.
No contact by ``max_time_s`` is a timeout; a true range below ``keep_out`` a collision.

**Pose methods** (:data:`POSE_METHODS`): ``evopose`` (:class:`~agents.skills.evopose.PoseTracker`,
Table 1 techniques on), ``evopose_no_tracking`` (a fresh search each frame, same frame
budget), ``solvepnp_known_correspondences`` and ``cma``
(:mod:`agents.skills.pose_peers`), ``ground_truth`` (the true pose every frame). Randomness:
the target, the start and the orbit come from ``[seed, 0]``, the method's images and searches
from ``[seed, 1 + POSE_METHODS.index(method)]``, so every method flies from the same start.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Callable, Literal

import numpy as np
from scipy.spatial.transform import Rotation

from agents.skills.evopose import EvoPoseConfig, PoseTracker
from agents.skills.evopose_problem import MIN_IMAGE_POINTS, make_intrinsics
from agents.skills.evopose_scenes import make_model, rotation_error_deg, symmetry_rotations
from agents.skills.pose_peers import solve_cma, solve_pnp_known
from agents.skills.satellite_world import (
    PORT_AXES_BODY,
    AlphaBeta,
    AttitudeFilter,
    TumblingBody,
    angle_between_deg,
    camera_rotation,
    cw_accel,
    cw_stm,
    docking_attitude_error_deg,
    facing_port,
    great_circle,
    mean_motion,
    render_corners,
    slew,
    synchronised_reference,
)

__all__ = [
    "APPROACH_BRAKING",
    "FRESH_FIX_S",
    "PHASES",
    "POSE_METHODS",
    "ApproachMission",
    "ApproachPlan",
    "ChaserCameras",
    "ChaserSpec",
    "TargetSpec",
    "approach_profile",
    "approach_steps",
    "fly_approach",
    "phase_reference",
]

APPROACH_BRAKING = 0.05  # 1/s, rate of the exponential braking at the end of the final approach
PHASES = ("ballistic", "reaching", "inspection", "alignment", "final_approach", "captured", "contact_failed")
POSE_METHODS = ("evopose", "evopose_no_tracking", "solvepnp_known_correspondences", "cma", "ground_truth")

#: The go / no-go for contact needs an attitude fix taken at most this long ago (s).
FRESH_FIX_S = 10.0


# ------------------------------------------------------------------------------ parameters
@dataclass(frozen=True)
class TargetSpec:
    """The tumbling target: principal moments ``inertia`` (kg m^2) and the initial tumble rate
    (deg/s, about an axis drawn from the seed)."""

    inertia: tuple[float, float, float] = (900.0, 600.0, 1000.0)
    spin_deg_s: float = 1.0


@dataclass(frozen=True)
class ChaserSpec:
    """The chaser: start position (LVLH, m; the seed adds 0.5 m of normal noise) and velocity
    (m/s), thrust limit (m/s^2), docking-axis slew-rate limit (deg/s), the PD's natural
    frequencies (rad/s) in the early phases and while turning with the target."""

    start: tuple[float, float, float] = (0.0, -60.0, 0.0)
    start_velocity: tuple[float, float, float] = (0.0, 0.05, 0.0)
    max_accel: float = 0.05
    slew_rate_deg_s: float = 3.0
    bandwidth: float = 0.03
    dock_bandwidth: float = 0.1


@dataclass(frozen=True)
class ApproachMission:
    """The phases' parameters (see the module docstring): approach axis ``"vbar"`` or
    ``"rbar"``, ``guidance`` ``"attitude"`` or ``"position"``, times (s), ranges and
    tolerances (m), speeds (m/s), angles (deg) and rates (deg/s); ``dt`` is the control and
    camera period (s). Needs ``keep_out < capture_range < inspection_range``."""

    approach: Literal["vbar", "rbar"] = "vbar"
    guidance: Literal["attitude", "position"] = "attitude"
    ballistic_s: float = 30.0
    inspection_range: float = 20.0
    flyaround_deg: float = 360.0
    flyaround_rate_deg: float = 1.2
    approach_speed: float = 0.15
    capture_range: float = 4.0
    capture_tolerance: float = 0.5
    capture_speed: float = 0.1
    attitude_tolerance_deg: float = 5.0
    align_rate_deg_s: float = 1.0
    keep_out: float = 2.5
    reach_tolerance: float = 1.5
    max_time_s: float = 1500.0
    dt: float = 1.0


@dataclass(frozen=True)
class ChaserCameras:
    """The far and near cameras (focal lengths px, one ``width`` x ``height`` px sensor,
    principal point at its centre), the near camera's estimated range (m; 0: never), pixel
    noise (px), the probability a shadowed corner is lost, the mean reflections a frame and
    the Sun's direction (LVLH, any length)."""

    focal_px: float = 800.0
    near_focal_px: float = 300.0
    near_range_m: float = 12.0
    width: int = 640
    height: int = 480
    noise_px: float = 0.5
    shadow_drop: float = 0.5
    glints: float = 0.5
    sun: tuple[float, float, float] = (1.0, 0.4, 0.3)


@dataclass(frozen=True)
class ApproachPlan:
    """One approach: the orbit's altitude (m), the target, chaser, cameras and mission, and
    EvoPose's population and budgets (evaluations for (re-)acquisition and per frame)."""

    altitude_m: float = 500e3
    target: TargetSpec = field(default_factory=TargetSpec)
    chaser: ChaserSpec = field(default_factory=ChaserSpec)
    cameras: ChaserCameras = field(default_factory=ChaserCameras)
    mission: ApproachMission = field(default_factory=ApproachMission)
    pop_size: int = 50
    budget: int = 10000
    frame_budget: int = 1000


# ------------------------------------------------------------------------------ references
def approach_profile(t_in: float, mission: ApproachMission) -> tuple[float, float, float]:
    """Distance to the target centre, its rate and acceleration on the final approach after
    ``t_in`` s: ``approach_speed`` from ``inspection_range``, then an exponential braking onto
    ``capture_range`` (speed continuous, so the PD does not overshoot into the keep-out sphere)."""
    v0, lam = mission.approach_speed, APPROACH_BRAKING
    rc, r_i = mission.capture_range, mission.inspection_range
    d1 = rc + v0 / lam
    t1 = max(0.0, (r_i - d1) / v0)
    if t_in < t1:
        return r_i - v0 * t_in, -v0, 0.0
    e = np.exp(-lam * (t_in - t1))
    a0 = min(d1, r_i) - rc
    return rc + a0 * e, -lam * a0 * e, lam * lam * a0 * e


def phase_reference(phase: str, t_in: float, hold_axis: np.ndarray,
                    mission: ApproachMission) -> tuple[np.ndarray, np.ndarray]:
    """Reference relative position and velocity (LVLH) for ``phase`` after ``t_in`` s in it,
    on the fixed approach axis ``hold_axis`` (position-only guidance)."""
    r_i = mission.inspection_range
    if phase == "reaching":
        return hold_axis * r_i, np.zeros(3)
    if phase == "inspection":
        rate = np.radians(mission.flyaround_rate_deg)
        phi = min(rate * t_in, np.radians(mission.flyaround_deg))
        Rz = np.array([[np.cos(phi), -np.sin(phi), 0], [np.sin(phi), np.cos(phi), 0], [0, 0, 1]])
        moving = rate * t_in < np.radians(mission.flyaround_deg)
        dR = np.array([[-np.sin(phi), -np.cos(phi), 0], [np.cos(phi), -np.sin(phi), 0], [0, 0, 0]])
        return Rz @ hold_axis * r_i, (dR @ hold_axis * r_i * rate if moving else np.zeros(3))
    if phase == "final_approach":
        d, v, _ = approach_profile(t_in, mission)
        return hold_axis * d, hold_axis * v
    return np.zeros(3), np.zeros(3)


def approach_steps(mission: ApproachMission) -> int:
    """The most control steps a mission takes: ``ceil(max_time_s / dt)``."""
    return int(np.ceil(mission.max_time_s / mission.dt))


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


# ------------------------------------------------------------------------------ the flight
def fly_approach(plan: ApproachPlan, method: str, seed: int,
                 on_step: Callable[[dict], None] | None = None) -> dict:
    """Fly one approach with the pose method ``method`` (one of :data:`POSE_METHODS`) and
    return its summary. ``on_step`` receives each step's record: ``method``, ``guidance``,
    ``t``, ``phase``, the true ``x, y, z`` and estimated ``x_est, y_est, z_est`` (LVLH, m),
    ``range``, the pose errors ``rot_err_deg`` (modulo the model's symmetries) and
    ``trans_err_rel``, ``attitude_est_err_deg`` (``None`` before the attitude filter locks),
    ``guidance_err_m``, ``dock_axis_err_deg``, ``camera`` (far / near), ``fix``, ``fix_used``,
    ``n_points``, ``n_false``, ``evaluations``, ``delta_v`` (m/s so far) and ``wall_s``.

    Summary: ``success_rate`` (frames with rotation error < 5 deg and translation error < 5 %),
    ``median_rot_err_deg``, ``median_trans_err_rel``, ``evaluations`` and ``wall_s`` per frame,
    ``guidance``, ``docked``, ``contact``, ``dock_failure`` (comma-separated among range,
    lateral, speed, attitude, or timeout / collision; empty when docked), the contact figures
    (``None`` without a contact), ``collision``, ``closest_approach_m``, ``delta_v``,
    ``duration_s``, ``final_phase`` and ``per_phase`` errors. Raises
    :class:`~agents.skills.pose_peers.MissingPeer` when a peer method's package is missing.
    """
    if method not in POSE_METHODS:
        raise ValueError(f"method must be one of {POSE_METHODS}, got {method!r}")
    rng = np.random.default_rng([seed, 1 + POSE_METHODS.index(method)])
    init = np.random.default_rng([seed, 0])  # same target and start for every method
    model = make_model("satellite")
    syms = symmetry_rotations(model.points)
    m, cam, chaser = plan.mission, plan.cameras, plan.chaser
    attitude_guidance = m.guidance == "attitude"
    K_far = make_intrinsics(cam.focal_px, cam.width / 2.0, cam.height / 2.0)
    K_near = make_intrinsics(cam.near_focal_px, cam.width / 2.0, cam.height / 2.0)
    K, near = K_far, False
    size = (cam.width, cam.height)
    n = mean_motion(plan.altitude_m)
    axis = init.standard_normal(3)
    w0 = axis / np.linalg.norm(axis) * np.radians(plan.target.spin_deg_s)
    target = TumblingBody(plan.target.inertia, w0, Rotation.random(random_state=init).as_matrix())
    r = np.array(chaser.start, dtype=float) + init.standard_normal(3) * 0.5
    v = np.array(chaser.start_velocity, dtype=float)
    sun = np.asarray(cam.sun, dtype=float) / np.linalg.norm(cam.sun)
    hold_axis = np.array([0.0, -1.0, 0.0]) if m.approach == "vbar" else np.array([-1.0, 0.0, 0.0])
    ecfg = EvoPoseConfig(pop_size=plan.pop_size, budget=plan.budget, frame_budget=plan.frame_budget)
    tracker = None
    if method in ("evopose", "evopose_no_tracking"):
        tracker = PoseTracker(model.points, K_far, seed=int(rng.integers(2**31 - 1)), config=ecfg,
                              techniques="all", restart_each_frame=method == "evopose_no_tracking")
    filt = AlphaBeta()
    att = AttitudeFilter(symmetries=syms)
    slew_step = np.radians(chaser.slew_rate_deg_s) * m.dt
    align_rate = np.radians(m.align_rate_deg_s)
    phase, t_phase, t = "ballistic", 0.0, 0.0
    a_cmd = np.zeros(3)
    dv = 0.0
    closest = float(np.linalg.norm(r))
    dock_axis = _unit(-r)  # the chaser's docking axis (LVLH); its attitude is known (star trackers)
    u0_body = port_body = None  # alignment start and the chosen port, target body frame
    collision = False
    contact: dict | None = None
    rows = []
    stm = cw_stm(n, m.dt)

    def reference(phase, t_phase, r_hat):
        """(r_ref, v_ref, a_ff) of the phase, from the estimates only."""
        synced = attitude_guidance and phase in ("alignment", "final_approach")
        if not synced:
            ref_r, ref_v = phase_reference(phase, t_phase, hold_axis, m)
            return ref_r, ref_v, np.zeros(3)
        if not att.locked:  # attitude lost: hold where the chaser is
            return r_hat.copy(), np.zeros(3), np.zeros(3)
        if phase == "alignment":
            u, tangent = great_circle(u0_body, port_body, align_rate * t_phase)
            return synchronised_reference(m.inspection_range, 0.0, 0.0, att.R, att.rate_lvlh(), u,
                                          tangent * align_rate)
        d, dd, ddd = approach_profile(t_phase, m)
        return synchronised_reference(d, dd, ddd, att.R, att.rate_lvlh(), port_body)

    for k in range(approach_steps(m)):
        # --- sense (the near camera below near_range_m of estimated range, 1 m hysteresis)
        if filt.r is not None:
            rho = float(np.linalg.norm(filt.r))
            switch = rho < cam.near_range_m if not near else rho > cam.near_range_m + 1.0
            if switch:
                near = not near
                K = K_near if near else K_far
                if tracker is not None:
                    tracker.set_intrinsics(K)
        R_cam = camera_rotation(-r)  # coarse bearing sensor: direction only
        pts, labels, R_true, t_true = render_corners(
            model, target.R, r, R_cam, K, size, sun, rng, noise_px=cam.noise_px,
            shadow_drop=cam.shadow_drop, glints=cam.glints)
        w0t = time.perf_counter()
        res = None
        if method == "ground_truth":  # the bound: the true pose every frame
            res = SimpleNamespace(rotation=R_true, translation=t_true, low_confidence=False,
                                  evaluations=0)
        elif len(pts) >= MIN_IMAGE_POINTS:  # fewer points fix no pose: a lost frame
            if tracker is not None:
                res = tracker.update(pts)
            elif method == "solvepnp_known_correspondences":
                res = solve_pnp_known(model.points, pts, labels, K)
            else:
                res = solve_cma(model.points, pts, K, seed=int(rng.integers(2**31 - 1)),
                                budget=plan.frame_budget, config=EvoPoseConfig(
                                    pop_size=plan.pop_size, budget=plan.frame_budget, robust=False))
        wall = time.perf_counter() - w0t
        if res is not None:
            re = rotation_error_deg(res.rotation, R_true, syms)
            te = float(np.linalg.norm(res.translation - t_true) / np.linalg.norm(t_true))
            good_fix = not res.low_confidence
            ev = res.evaluations
        else:
            re, te, good_fix, ev = 180.0, 1.0, False, 0
        # --- estimate (position, and the target's attitude and rate)
        filt.predict(m.dt, a_cmd + (cw_accel(filt.r, filt.v, n) if filt.r is not None else 0.0))
        used = filt.offer(-R_cam @ res.translation, m.dt) if good_fix else False
        att.predict(m.dt)
        if good_fix:
            att.offer(R_cam @ res.rotation, m.dt)
        r_hat = filt.r if filt.r is not None else r
        v_hat = filt.v if filt.v is not None else v
        # --- phase logic (on estimates)
        ref_r, ref_v, _ = reference(phase, t_phase, r_hat)
        err = float(np.linalg.norm(r_hat - ref_r))
        if phase == "ballistic" and t_phase >= m.ballistic_s and filt.r is not None:
            phase, t_phase = "reaching", 0.0
        elif phase == "reaching" and err < m.reach_tolerance and np.linalg.norm(v_hat) < 0.1:
            phase, t_phase = "inspection", 0.0
        elif (phase == "inspection" and t_phase * m.flyaround_rate_deg >= m.flyaround_deg
              and err < m.reach_tolerance):
            if not attitude_guidance:
                phase, t_phase = "final_approach", 0.0
            elif att.locked:  # go to the port facing the chaser, turning with the target
                u0_body = att.R.T @ _unit(r_hat)
                port_body = PORT_AXES_BODY[int(np.argmax(PORT_AXES_BODY @ u0_body))]
                phase, t_phase = "alignment", 0.0
        elif (phase == "alignment" and att.locked and err < m.reach_tolerance
              and align_rate * t_phase >= np.arccos(np.clip(np.dot(u0_body, port_body), -1, 1))):
            phase, t_phase = "final_approach", 0.0
        elif phase == "final_approach" and np.linalg.norm(r_hat) <= m.capture_range + 0.1:
            go = True
            if attitude_guidance:  # go / no-go on the estimates
                p_hat = att.R @ port_body if att.locked else None
                go = (p_hat is not None and att.age <= FRESH_FIX_S
                      and docking_attitude_error_deg(dock_axis, p_hat) <= 0.5 * m.attitude_tolerance_deg
                      and np.linalg.norm(r_hat - np.dot(r_hat, p_hat) * p_hat) <= 0.5 * m.capture_tolerance)
            if go:  # contact: judged on the truth
                p = facing_port(target.R, r)
                along = float(np.dot(r, p))
                w_l = target.R @ target.w
                contact = {
                    "attitude_error_deg": docking_attitude_error_deg(dock_axis, p),
                    "contact_position_error_m": float(np.linalg.norm(r - m.capture_range * p)),
                    "contact_range_error_m": abs(along - m.capture_range),
                    "contact_lateral_m": float(np.linalg.norm(r - along * p)),
                    "contact_speed_m_s": float(np.linalg.norm(v - np.cross(w_l, r))),
                    "position_estimate_error_m": float(np.linalg.norm(r_hat - r)),
                    "port_estimate_error_deg": (angle_between_deg(att.R @ port_body, p)
                                                if attitude_guidance else None),
                }
                failed = [name for name, bad in (
                    ("range", contact["contact_range_error_m"] > m.capture_tolerance),
                    ("lateral", contact["contact_lateral_m"] > m.capture_tolerance),
                    ("speed", contact["contact_speed_m_s"] > m.capture_speed),
                    ("attitude", contact["attitude_error_deg"] > m.attitude_tolerance_deg)) if bad]
                contact["failed"] = failed
                phase = "contact_failed" if failed else "captured"
        ref_r, ref_v, a_ff = reference(phase, t_phase, r_hat)
        # --- guidance
        if phase in ("ballistic", "captured", "contact_failed") or filt.r is None:
            a_cmd = np.zeros(3)
        else:
            bw = (chaser.dock_bandwidth if attitude_guidance and phase in ("alignment", "final_approach")
                  else chaser.bandwidth)
            a_cmd = (a_ff + bw * bw * (ref_r - r_hat) + 2.0 * bw * (ref_v - v_hat)
                     - cw_accel(r_hat, v_hat, n))
            na = float(np.linalg.norm(a_cmd))
            if na > chaser.max_accel:
                a_cmd *= chaser.max_accel / na
        dv += float(np.linalg.norm(a_cmd)) * m.dt
        p_true = facing_port(target.R, r)
        att_err = rotation_error_deg(att.R, target.R, syms) if att.locked else None
        if on_step is not None:
            on_step({"method": method, "guidance": m.guidance, "t": t, "phase": phase,
                     "x": r[0], "y": r[1], "z": r[2],
                     "x_est": r_hat[0], "y_est": r_hat[1], "z_est": r_hat[2],
                     "range": float(np.linalg.norm(r)), "rot_err_deg": re, "trans_err_rel": te,
                     "attitude_est_err_deg": att_err, "guidance_err_m": err,
                     "dock_axis_err_deg": docking_attitude_error_deg(dock_axis, p_true),
                     "camera": "near" if near else "far", "fix": good_fix, "fix_used": bool(used),
                     "n_points": int(len(pts)), "n_false": int(np.sum(labels < 0)),
                     "evaluations": ev, "delta_v": dv, "wall_s": wall})
        rows.append((phase, re, te, ev, wall))
        if phase in ("captured", "contact_failed"):
            break
        # --- attitude: the docking axis slews onto the estimated port (or the target)
        if attitude_guidance and phase in ("alignment", "final_approach") and att.locked:
            # where the port will be when the axis is next judged (one step on)
            goal = -(att.R @ Rotation.from_rotvec(att.w * m.dt).as_matrix() @ port_body)
        else:
            goal = -r_hat
        dock_axis = slew(dock_axis, goal, slew_step)
        # --- propagate
        x = stm @ np.concatenate([r, v + a_cmd * m.dt])
        r, v = x[:3], x[3:]
        target.step(m.dt)
        t += m.dt
        if not (attitude_guidance and phase in ("alignment", "final_approach") and not att.locked):
            t_phase += m.dt
        closest = min(closest, float(np.linalg.norm(r)))
        if np.linalg.norm(r) < m.keep_out:
            collision = True
            break
    return _summary(rows, contact, collision, closest, dv, t, phase, m.guidance)


def _summary(rows, contact, collision, closest, dv, t, phase, guidance) -> dict:
    """The mission's figures from its per-frame ``rows`` (phase, rotation error, translation
    error, evaluations, wall s) and its end (see :func:`fly_approach`)."""
    rot = np.array([x[1] for x in rows])
    tr = np.array([x[2] for x in rows])
    per_phase = {}
    for ph in PHASES:
        sel = [i for i, x in enumerate(rows) if x[0] == ph]
        if sel:
            per_phase[ph] = {"median_rot_err_deg": float(np.median(rot[sel])),
                             "median_trans_err_rel": float(np.median(tr[sel])),
                             "success_rate": float(np.mean((rot[sel] < 5) & (tr[sel] < 0.05))),
                             "frames": len(sel)}
    if contact is None:
        contact = {k: None for k in ("attitude_error_deg", "contact_position_error_m", "contact_range_error_m",
                                     "contact_lateral_m", "contact_speed_m_s", "position_estimate_error_m",
                                     "port_estimate_error_deg")}
        contact["failed"] = ["collision"] if collision else ["timeout"]
    failed = contact.pop("failed")
    return {"success_rate": float(np.mean((rot < 5) & (tr < 0.05))),
            "median_rot_err_deg": float(np.median(rot)), "median_trans_err_rel": float(np.median(tr)),
            "evaluations": float(np.mean([x[3] for x in rows])),
            "wall_s": float(np.mean([x[4] for x in rows])),
            "guidance": guidance, "docked": not failed, "contact": phase in ("captured", "contact_failed"),
            "dock_failure": ",".join(failed) if failed else "", **contact,
            "collision": collision, "closest_approach_m": closest,
            "delta_v": dv, "duration_s": t, "final_phase": phase, "per_phase": per_phase}
