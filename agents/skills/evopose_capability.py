"""The pose skill as a capability: its measured success rate and time per frame.

A robot that carries EvoPose can advertise what it measured on synthetic scenes, so a task
that needs pose estimation (inspection) can be priced or refused for it.
``agents`` keeps capabilities as plain values; the negotiation side reads them.

Choices: the measurement is a batch of static solves on random poses of a model under given
image defects (:func:`measure_pose_capability`); a solve succeeds when the rotation error is
below 5 degrees and the translation error below 5 % of the distance. A task needing pose
costs ``1 / success_rate`` attempts per success (:meth:`PoseCapability.expected_attempts`);
a robot whose success rate is below what the task requires is refused
(:meth:`PoseCapability.can_serve`). A robot without the skill is :data:`NO_POSE`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

__all__ = ["NO_POSE", "PoseCapability", "measure_pose_capability"]

SKILL = "pose_estimation"


@dataclass(frozen=True)
class PoseCapability:
    """Measured pose skill: ``success_rate`` in [0, 1] over ``trials`` solves, mean
    ``wall_s_per_frame`` (s, wall clock) and ``evaluations_per_frame`` (fitness evaluations)."""

    success_rate: float
    wall_s_per_frame: float
    evaluations_per_frame: float
    trials: int
    skill: str = SKILL

    def __post_init__(self) -> None:
        if not 0.0 <= self.success_rate <= 1.0:
            raise ValueError(f"success_rate must be in [0, 1], got {self.success_rate}")
        if self.wall_s_per_frame < 0 or self.evaluations_per_frame < 0 or self.trials < 0:
            raise ValueError("wall_s_per_frame, evaluations_per_frame and trials must be >= 0")

    def expected_attempts(self) -> float:
        """Attempts per successful estimate (``inf`` when it never succeeds)."""
        return 1.0 / self.success_rate if self.success_rate > 0 else float("inf")

    def expected_time_s(self, frames: int) -> float:
        """Expected wall time (s) to obtain ``frames`` successful estimates."""
        return frames * self.wall_s_per_frame * self.expected_attempts()

    def can_serve(self, min_success_rate: float) -> bool:
        """Whether a task needing at least ``min_success_rate`` may be given to this robot."""
        if not 0.0 <= min_success_rate <= 1.0:
            raise ValueError(f"min_success_rate must be in [0, 1], got {min_success_rate}")
        return self.trials > 0 and self.success_rate >= min_success_rate


#: The capability of a robot that does not carry the pose skill.
NO_POSE = PoseCapability(0.0, 0.0, 0.0, 0, skill="none")


def measure_pose_capability(model: str = "cube", *, trials: int = 10, seed: int = 0, noise_px: float = 0.5,
                            missing_rate: float = 0.0, false_positive_rate: float = 0.0,
                            budget: int | None = None, focal_px: float = 800.0,
                            distance: tuple[float, float] = (3.0, 6.0)) -> PoseCapability:
    """Run ``trials`` EvoPose solves on random poses of ``model`` and return what was measured.

    ``distance`` is the depth range in model sizes; the camera is 640 x 480 px.
    """
    from agents.skills.evopose import EvoPoseConfig, estimate_pose
    from agents.skills.evopose_problem import MIN_IMAGE_POINTS, make_intrinsics
    from agents.skills.evopose_scenes import (make_model, random_pose, rotation_error_deg,
                                              symmetry_rotations, synthesize_image)

    if int(trials) < 1:
        raise ValueError(f"trials must be >= 1, got {trials}")
    rng = np.random.default_rng(seed)
    m = make_model(model)
    syms = symmetry_rotations(m.points)
    K = make_intrinsics(focal_px, 320.0, 240.0)
    cfg = EvoPoseConfig() if budget is None else EvoPoseConfig(budget=budget)
    ok, walls, evals = 0, [], []
    for _ in range(int(trials)):
        R, t = random_pose(rng, K, (distance[0] * m.size, distance[1] * m.size))
        sc = synthesize_image(m, R, t, K, rng, noise_px=noise_px, missing_rate=missing_rate,
                              false_positive_rate=false_positive_rate)
        if len(sc.image_points) < MIN_IMAGE_POINTS:  # no pose to find
            walls.append(0.0)
            evals.append(0)
            continue
        t0 = time.perf_counter()
        res = estimate_pose(m.points, sc.image_points, K, seed=int(rng.integers(2**31 - 1)), config=cfg)
        walls.append(time.perf_counter() - t0)
        evals.append(res.evaluations)
        re = rotation_error_deg(res.rotation, R, syms)
        ok += bool(re < 5.0 and np.linalg.norm(res.translation - t) < 0.05 * np.linalg.norm(t))
    return PoseCapability(ok / int(trials), float(np.mean(walls)), float(np.mean(evals)), int(trials))
