"""Experiment kind ``satellite``: vision-based relative navigation of a servicing chaser to a
tumbling target, with EvoPose in the guidance loop (the seed's satellite servicing mission).

The target tumbles torque-free; the chaser moves by the Clohessy-Wiltshire equations; its
camera images the target's corners (shadows drop points, reflections add false ones); a pose
method estimates the target's pose in each frame; the guidance flies the seed's phases —
ballistic, reaching, inspection fly-around, final approach along V-bar or R-bar, capture —
from the *estimated* relative position (see :mod:`experiments.kinds._satellite_sim`).

Methods (``methods``), each flying its own mission from the same start: ``evopose``
(:class:`agents.skills.evopose.PoseTracker`, Table 1 techniques on), ``evopose_no_tracking``
(a fresh EvoPose search each frame, same frame budget), ``solvepnp_known_correspondences``
(OpenCV given the true correspondences: the ideal sensor), ``cma`` (CMA-ES each frame with the
frame budget; slow in Python — off by default).

Summary per method: ``success_rate`` (frames with rotation error < 5 deg and translation error
< 5 %), ``median_rot_err_deg``, ``median_trans_err_rel``, ``evaluations`` and ``wall_s`` (per
frame), ``docked``, ``closest_approach_m`` (true, to the target centre), ``delta_v`` (m/s,
sum of |a| dt), ``duration_s``, ``collision``, and ``per_phase`` errors.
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
from experiments.kinds._pose_methods import MissingPeer, solve_cma, solve_pnp_known
from experiments.kinds._satellite_sim import (
    PHASES,
    AlphaBeta,
    TumblingBody,
    camera_rotation,
    cw_accel,
    cw_stm,
    mean_motion,
    phase_reference,
    render_corners,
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
    bandwidth: float = Field(0.03, gt=0, le=1, description="guidance PD natural frequency, rad/s")

    @field_validator("start", "start_velocity")
    @classmethod
    def _three(cls, v):
        return _vec3(v, "vector")


class Mission(StrictModel):
    approach: Literal["vbar", "rbar"] = "vbar"
    ballistic_s: float = Field(30.0, ge=0, description="coast before the reaching burn, s")
    inspection_range: float = Field(20.0, gt=0, description="hold and fly-around range, m")
    flyaround_deg: float = Field(360.0, ge=0, le=720)
    flyaround_rate_deg: float = Field(1.2, gt=0, description="fly-around angular rate, deg/s")
    approach_speed: float = Field(0.15, gt=0, description="final approach closing speed, m/s")
    capture_range: float = Field(4.0, gt=0, description="capture (arm reach) range from centre, m")
    capture_tolerance: float = Field(0.5, gt=0, description="range and lateral tolerance at capture, m")
    capture_speed: float = Field(0.1, gt=0, description="max relative speed at capture, m/s")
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
    focal_px: float = Field(800.0, gt=0)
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
    methods: list[Literal["evopose", "evopose_no_tracking", "solvepnp_known_correspondences", "cma"]] = Field(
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


def _fly(cfg: SatelliteConfig, method: str, seed: int, log) -> dict:
    rng = np.random.default_rng([seed, 1 + ("evopose", "evopose_no_tracking",
                                            "solvepnp_known_correspondences", "cma").index(method)])
    init = np.random.default_rng([seed, 0])  # same target and start for every method
    from scipy.spatial.transform import Rotation

    model = make_model("satellite")
    syms = symmetry_rotations(model.points)
    m, cam = cfg.mission, cfg.camera
    K = make_intrinsics(cam.focal_px, cam.width / 2.0, cam.height / 2.0)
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
        tracker = PoseTracker(model.points, K, seed=int(rng.integers(2**31 - 1)), config=ecfg,
                              techniques="all", restart_each_frame=method == "evopose_no_tracking")
    filt = AlphaBeta()
    wp, wd = cfg.chaser.bandwidth ** 2, 2.0 * cfg.chaser.bandwidth
    phase, t_phase, t = "ballistic", 0.0, 0.0
    a_cmd = np.zeros(3)
    dv = 0.0
    closest = float(np.linalg.norm(r))
    docked = collision = False
    rows = []
    stm = cw_stm(n, m.dt)
    steps = int(np.ceil(m.max_time_s / m.dt))
    with log.progress(steps, f"satellite {method}") as bar:
        for k in range(steps):
            # --- sense
            R_cam = camera_rotation(-r)  # coarse bearing sensor: direction only
            pts, labels, R_true, t_true = render_corners(
                model, target.R, r, R_cam, K, size, sun, rng, noise_px=cam.noise_px,
                shadow_drop=cam.shadow_drop, glints=cam.glints)
            w0t = timer()
            res = None
            if len(pts) >= MIN_IMAGE_POINTS:  # fewer points fix no pose: a lost frame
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
            # --- estimate
            filt.predict(m.dt, a_cmd + (cw_accel(filt.r, filt.v, n) if filt.r is not None else 0.0))
            used = filt.offer(-R_cam @ res.translation, m.dt) if good_fix else False
            r_hat = filt.r if filt.r is not None else r
            v_hat = filt.v if filt.v is not None else v
            # --- phase logic (on estimates)
            ref_r, ref_v = phase_reference(phase, t_phase, hold_axis, m)
            err = float(np.linalg.norm(r_hat - ref_r))
            if phase == "ballistic" and t_phase >= m.ballistic_s and filt.r is not None:
                phase, t_phase = "reaching", 0.0
            elif phase == "reaching" and err < m.reach_tolerance and np.linalg.norm(v_hat) < 0.1:
                phase, t_phase = "inspection", 0.0
            elif (phase == "inspection" and t_phase * m.flyaround_rate_deg >= m.flyaround_deg
                  and err < m.reach_tolerance):
                phase, t_phase = "final_approach", 0.0
            elif phase == "final_approach" and np.linalg.norm(r_hat) <= m.capture_range + 0.1:
                rng_true = float(np.linalg.norm(r))
                lateral = float(np.linalg.norm(r - np.dot(r, hold_axis) * hold_axis))
                if (abs(rng_true - m.capture_range) < m.capture_tolerance and lateral < m.capture_tolerance
                        and np.linalg.norm(v) < m.capture_speed):
                    docked = True
                    phase = "captured"
            ref_r, ref_v = phase_reference(phase, t_phase, hold_axis, m)
            # --- guidance
            if phase in ("ballistic", "captured") or filt.r is None:
                a_cmd = np.zeros(3)
            else:
                a_cmd = wp * (ref_r - r_hat) + wd * (ref_v - v_hat) - cw_accel(r_hat, v_hat, n)
                na = float(np.linalg.norm(a_cmd))
                if na > cfg.chaser.max_accel:
                    a_cmd *= cfg.chaser.max_accel / na
            dv += float(np.linalg.norm(a_cmd)) * m.dt
            log.record({"method": method, "t": t, "phase": phase, "x": r[0], "y": r[1], "z": r[2],
                        "x_est": r_hat[0], "y_est": r_hat[1], "z_est": r_hat[2],
                        "range": float(np.linalg.norm(r)), "rot_err_deg": re, "trans_err_rel": te,
                        "fix": good_fix, "fix_used": bool(used), "n_points": int(len(pts)), "n_false": int(np.sum(labels < 0)),
                        "evaluations": ev, "delta_v": dv, "wall_s": wall})
            rows.append((phase, re, te, ev, wall))
            bar.update(1)
            if phase == "captured":
                break
            # --- propagate
            x = stm @ np.concatenate([r, v + a_cmd * m.dt])
            r, v = x[:3], x[3:]
            target.step(m.dt)
            t += m.dt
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
    return {"success_rate": float(np.mean((rot < 5) & (tr < 0.05))),
            "median_rot_err_deg": float(np.median(rot)), "median_trans_err_rel": float(np.median(tr)),
            "evaluations": float(np.mean([x[3] for x in rows])),
            "wall_s": float(np.mean([x[4] for x in rows])),
            "docked": docked, "collision": collision, "closest_approach_m": closest,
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
