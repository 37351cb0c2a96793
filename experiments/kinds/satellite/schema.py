"""The ``satellite`` kind's config schema: ``[orbit]``, ``[target]``, ``[chaser]``,
``[mission]`` and ``[camera]`` tables and the pose methods compared (units as in
:mod:`agents.skills.satellite_approach`, whose parameter dataclasses :mod:`.run` fills
from these)."""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from experiments.registry import ExperimentConfig, StrictModel
from experiments.schema_types import CameraConfig, Vec3

__all__ = ["Orbit", "Target", "Chaser", "Mission", "ChaserCamera", "SatelliteConfig"]


class Orbit(StrictModel):
    altitude_m: float = Field(500e3, gt=100e3, lt=50_000e3, description="circular orbit altitude, m")


class Target(StrictModel):
    inertia: Vec3 = Field(default_factory=lambda: [900.0, 600.0, 1000.0],
                          description="principal moments, kg m^2")
    spin_deg_s: float = Field(1.0, ge=0, le=30, description="initial tumble rate, deg/s")

    @field_validator("inertia")
    @classmethod
    def _positive_moments(cls, v):
        if any(x <= 0 for x in v):
            raise ValueError(f"inertia moments must be > 0, got {v}")
        return v


class Chaser(StrictModel):
    start: Vec3 = Field(default_factory=lambda: [0.0, -60.0, 0.0],
                        description="initial position relative to the target in LVLH, m")
    start_velocity: Vec3 = Field(default_factory=lambda: [0.0, 0.05, 0.0], description="m/s")
    max_accel: float = Field(0.05, gt=0, description="thrust acceleration limit, m/s^2")
    slew_rate_deg_s: float = Field(3.0, gt=0, le=180, description="attitude slew-rate limit of the docking axis, deg/s")
    bandwidth: float = Field(0.03, gt=0, le=1, description="guidance PD natural frequency, rad/s")
    dock_bandwidth: float = Field(0.1, gt=0, le=1, description="PD natural frequency while turning with the "
                                                                "target (attitude guidance: alignment and final approach), rad/s")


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


class ChaserCamera(CameraConfig):
    """The chaser's two cameras (far and near range), their noise and the lighting."""

    focal_px: float = Field(800.0, gt=0, description="far-range camera focal length, px")
    near_focal_px: float = Field(300.0, gt=0, description="near-range (wide-angle) camera focal length, px")
    near_range_m: float = Field(12.0, ge=0, description="estimated range below which the near camera images "
                                                        "the target (0: never)")
    noise_px: float = Field(0.5, ge=0)
    shadow_drop: float = Field(0.5, ge=0, le=1, description="probability a shadowed corner is lost")
    glints: float = Field(0.5, ge=0, description="mean reflections (false points) per frame")
    sun: Vec3 = Field(default_factory=lambda: [1.0, 0.4, 0.3], description="Sun direction, LVLH")

    @field_validator("sun")
    @classmethod
    def _sun(cls, v):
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
    camera: ChaserCamera = Field(default_factory=ChaserCamera)

    @model_validator(mode="after")
    def _budgets(self):
        if self.budget < 2 * self.pop_size + 1 or self.frame_budget < 2 * self.pop_size:
            raise ValueError(f"budget must be >= 2 * pop_size + 1 = {2 * self.pop_size + 1} and "
                             f"frame_budget >= 2 * pop_size = {2 * self.pop_size}")
        return self
