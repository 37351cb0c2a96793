"""Skills called at the moment of use: one attempt of EvoPose or of the bin pick on what a
robot senses there and then (the design's data flow 4).

A mission executor holds one :class:`PoseUse` and/or one :class:`BinPickUse` per robot, built
once, and calls ``attempt`` each time the robot works at an *inspect/dock* or a *pick* job.
Each attempt returns a :class:`SkillAttempt`: whether it succeeded, the simulated seconds it
took, why it failed, and what was measured. Nothing raises out of an attempt: an exception in
the skill's code comes back as a failed attempt whose ``reason`` is the exception's text, so a
mission never crashes on a skill.

**Pose use** (:class:`PoseUse`). The robot's camera sees the target's corner model
(:func:`agents.skills.evopose_scenes.make_model`) projected from the actual relative pose
``(R, t)`` camera <- target, which the caller computes from the robot's and the target's poses
in the world with :func:`relative_pose`. The image gets the defects of the ``pose`` kind
(:func:`~agents.skills.evopose_scenes.synthesize_image`: pixel noise, missing points, false
positives), EvoPose (:func:`~agents.skills.evopose.estimate_pose`, library defaults unless a
config or budget is given) solves it, and the estimate is scored against the truth as
:mod:`agents.skills.evopose_capability` does: rotation error modulo the model's symmetries below
5 degrees and translation error below 5 % of the distance. A target that shows fewer than
``min_visible`` of its corners (behind the camera, outside the image, too much of it
self-occluded) fails with the reason "target out of view" before any solve and costs no
time; it is marked ``detail["retryable"] = False`` since the same view gives the same
geometry. Gives-up rule: :meth:`PoseUse.should_retry` — retry a failed solve until
``max_attempts`` attempts have been made (3 by default: at the 78 % measured below three tries
fail together in about 1 % of the visits), never retry an out-of-view target from the same
spot (the caller must move the robot first).

Measured (library EvoPose defaults, 0.5 px noise, 10 % missing, no false positives, random
attitude, centre in the middle half of the image, 50 attempts): the satellite at 4-6 model
sizes (22-34 m) succeeds in 78 % at 0.21 s wall per attempt; at 4-6 m it succeeds in 8 %: its
5.6 m span overflows the 640 px image there (up to 1100 px), corners fall outside and the
search box that EvoPose derives from the image's extent is wrong. A mission should inspect a
satellite from >= ~20 m (the cube, 1 m, at 4-6 m: 80 % over 30 attempts, 0.11 s).

**Bin-pick use** (:class:`BinPickUse`). A bin with the target shape and ``others`` clutter
shapes is rendered as a depth image by :func:`agents.skills.bin_scene.synthetic_bin_scene`
(stereo noise, flying pixels, dropouts), pre-processed and PPF-matched by
:class:`agents.skills.bin_picking.BinPickingSkill` with the ``binpick`` kind's default vision
settings. The synthetic scene's world has the bin's floor at z = 0 and its centre at the
origin; the arm's base is placed so that the bin centre is at ``bin_centre`` = (0.40, 0) m in
the arm frame, as in ``envs.bin_pick`` (the camera -> robot transform is the scene's own
``cam_to_world`` shifted by that offset: a perfectly calibrated cell). The best pose is checked
against the nearest true object of that shape (ADD-S below 0.1 x the shape's diameter,
:func:`~agents.skills.bin_scene.adds_error`), its top-down grasp candidates are tried in order
with the arm's closed-form IK (:func:`agents.skills.arm.top_down_ik`) at the grasp, 0.10 m
above it and 0.12 m lifted, and the first candidate reachable at all three is executed, with
the finger yaw or yaw + 180 deg (the same two-finger grasp), whichever moves faster. The
pick time is the arm trajectory's: home -> above -> grasp -> close (0.8 s) -> lift -> home, each
move a quintic under the joint speed limits (:func:`agents.skills.arm.pick_motion_time`).
``time_s = compute_s + motion``; the arm moves whenever a reachable grasp was chosen, also
when the pose was wrong (the robot cannot know; the grasp then misses). **The grasp physics is
not simulated here** (pybullet's ``BinPickEnv`` does that, in the ``binpick`` kind): success is
vision + reachability, i.e. the pose within tolerance and a reachable grasp.

Resolution: the scene is rendered at ``resolution`` (320 x 240 px by default, the seed's
intrinsics scaled by 0.5, surface samples per m^2 scaled with the pixel count) rather than the
D435's 640 x 480: the cloud is voxel-filtered to 2 mm anyway, which a 320 x 240 image at
0.55 m (1.8 mm per pixel) nearly reaches. Measured on the 2-core development machine over 20
attempts with the same seeds (all five shapes in turn, clutter 3, seeds 1000-1019; the
sampling differs with the resolution, so the bins are alike, not identical): 320 x 240 gave pose
recall 0.80 (16/20) and success 0.80 at 0.35-0.51 s wall per attempt; 640 x 480 gave 0.75
(15/20) and 0.75 at 0.85-1.08 s. Same recall, half the time, so 320 x 240; over 40 more
attempts (seeds 5000-5039) it gave 0.875 (35/40), 0.47 s wall, 6.1 s simulated motion
(5.1-7.8 s) per pick. Every failure seen was a wrong pose (ADD-S 30-130 mm), none an
unreachable grasp: the bin lies well inside the arm's reach.

Time is simulated: ``time_s`` never holds wall-clock time; the seconds a solve or a match
takes on the robot's computer are given by the caller as ``compute_s`` (from the measured skill
figures). An attempt is a pure function of the object's settings and the ``rng`` it is given:
the same seed gives the same :class:`SkillAttempt`. The wall time of the last attempt is kept
apart in ``last_wall_s`` for measurement only.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy.spatial.transform import Rotation

from agents.skills.arm import (GRIPPER_CLOSE_S, HOME_Q, JOINT_MAX_SPEED, pick_motion_time,
                               top_down_ik)
from agents.skills.bin_picking import BinPickingSkill, Workspace
from agents.skills.bin_scene import SEED_INTRINSICS, SHAPES, adds_error, make_shape, synthetic_bin_scene
from agents.skills.evopose import EvoPoseConfig, estimate_pose
from agents.skills.evopose_problem import make_intrinsics
from agents.skills.evopose_scenes import (make_model, rotation_error_deg, symmetry_rotations,
                                          synthesize_image, visible_mask)

__all__ = ["SkillAttempt", "PoseUse", "BinPickUse", "relative_pose"]


@dataclass(frozen=True)
class SkillAttempt:
    """One use of a skill: ``ok``; ``time_s`` (simulated seconds the attempt took: compute as
    given by the caller plus, for a pick, the arm's motion); ``reason`` why it failed ("" when
    ok); ``detail`` (what was measured: errors, counts, the chosen grasp; plain floats, ints,
    strings and lists)."""

    ok: bool
    time_s: float
    reason: str = ""
    detail: dict = field(default_factory=dict)


def relative_pose(robot_xy, robot_heading: float, camera_height: float, target_xyz,
                  target_yaw_pitch_roll=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """Pose of a target in a robot's camera: ``(R, t)`` with ``x_cam = R x_target + t`` (m).

    World frame: x, y on the ground, z up. The robot stands at ``robot_xy`` (m) with heading
    ``robot_heading`` (rad, counter-clockwise from +x); its camera sits ``camera_height`` (m)
    above the ground looking horizontally along the heading, in the OpenCV convention of the
    pose kind: camera z forward (the heading), x right, y down. The target's centre is at
    ``target_xyz`` (m) and its attitude is ``target_yaw_pitch_roll`` (rad), intrinsic z-y'-x''
    angles of the target's frame in the world. Example: a robot at the origin heading +x with
    its camera at height h sees a target at (5, 0, 0) at ``t = (0, h, 5)``."""
    x, y = (float(v) for v in np.asarray(robot_xy, float).reshape(2))
    th = float(robot_heading)
    c, s = np.cos(th), np.sin(th)
    # columns: the camera's x (right), y (down), z (forward) axes in the world
    R_world_cam = np.array([[s, 0.0, c], [-c, 0.0, s], [0.0, -1.0, 0.0]])
    cam = np.array([x, y, float(camera_height)])
    R_world_target = Rotation.from_euler("ZYX", np.asarray(target_yaw_pitch_roll, float)).as_matrix()
    R = R_world_cam.T @ R_world_target
    t = R_world_cam.T @ (np.asarray(target_xyz, float).reshape(3) - cam)
    return R, t


def _failed(exc: BaseException, time_s: float, detail: dict | None = None) -> SkillAttempt:
    text = str(exc) or type(exc).__name__
    return SkillAttempt(False, float(time_s), f"{type(exc).__name__}: {text}", dict(detail or {}))


# ------------------------------------------------------------------------------------ pose
class PoseUse:
    """EvoPose as a robot uses it at an inspect/dock job: one camera, one target model.

    ``model``: ``"cube"``, ``"satellite"`` or ``"bar"``; camera ``focal_px`` and ``image_size``
    (px; the principal point at the centre, as the ``pose`` kind); image defects ``noise_px``,
    ``missing_rate``, ``false_positive_rate`` (as :func:`synthesize_image`); ``config`` and
    ``budget`` for EvoPose (``None``: the library defaults); tolerances ``rot_tol_deg`` (deg)
    and ``trans_tol_rel`` (fraction of the distance); ``compute_s`` (s charged per solve);
    ``min_visible`` corners a view needs to be solved; ``max_attempts`` of the gives-up rule."""

    def __init__(self, model: str = "satellite", *, focal_px: float = 800.0,
                 image_size: tuple[int, int] = (640, 480), noise_px: float = 0.5,
                 missing_rate: float = 0.1, false_positive_rate: float = 0.0,
                 config: EvoPoseConfig | None = None, budget: int | None = None,
                 rot_tol_deg: float = 5.0, trans_tol_rel: float = 0.05, compute_s: float = 0.0,
                 min_visible: int = 4, max_attempts: int = 3) -> None:
        if noise_px < 0 or not 0 <= missing_rate <= 1 or false_positive_rate < 0:
            raise ValueError("need noise_px >= 0, 0 <= missing_rate <= 1, false_positive_rate >= 0; "
                             f"got {noise_px}, {missing_rate}, {false_positive_rate}")
        if compute_s < 0 or rot_tol_deg <= 0 or trans_tol_rel <= 0:
            raise ValueError(f"need compute_s >= 0 s and positive tolerances, got {compute_s}, "
                             f"{rot_tol_deg}, {trans_tol_rel}")
        if int(min_visible) < 3 or int(max_attempts) < 1:
            raise ValueError(f"need min_visible >= 3 and max_attempts >= 1, got {min_visible}, "
                             f"{max_attempts}")
        self.model = make_model(model)
        self.symmetries = symmetry_rotations(self.model.points)
        w, h = (int(v) for v in image_size)
        self.image_size = (w, h)
        self.K = make_intrinsics(float(focal_px), w / 2.0, h / 2.0)
        self.noise_px, self.missing_rate = float(noise_px), float(missing_rate)
        self.false_positive_rate = float(false_positive_rate)
        self.config = config or EvoPoseConfig()
        self.budget = budget
        self.rot_tol_deg, self.trans_tol_rel = float(rot_tol_deg), float(trans_tol_rel)
        self.compute_s = float(compute_s)
        self.min_visible = int(min_visible)
        self.max_attempts = int(max_attempts)
        self.last_wall_s = 0.0

    def visible(self, R_cam_target, t_cam_target) -> int:
        """How many of the model's corners the camera sees from this relative pose."""
        return int(visible_mask(self.model, R_cam_target, t_cam_target, self.K, self.image_size).sum())

    def should_retry(self, attempts_made: int, last: SkillAttempt) -> bool:
        """The gives-up rule: try again after a failed solve while fewer than ``max_attempts``
        attempts were made; never after a success or an out-of-view target."""
        return (not last.ok) and attempts_made < self.max_attempts and \
            bool(last.detail.get("retryable", True))

    def attempt(self, R_cam_target, t_cam_target, rng: np.random.Generator) -> SkillAttempt:
        """Image the target at the relative pose (camera <- target, m), solve it with EvoPose
        and score the estimate against the truth."""
        w0 = time.perf_counter()
        try:
            return self._attempt(R_cam_target, t_cam_target, rng)
        except Exception as exc:  # a skill never crashes the mission
            return _failed(exc, self.compute_s, {"retryable": True})
        finally:
            self.last_wall_s = time.perf_counter() - w0

    def _attempt(self, R_cam_target, t_cam_target, rng) -> SkillAttempt:
        R = np.asarray(R_cam_target, float).reshape(3, 3)
        t = np.asarray(t_cam_target, float).reshape(3)
        dist = float(np.linalg.norm(t))
        n_vis = self.visible(R, t)
        base = {"distance_m": dist, "n_visible": n_vis}
        if n_vis < self.min_visible:
            where = "behind the camera" if t[2] <= 0 else "outside the image or self-occluded"
            return SkillAttempt(False, 0.0, f"target out of view: {n_vis} of {len(self.model.points)} "
                                f"corners visible ({where}), need {self.min_visible}",
                                {**base, "retryable": False})
        sc = synthesize_image(self.model, R, t, self.K, rng, noise_px=self.noise_px,
                              missing_rate=self.missing_rate,
                              false_positive_rate=self.false_positive_rate, image_size=self.image_size)
        base["n_image"] = int(len(sc.image_points))
        solve_seed = int(rng.integers(2 ** 31 - 1))
        if len(sc.image_points) < 3:
            return SkillAttempt(False, 0.0, f"only {len(sc.image_points)} image points after the "
                                "image defects, need 3", {**base, "retryable": True})
        res = estimate_pose(self.model.points, sc.image_points, self.K, seed=solve_seed,
                            budget=self.budget, config=self.config)
        rot = rotation_error_deg(res.rotation, R, self.symmetries)
        tr = float(np.linalg.norm(res.translation - t))
        rel = tr / dist if dist > 0 else float("inf")
        ok = bool(rot < self.rot_tol_deg and rel < self.trans_tol_rel)
        detail = {**base, "rot_err_deg": float(rot), "trans_err_m": tr, "trans_err_rel": float(rel),
                  "confidence": float(res.confidence), "evaluations": int(res.evaluations),
                  "translation": [float(v) for v in res.translation], "retryable": True}
        reason = "" if ok else (f"pose off by {rot:.1f} deg and {100 * rel:.1f} % of the distance "
                                f"(tolerance {self.rot_tol_deg:g} deg, {100 * self.trans_tol_rel:g} %)")
        return SkillAttempt(ok, self.compute_s, reason, detail)


# -------------------------------------------------------------------------------- bin pick
_SKILL_CACHE: dict[tuple, BinPickingSkill] = {}


class BinPickUse:
    """The bin pick as a robot uses it at a pick job: render, match, check, plan, time.

    ``shapes``: the shapes the skill knows (PPF models trained once; a skill with the same
    shapes and settings is shared by every :class:`BinPickUse` in the process); ``compute_s``:
    seconds charged for the vision (capture, pre-processing, matching) per attempt;
    ``resolution``: the depth image (px; the seed's intrinsics scaled to it); ``bin_size`` (m);
    ``bin_centre`` (m, in the arm frame); ``depth_noise``: the D435 noise model; PPF settings as
    the ``binpick`` kind's ``Vision`` defaults; ``max_speed`` (rad/s per joint), ``home_q``
    (rad), ``close_s`` (s) and ``min_move_s`` (s) for the motion time; ``pose_tol`` (x the
    shape's diameter, ADD-S); ``max_attempts`` of the gives-up rule; ``seed`` of the model
    sampling."""

    def __init__(self, shapes: Sequence[str] = SHAPES, *, compute_s: float = 0.0,
                 resolution: tuple[int, int] = (320, 240), bin_size: float = 0.16,
                 bin_centre: tuple[float, float] = (0.40, 0.0), depth_noise: bool = True,
                 sampling_step: float = 0.05, distance_step: float = 0.05, angle_bins: int = 30,
                 model_points: int = 1500, max_speed=JOINT_MAX_SPEED, home_q=HOME_Q,
                 close_s: float = GRIPPER_CLOSE_S, min_move_s: float = 0.25,
                 pose_tol: float = 0.1, max_attempts: int = 3, seed: int = 0) -> None:
        self.shapes = tuple(shapes)
        if not self.shapes:
            raise ValueError("a bin-pick skill needs at least one shape")
        for s in self.shapes:
            make_shape(s)  # raises on an unknown name
        if compute_s < 0 or pose_tol <= 0 or int(max_attempts) < 1:
            raise ValueError(f"need compute_s >= 0, pose_tol > 0 and max_attempts >= 1, got "
                             f"{compute_s}, {pose_tol}, {max_attempts}")
        w, h = (int(v) for v in resolution)
        self.resolution = (w, h)
        K = SEED_INTRINSICS.copy()
        K[0] *= w / 640.0
        K[1] *= h / 480.0
        self.K = K
        self.bin_size = float(bin_size)
        self.bin_centre = np.array([float(bin_centre[0]), float(bin_centre[1])])
        self.depth_noise = bool(depth_noise)
        self.compute_s = float(compute_s)
        self.max_speed, self.home_q = max_speed, np.asarray(home_q, float)
        self.close_s, self.min_move_s = float(close_s), float(min_move_s)
        self.pose_tol = float(pose_tol)
        self.max_attempts = int(max_attempts)
        self.last_wall_s = 0.0
        # the scene's camera pose does not depend on the objects: render an empty bin once
        cam_to_world = synthetic_bin_scene([], np.random.default_rng(0), bin_size=self.bin_size,
                                           width=w, height=h, K=K, noise=False,
                                           flying_pixels=False, dropout=0.0).cam_to_world
        world_to_robot = np.eye(4)
        world_to_robot[:2, 3] = self.bin_centre
        self.cam_to_robot = world_to_robot @ cam_to_world
        half = self.bin_size / 2
        ws = Workspace((self.bin_centre[0] - half, self.bin_centre[0] + half),
                       (self.bin_centre[1] - half, self.bin_centre[1] + half), 0.0)
        key = (tuple(sorted(self.shapes)), float(sampling_step), float(distance_step),
               int(angle_bins), int(model_points), int(seed), K.tobytes(),
               self.cam_to_robot.tobytes(), ws)
        if key not in _SKILL_CACHE:
            _SKILL_CACHE[key] = BinPickingSkill(
                sorted(self.shapes), K, self.cam_to_robot, ws, sampling_step=sampling_step,
                distance_step=distance_step, angle_bins=angle_bins, model_points=model_points,
                seed=seed)
        self.skill = _SKILL_CACHE[key]

    def should_retry(self, attempts_made: int, last: SkillAttempt) -> bool:
        """The gives-up rule: retry a failed pick (the next attempt sees a fresh bin) while
        fewer than ``max_attempts`` attempts were made."""
        return (not last.ok) and attempts_made < self.max_attempts

    def attempt(self, rng: np.random.Generator, shape: str, others=3) -> SkillAttempt:
        """One pick of ``shape`` from a bin that also holds ``others``: a list of clutter shape
        names, or a number of clutter objects drawn from the skill's shapes with ``rng``."""
        w0 = time.perf_counter()
        try:
            return self._attempt(rng, shape, others)
        except Exception as exc:  # a skill never crashes the mission
            return _failed(exc, self.compute_s)
        finally:
            self.last_wall_s = time.perf_counter() - w0

    def _attempt(self, rng, shape, others) -> SkillAttempt:
        if shape not in self.skill.matchers:
            raise ValueError(f"the skill has no model of {shape!r}; it knows {', '.join(self.shapes)}")
        if isinstance(others, (int, np.integer)):
            if others < 0:
                raise ValueError(f"others must be >= 0 clutter objects, got {others}")
            clutter = [self.shapes[int(i)] for i in rng.integers(len(self.shapes), size=int(others))]
        else:
            clutter = [str(s) for s in others]
        names = [shape] + clutter
        w, h = self.resolution
        sc = synthetic_bin_scene(names, rng, bin_size=self.bin_size, width=w, height=h, K=self.K,
                                 noise=self.depth_noise, flying_pixels=self.depth_noise,
                                 dropout=0.01 if self.depth_noise else 0.0,
                                 samples_per_m2=4.0e6 * (w * h) / (640 * 480))
        detail: dict = {"shape": shape, "clutter": clutter,
                        "target_visibility": float(sc.visibility[0])}
        pts, nrm = self.skill.preprocess(sc.depth)
        detail["points"] = int(len(pts))
        poses = self.skill.locate(pts, nrm, shape) if len(pts) >= 20 else []
        if not poses:
            return SkillAttempt(False, self.compute_s, "no pose found", detail)
        T = poses[0][0]
        model = self.skill.models[shape][0]
        err = min(adds_error(T, g, model) for g, n in zip(sc.poses_cam, names) if n == shape)
        diameter = make_shape(shape).diameter
        pose_ok = bool(err < self.pose_tol * diameter)
        detail.update(adds_mm=float(err * 1000), pose_ok=pose_ok, score=float(poses[0][1]))
        cands = self.skill.grasp_candidates(shape, T, pts)
        if not cands:
            return SkillAttempt(False, self.compute_s, "object wider than the gripper opening", detail)
        plan, why = None, ""
        for k, (pos, yaw) in enumerate(cands):
            for yy in (float(yaw), float(yaw) + np.pi):  # a two-finger grasp either way round
                iks = [top_down_ik(np.asarray(pos, float) + [0.0, 0.0, dz], yy)
                       for dz in (0.10, 0.0, 0.12)]
                bad = next((r for r in iks if not r.reachable), None)
                if bad is not None:
                    why = why or bad.reason
                    continue
                motion = pick_motion_time(*(r.q for r in iks), self.home_q, max_speed=self.max_speed,
                                          close_s=self.close_s, min_duration=self.min_move_s)
                if plan is None or motion["total"] < plan[3]["total"]:
                    plan = (k, pos, yy, motion)
            if plan is not None:
                break
        if plan is None:
            return SkillAttempt(False, self.compute_s,
                                f"all {len(cands)} grasp candidates unreachable; first: {why}", detail)
        k, pos, yaw, motion = plan
        detail.update(grasp={"candidate": int(k), "position": [float(v) for v in pos],
                             "yaw": float(np.arctan2(np.sin(yaw), np.cos(yaw)))}, motion_s=motion["total"])
        time_s = self.compute_s + motion["total"]
        if not pose_ok:
            return SkillAttempt(False, time_s, f"pose off by {err * 1000:.1f} mm ADD-S (tolerance "
                                f"{self.pose_tol * diameter * 1000:.1f} mm): the grasp misses", detail)
        return SkillAttempt(True, time_s, "", detail)
