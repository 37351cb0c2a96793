"""Experiment kind ``satellite``: vision-based relative navigation of a servicing chaser to a
tumbling target, with EvoPose in the guidance loop (the seed's satellite servicing mission).

The target tumbles torque-free; the chaser moves by the Clohessy-Wiltshire equations; its
camera images the target's corners (shadows drop points, reflections add false ones); a pose
method estimates the target's pose in each frame; the guidance flies the seed's phases —
ballistic, reaching, inspection fly-around, (alignment,) final approach along V-bar or R-bar,
capture — from the *estimated* relative state (see :mod:`experiments.kinds._satellite_sim`).

**Guidance** (``mission.guidance``):

- ``"attitude"`` (default): the early phases (ballistic, reaching, inspection) use the
  estimated position only. After the inspection the chaser docks with the target's port:
  *alignment* flies it, at ``inspection_range``, along a great circle *in the target's body
  frame* (at ``align_rate_deg_s``) onto the axis of the port facing it, turning with the
  target; the *final approach* closes along that rotating port axis with the old speed
  profile. Both use the target's attitude and rate estimated from the pose method's rotation
  (an SO(3) alpha-beta filter over the fixes, :class:`~experiments.kinds._satellite_sim.AttitudeFilter`;
  never the ground truth), with the reference's velocity and acceleration fed forward and
  the PD at ``chaser.dock_bandwidth``; the chaser's docking axis slews (at most
  ``chaser.slew_rate_deg_s``) onto the estimated port axis one step ahead.
- ``"position"``: the old behaviour — down the fixed LVLH V-bar / R-bar axis on the estimated
  position only, the docking axis pointing at the target.

**Ports.** The satellite model looks the same after a 180 deg turn about any body axis, so the
image cannot tell its +x face from its -x face: the target carries a port on both, and the
chaser docks with the one facing it (``_satellite_sim.PORT_AXES_BODY``). The corridor along
body x is clear of the solar panels.

**Cameras.** A far-range camera (``camera.focal_px``) and a wide-angle near-range camera
(``camera.near_focal_px``) on the same boresight; the near one images the target while the
estimated range is below ``camera.near_range_m`` (1 m hysteresis). At ``focal_px = 800`` the
panels leave the frame below about 9 m and EvoPose's fits break (measured with the far camera
alone: 4 of 6 R-bar and 1 of 6 V-bar seeds missed the port, the attitude estimate coasting on
a stale rate once the fits were lost); the pose track carries over the switch
(:meth:`agents.skills.evopose.PoseTracker.set_intrinsics`).

**Docking success** (one contact per mission, judged on the truth). Contact happens on the
final approach at the first step whose estimated range is within 0.1 m of ``capture_range``
(the capture mechanism's reach from the target centre) and, for attitude guidance, whose
go / no-go on the estimates passes: an attitude fix at most ``FRESH_FIX_S`` s old, the docking
axis within half ``attitude_tolerance_deg`` of the estimated port axis, the estimated lateral
offset from that axis below half ``capture_tolerance`` (a no-go keeps flying). The contact
docks when, with ``p`` the true axis of the port facing the chaser: the range error along
``p`` and the lateral offset from it are both <= ``capture_tolerance`` (m), the chaser's speed
relative to the target's surface there (``|v - w x r|``) is <= ``capture_speed`` (m/s), and
the angle between the chaser's docking axis and ``-p`` is <= ``attitude_tolerance_deg``
(default 5 deg, a typical docking-mechanism misalignment limit). A failed contact ends the
mission (``final_phase = "contact_failed"``); no contact by ``max_time_s`` is a timeout; a
true range below ``keep_out`` is a collision.

Methods (``methods``), each flying its own mission from the same start: ``evopose``
(:class:`agents.skills.evopose.PoseTracker`, Table 1 techniques on), ``evopose_no_tracking``
(a fresh EvoPose search each frame, same frame budget), ``solvepnp_known_correspondences``
(OpenCV given the true correspondences: the ideal sensor), ``cma`` (CMA-ES each frame with the
frame budget; slow in Python — off by default), ``ground_truth`` (the true pose every frame:
the bound on what the guidance can do).

Summary per method: ``success_rate`` (frames with rotation error < 5 deg and translation error
< 5 %), ``median_rot_err_deg``, ``median_trans_err_rel``, ``evaluations`` and ``wall_s`` (per
frame), ``guidance``, ``docked``, ``contact`` (reached contact), ``dock_failure`` (the failed
criteria, comma-separated among range, lateral, speed, attitude, or timeout / collision; empty
when docked), at contact (``None`` without one) ``attitude_error_deg``,
``contact_position_error_m`` (to the port's capture point), ``contact_range_error_m``,
``contact_lateral_m``, ``contact_speed_m_s``, ``position_estimate_error_m`` (the chaser's
estimate of its own position) and ``port_estimate_error_deg`` (estimated vs true port axis;
attitude guidance only); ``closest_approach_m`` (true, to the target centre), ``delta_v``
(m/s, sum of |a| dt), ``duration_s`` (time to contact), ``collision``, ``final_phase`` and
``per_phase`` errors.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from agents.skills.evopose import EvoPoseConfig, PoseTracker
from agents.skills.evopose_problem import MIN_IMAGE_POINTS
from agents.skills.evopose_problem import make_intrinsics
from agents.skills.evopose_scenes import make_model, rotation_error_deg, symmetry_rotations
from agents.skills.pose_peers import MissingPeer, solve_cma, solve_pnp_known
from experiments.kinds._satellite_sim import (
    PHASES,
    PORT_AXES_BODY,
    AlphaBeta,
    AttitudeFilter,
    TumblingBody,
    _expm_so3,
    angle_between_deg,
    approach_profile,
    camera_rotation,
    cw_accel,
    cw_stm,
    docking_attitude_error_deg,
    facing_port,
    great_circle,
    mean_motion,
    phase_reference,
    render_corners,
    slew,
    synchronised_reference,
)
from experiments.plotting import by_seed, colour, first_seed, pyplot, save, seed_band
from experiments.registry import ExperimentConfig, Kind, StrictModel, register
from experiments.runlog import timer


def _vec3(v, name):
    if len(v) != 3:
        raise ValueError(f"{name} must have 3 components, got {len(v)}")
    return v


class Orbit(StrictModel):
    altitude_m: float = Field(500e3, gt=100e3, lt=50_000e3, description="circular orbit altitude, m")


class Target(StrictModel):
    inertia: list[float] = Field(default_factory=lambda: [900.0, 600.0, 1000.0],
                                 description="principal moments, kg m^2")
    spin_deg_s: float = Field(1.0, ge=0, le=30, description="initial tumble rate, deg/s")

    @field_validator("inertia")
    @classmethod
    def _pos(cls, v):
        _vec3(v, "inertia")
        if any(x <= 0 for x in v):
            raise ValueError(f"inertia moments must be > 0, got {v}")
        return v


class Chaser(StrictModel):
    start: list[float] = Field(default_factory=lambda: [0.0, -60.0, 0.0],
                               description="initial position relative to the target in LVLH, m")
    start_velocity: list[float] = Field(default_factory=lambda: [0.0, 0.05, 0.0], description="m/s")
    max_accel: float = Field(0.05, gt=0, description="thrust acceleration limit, m/s^2")
    slew_rate_deg_s: float = Field(3.0, gt=0, le=180, description="attitude slew-rate limit of the docking axis, deg/s")
    bandwidth: float = Field(0.03, gt=0, le=1, description="guidance PD natural frequency, rad/s")
    dock_bandwidth: float = Field(0.1, gt=0, le=1, description="PD natural frequency while turning with the "
                                                                "target (attitude guidance: alignment and final approach), rad/s")

    @field_validator("start", "start_velocity")
    @classmethod
    def _three(cls, v):
        return _vec3(v, "vector")


class Mission(StrictModel):
    approach: Literal["vbar", "rbar"] = "vbar"
    guidance: Literal["attitude", "position"] = Field(
        "attitude", description="attitude: align with the estimated port in the last phases; position: the old "
                                "position-only guidance down the LVLH axis")
    ballistic_s: float = Field(30.0, ge=0, description="coast before the reaching burn, s")
    inspection_range: float = Field(20.0, gt=0, description="hold and fly-around range, m")
    flyaround_deg: float = Field(360.0, ge=0, le=720)
    flyaround_rate_deg: float = Field(1.2, gt=0, description="fly-around angular rate, deg/s")
    approach_speed: float = Field(0.15, gt=0, description="final approach closing speed, m/s")
    capture_range: float = Field(4.0, gt=0, description="capture (arm reach) range from centre, m")
    capture_tolerance: float = Field(0.5, gt=0, description="range and lateral tolerance at capture, m")
    capture_speed: float = Field(0.1, gt=0, description="max speed relative to the target's surface at contact, m/s")
    attitude_tolerance_deg: float = Field(5.0, gt=0, le=90, description="max angle between the docking axis and "
                                                                         "the port axis at contact, deg")
    align_rate_deg_s: float = Field(1.0, gt=0, le=10, description="alignment fly-around rate in the target's frame, deg/s")
    keep_out: float = Field(2.5, gt=0, description="true range below this is a collision, m")
    reach_tolerance: float = Field(1.5, gt=0, description="position error to end a phase, m")
    max_time_s: float = Field(1500.0, gt=0, le=1e6)
    dt: float = Field(1.0, gt=0, le=60, description="control and camera period, s")

    @model_validator(mode="after")
    def _ranges(self):
        if not self.keep_out < self.capture_range < self.inspection_range:
            raise ValueError(f"need keep_out < capture_range < inspection_range, got {self.keep_out}, "
                             f"{self.capture_range}, {self.inspection_range}")
        return self


class Camera(StrictModel):
    focal_px: float = Field(800.0, gt=0, description="far-range camera focal length, px")
    near_focal_px: float = Field(300.0, gt=0, description="near-range (wide-angle) camera focal length, px")
    near_range_m: float = Field(12.0, ge=0, description="estimated range below which the near camera images "
                                                        "the target (0: never)")
    width: int = Field(640, ge=16)
    height: int = Field(480, ge=16)
    noise_px: float = Field(0.5, ge=0)
    shadow_drop: float = Field(0.5, ge=0, le=1, description="probability a shadowed corner is lost")
    glints: float = Field(0.5, ge=0, description="mean reflections (false points) per frame")
    sun: list[float] = Field(default_factory=lambda: [1.0, 0.4, 0.3], description="Sun direction, LVLH")

    @field_validator("sun")
    @classmethod
    def _sun(cls, v):
        _vec3(v, "sun")
        if np.linalg.norm(v) == 0:
            raise ValueError("sun direction must be non-zero")
        return v


class SatelliteConfig(ExperimentConfig):
    kind: Literal["satellite"] = "satellite"
    methods: list[Literal["evopose", "evopose_no_tracking", "solvepnp_known_correspondences", "cma",
                          "ground_truth"]] = Field(
        default_factory=lambda: ["evopose", "evopose_no_tracking", "solvepnp_known_correspondences"])
    pop_size: int = Field(50, ge=4, le=10_000)
    budget: int = Field(10000, ge=100, description="evaluations for (re-)acquisition")
    frame_budget: int = Field(1000, ge=100, description="evaluations per tracking frame")
    orbit: Orbit = Field(default_factory=Orbit)
    target: Target = Field(default_factory=Target)
    chaser: Chaser = Field(default_factory=Chaser)
    mission: Mission = Field(default_factory=Mission)
    camera: Camera = Field(default_factory=Camera)

    @model_validator(mode="after")
    def _budgets(self):
        if self.budget < 2 * self.pop_size + 1 or self.frame_budget < 2 * self.pop_size:
            raise ValueError(f"budget must be >= 2 * pop_size + 1 = {2 * self.pop_size + 1} and "
                             f"frame_budget >= 2 * pop_size = {2 * self.pop_size}")
        return self


METHODS = ("evopose", "evopose_no_tracking", "solvepnp_known_correspondences", "cma", "ground_truth")


#: The go / no-go for contact needs an attitude fix taken at most this long ago (s).
FRESH_FIX_S = 10.0


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def _fly(cfg: SatelliteConfig, method: str, seed: int, log) -> dict:
    rng = np.random.default_rng([seed, 1 + METHODS.index(method)])
    init = np.random.default_rng([seed, 0])  # same target and start for every method
    from types import SimpleNamespace

    from scipy.spatial.transform import Rotation

    model = make_model("satellite")
    syms = symmetry_rotations(model.points)
    m, cam = cfg.mission, cfg.camera
    attitude_guidance = m.guidance == "attitude"
    K_far = make_intrinsics(cam.focal_px, cam.width / 2.0, cam.height / 2.0)
    K_near = make_intrinsics(cam.near_focal_px, cam.width / 2.0, cam.height / 2.0)
    K, near = K_far, False
    size = (cam.width, cam.height)
    n = mean_motion(cfg.orbit.altitude_m)
    axis = init.standard_normal(3)
    w0 = axis / np.linalg.norm(axis) * np.radians(cfg.target.spin_deg_s)
    target = TumblingBody(cfg.target.inertia, w0, Rotation.random(random_state=init).as_matrix())
    r = np.array(cfg.chaser.start, dtype=float) + init.standard_normal(3) * 0.5
    v = np.array(cfg.chaser.start_velocity, dtype=float)
    sun = np.asarray(cam.sun, dtype=float) / np.linalg.norm(cam.sun)
    hold_axis = np.array([0.0, -1.0, 0.0]) if m.approach == "vbar" else np.array([-1.0, 0.0, 0.0])
    ecfg = EvoPoseConfig(pop_size=cfg.pop_size, budget=cfg.budget, frame_budget=cfg.frame_budget)
    tracker = None
    if method in ("evopose", "evopose_no_tracking"):
        tracker = PoseTracker(model.points, K_far, seed=int(rng.integers(2**31 - 1)), config=ecfg,
                              techniques="all", restart_each_frame=method == "evopose_no_tracking")
    filt = AlphaBeta()
    att = AttitudeFilter(symmetries=syms)
    slew_step = np.radians(cfg.chaser.slew_rate_deg_s) * m.dt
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
    steps = int(np.ceil(m.max_time_s / m.dt))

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

    with log.progress(steps, f"satellite {method}") as bar:
        for k in range(steps):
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
            w0t = timer()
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
                                    budget=cfg.frame_budget, config=EvoPoseConfig(
                                        pop_size=cfg.pop_size, budget=cfg.frame_budget, robust=False))
            wall = timer() - w0t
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
                bw = (cfg.chaser.dock_bandwidth if attitude_guidance and phase in ("alignment", "final_approach")
                      else cfg.chaser.bandwidth)
                a_cmd = (a_ff + bw * bw * (ref_r - r_hat) + 2.0 * bw * (ref_v - v_hat)
                         - cw_accel(r_hat, v_hat, n))
                na = float(np.linalg.norm(a_cmd))
                if na > cfg.chaser.max_accel:
                    a_cmd *= cfg.chaser.max_accel / na
            dv += float(np.linalg.norm(a_cmd)) * m.dt
            p_true = facing_port(target.R, r)
            att_err = rotation_error_deg(att.R, target.R, syms) if att.locked else None
            log.record({"method": method, "guidance": m.guidance, "t": t, "phase": phase,
                        "x": r[0], "y": r[1], "z": r[2],
                        "x_est": r_hat[0], "y_est": r_hat[1], "z_est": r_hat[2],
                        "range": float(np.linalg.norm(r)), "rot_err_deg": re, "trans_err_rel": te,
                        "attitude_est_err_deg": att_err, "guidance_err_m": err,
                        "dock_axis_err_deg": docking_attitude_error_deg(dock_axis, p_true),
                        "camera": "near" if near else "far", "fix": good_fix, "fix_used": bool(used), "n_points": int(len(pts)), "n_false": int(np.sum(labels < 0)),
                        "evaluations": ev, "delta_v": dv, "wall_s": wall})
            rows.append((phase, re, te, ev, wall))
            bar.update(1)
            if phase in ("captured", "contact_failed"):
                break
            # --- attitude: the docking axis slews onto the estimated port (or the target)
            if attitude_guidance and phase in ("alignment", "final_approach") and att.locked:
                # where the port will be when the axis is next judged (one step on)
                goal = -(att.R @ _expm_so3(att.w * m.dt) @ port_body)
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
            "guidance": m.guidance, "docked": not failed, "contact": phase in ("captured", "contact_failed"),
            "dock_failure": ",".join(failed) if failed else "", **contact,
            "collision": collision, "closest_approach_m": closest,
            "delta_v": dv, "duration_s": t, "final_phase": phase, "per_phase": per_phase}


def run(cfg: SatelliteConfig, seed: int, log) -> dict:
    out, skipped = {}, {}
    for method in cfg.methods:
        try:
            out[method] = _fly(cfg, method, seed, log)
        except MissingPeer as exc:
            skipped[method] = str(exc)
    if skipped:
        out["skipped"] = skipped
    return out


def plot(runs, out_dir: Path) -> list[Path]:
    """Per run: pose error over time per method (geometric mean over seeds with a 95 % band on
    log10 values; phases marked from the first seed's first method) and the 3-D approach
    trajectory of the first seed (a one-seed picture)."""
    plt = pyplot()

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for run_ in runs:
        recs = run_.records
        methods = sorted({r["method"] for r in recs})
        if not methods:
            continue
        seed0 = first_seed(run_)
        fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        for i, mth in enumerate(methods):
            per = by_seed(recs, lambda r, m=mth: r["method"] == m)
            tt = [[r["t"] for r in rr] for rr in per.values()]
            seed_band(axes[0], tt, [[max(r["rot_err_deg"], 1e-3) for r in rr] for rr in per.values()],
                      mth, colour(i), log=True, lw=0.8)
            seed_band(axes[1], tt, [[max(r["trans_err_rel"], 1e-5) for r in rr] for rr in per.values()],
                      None, colour(i), log=True, lw=0.8)
        for ax in axes:
            ax.set_yscale("log")
        first = [r for r in recs if r["method"] == methods[0] and r["seed"] == seed0]
        for i in range(1, len(first)):
            if first[i]["phase"] != first[i - 1]["phase"]:
                for ax in axes:
                    ax.axvline(first[i]["t"], color="grey", lw=0.5, ls=":")
                axes[0].text(first[i]["t"], 90, first[i]["phase"], fontsize=6, rotation=90, va="top")
        axes[0].axhline(5, color="k", lw=0.5, ls="--")
        axes[1].axhline(0.05, color="k", lw=0.5, ls="--")
        axes[0].set_ylabel("rotation error, deg")
        axes[1].set_ylabel("translation error / range")
        axes[1].set_xlabel(f"time, s (phases: seed {seed0}, {methods[0]})")
        axes[0].legend(fontsize=7)
        axes[0].set_title(f"satellite relative navigation: {run_.label}")
        paths.append(save(fig, out_dir / f"{run_.label}_pose_error.png", dpi=100))

        fig = plt.figure(figsize=(7, 6))
        ax = fig.add_subplot(projection="3d")
        mine = [r for r in recs if r["seed"] == seed0]
        for mth in methods:
            rr = [r for r in mine if r["method"] == mth]
            if rr:
                ax.plot([r["y"] for r in rr], [r["x"] for r in rr], [r["z"] for r in rr], lw=1,
                        label=f"{mth} (true)")
        ax.scatter([0], [0], [0], color="k", marker="*", s=80, label="target")
        xyz = np.array([[r["y"], r["x"], r["z"]] for r in mine] + [[0.0, 0.0, 0.0]])
        span = np.maximum(xyz.max(axis=0) - xyz.min(axis=0), 1.0)
        span = np.maximum(span, 0.25 * span.max())  # keep a flat orbit-plane path readable
        ax.set_box_aspect(tuple(span / span.max()))  # equal metres in the orbit plane
        ax.set_xlabel("V-bar y, m")
        ax.set_ylabel("R-bar x, m")
        ax.set_zlabel("orbit normal z, m")
        ax.legend(fontsize=6)
        ax.set_title(f"approach trajectory (LVLH), seed {seed0}")
        paths.append(save(fig, out_dir / f"{run_.label}_trajectory.png", dpi=100))
    return paths


KIND = register(Kind(name="satellite", schema=SatelliteConfig, run=run, plot=plot,
                     description="chaser docks with a tumbling target, EvoPose in the guidance loop (CW)"))
