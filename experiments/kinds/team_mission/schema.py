"""The ``team_mission`` config: the world, the jobs, the team, the skills' settings, the methods."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator, model_validator

from experiments import robot_schema
from experiments.registry import ExperimentConfig, StrictModel
from experiments.robot_schema import distinct_names
from experiments.schema_types import Point2

METHODS = ("negotiation", "auction", "cbba", "centralized", "skills_ignored")
KIND_ORDER = ("survey", "inspect", "pick", "carry")
DATA = Path(__file__).resolve().parents[2] / "data"
TARGET_MODELS = ("cube", "satellite", "bar")


def _check_box(v):
    if len(v) != 4 or not all(math.isfinite(c) for c in v) or not (v[0] < v[2] and v[1] < v[3]):
        raise ValueError(f"must be [x0, y0, x1, y1] in m with x0 < x1 and y0 < y1, got {v}")
    return v


class JobConfig(StrictModel):
    name: str = Field(..., min_length=1, description="unique job name")
    kind: Literal["survey", "inspect", "pick", "carry"] = Field(..., description="what the job is")
    at: Point2 = Field(..., description="[x, y] of the job (pick-up point of a carry; an inspect's target), m")
    to: Point2 | None = Field(None, description="carry only: [x, y] drop point, m")
    area_m2: float = Field(0.0, ge=0, description="survey only: area to sweep (a square centred on `at`), m^2")
    region: list[float] | None = Field(None, description="survey only: [x0, y0, x1, y1] instead of the square, m")
    uses: int = Field(1, ge=1, le=1000, description="skill uses (inspect: pose estimates; pick: objects) or objects carried")
    mass: float = Field(1.0, ge=0, description="carry only: mass of one object, kg")
    terrain: Literal["flat", "rough"] | None = Field(
        None, description="terrain the job lies on (default: from the world's rough regions; must agree with them)")
    value: float = Field(1000.0, gt=0, description="reward of the job, value units")
    skill: str | None = Field(None, description="skill the job uses instead of its kind's (a registered name)")
    after: list[str] = Field(default_factory=list, description="jobs that must be done first")
    target: Literal["cube", "satellite", "bar"] = Field(
        "satellite", description="inspect only: the target's model (its pose is estimated by EvoPose)")
    shapes: list[str] | None = Field(
        None, description="pick only: the shape of each object in the bin (default: the seed's five in turn)")

    @field_validator("region")
    @classmethod
    def _region(cls, v):
        return v if v is None else _check_box(v)

    @field_validator("skill")
    @classmethod
    def _skill(cls, v):
        if v is not None:
            from agents.skill_registry import skill_spec
            skill_spec(v)
        return v

    @model_validator(mode="after")
    def _kind_keys(self):
        if self.kind == "carry" and self.to is None:
            raise ValueError(f"job {self.name!r}: a carry needs `to`")
        if self.kind == "survey" and not (self.area_m2 > 0 or self.region is not None):
            raise ValueError(f"job {self.name!r}: a survey needs area_m2 > 0 or a region")
        if self.kind == "survey" and self.region is not None:
            x0, y0, x1, y1 = self.region
            self.area_m2 = (x1 - x0) * (y1 - y0)
        if self.shapes is not None:
            from agents.skills.bin_scene import SHAPES
            bad = [s for s in self.shapes if s not in SHAPES]
            if self.kind != "pick" or bad or len(self.shapes) != self.uses:
                raise ValueError(f"job {self.name!r}: shapes is for pick jobs, one per object ({self.uses}), "
                                 f"from {list(SHAPES)}; got {self.shapes}")
        return self


def _genome_path(p: str) -> Path:
    q = Path(p)
    if q.is_file() or q.is_absolute() or len(q.parts) > 1:
        return q
    return DATA / q


class EvolvedConfig(StrictModel):
    run: str | None = Field(None, description="a locomotion or ecosystem run directory")
    individual: str = Field("best", description="individual id in that run ('best', a method, an id, a hash)")
    genome: str | None = Field(None, description="a genome JSON file (bare names are looked up in experiments/data/)")
    seconds: float = Field(3.0, gt=0.5, le=60, description="rollout that measures the gait, s")

    @model_validator(mode="after")
    def _one(self):
        if (self.run is None) == (self.genome is None):
            raise ValueError("evolved needs exactly one of `run` (with `individual`) or `genome`")
        if self.run is not None:
            from experiments.evolved import load_genome
            load_genome(self.run, self.individual)        # clear error now: missing run or individual
        elif not _genome_path(self.genome).is_file():
            raise ValueError(f"genome file {self.genome!r} does not exist (bare names are looked up in "
                             f"{str(DATA)})")
        return self


class TeamRobot(robot_schema.RobotConfig):
    """A team member: the shared robot fields (``speed`` measured for an evolved robot,
    ``payload`` 10 kg by default, ``skills`` registered names) plus its locomotion, sensors,
    skills' figures and price; :func:`experiments.kinds.team_mission.run.build_team` makes it an
    :class:`agents.Robot` record."""

    speed: float | None = Field(None, gt=0, description="m/s (measured for an evolved robot)")
    energy_per_m: float | None = Field(None, gt=0, description="J/m (measured for an evolved robot)")
    rough_speed: float | None = Field(
        None, gt=0, description="m/s on rough terrain, if it can cross it (measured for an evolved robot)")
    terrain: list[Literal["flat", "rough"]] | None = Field(
        None, description="terrain it can cross (default flat; an evolved walker flat and rough)")
    radius: float = Field(0.35, gt=0, le=2, description="body radius in the task world, m")
    sensor_range: float = Field(4.0, gt=0, description="range sensors' reach, m")
    footprint: float = Field(1.0, ge=0, description="footprint sensor swath, m (0 = none)")
    payload: float = Field(10.0, ge=0, description="heaviest object it can carry, kg")
    skills: list[str] = Field(default_factory=list, description="registered skill names (figures are measured)")
    skill_figures: dict[str, str | dict[str, str]] = Field(
        default_factory=dict, description="skill -> measured variant name, or {run = DIR} / {file, variant}")
    cost_per_s: float = Field(1.0, gt=0, description="price of its time, value units per s")
    evolved: EvolvedConfig | None = Field(None, description="take locomotion from an evolved genome")

    @field_validator("skills")
    @classmethod
    def _skills(cls, v):
        from agents.skill_registry import skill_spec
        for s in v:
            skill_spec(s)
        return v

    @model_validator(mode="after")
    def _figures(self):
        from agents.skill_registry import resolve_figure
        for s, src in self.skill_figures.items():
            if s not in self.skills:
                raise ValueError(f"robot {self.name!r}: skill_figures names {s!r}, not in its skills {self.skills}")
            resolve_figure(s, src)                         # clear error now: unknown variant or run dir
        return self

    @model_validator(mode="after")
    def _locomotion(self):
        if self.evolved is None and (self.speed is None or self.energy_per_m is None):
            raise ValueError(f"robot {self.name!r} needs speed and energy_per_m (or `evolved`)")
        if self.evolved is not None and (self.speed is not None or self.energy_per_m is not None
                                         or self.rough_speed is not None):
            raise ValueError(f"robot {self.name!r}: an evolved robot's speeds and energy_per_m are measured, "
                             "not given")
        if self.rough_speed is not None and "rough" not in (self.terrain or ()):
            raise ValueError(f"robot {self.name!r}: rough_speed is given but its terrain {self.terrain} "
                             "does not include 'rough'")
        return self


class WorldConfig(StrictModel):
    width: float = Field(24.0, gt=2, le=500, description="map width, m")
    height: float = Field(16.0, gt=2, le=500, description="map height, m")
    rough: list[list[float]] = Field(default_factory=lambda: [[17.0, 6.0, 21.0, 10.0]],
                                     description="rough-terrain boxes [x0, y0, x1, y1], m")
    obstacles: list[list[float]] = Field(default_factory=list, description="obstacle boxes [x0, y0, x1, y1], m")
    cell: float = Field(0.5, gt=0.05, le=2, description="coverage and planning grid cell, m")

    @field_validator("rough", "obstacles")
    @classmethod
    def _boxes(cls, v):
        return [_check_box(b) for b in v]


class PoseSkillConfig(StrictModel):
    noise_px: float = Field(0.5, ge=0, le=20, description="image point noise, px")
    missing_rate: float = Field(0.1, ge=0, lt=1, description="share of model points not detected")
    false_positive_rate: float = Field(0.0, ge=0, le=2, description="spurious points, per true point")
    camera_height: float = Field(0.6, gt=0, le=5, description="camera (and target centre) height, m")
    view_factor: float = Field(1.6, gt=0.5, le=10, description="stand-off from the target, x its model's size")


class BinPickSkillConfig(StrictModel):
    depth_noise: bool = Field(True, description="stereo depth noise in the rendered bin")


class TeamMissionConfig(ExperimentConfig):
    kind: Literal["team_mission"] = "team_mission"
    world: WorldConfig = Field(default_factory=WorldConfig, description="the task world's map")
    jobs: list[JobConfig] = Field(default_factory=lambda: default_jobs(), description="the mission's jobs")
    robots: list[TeamRobot] = Field(default_factory=lambda: default_robots(), description="the team")
    phases: list[list[str]] | None = Field(
        None, description="job names per negotiation phase (default: by kind, survey/inspect/pick/carry)")
    methods: list[Literal["negotiation", "auction", "cbba", "centralized", "skills_ignored"]] = Field(
        default_factory=lambda: list(METHODS), description="allocation methods, each executed in the world")
    max_attempts: int = Field(
        30, ge=1, le=10_000, description="cap on the failed attempts in a row before a robot gives a skill use up "
                                         "(its own rule: (1 - success rate)^n <= 0.1 %)")
    max_recoveries: int = Field(3, ge=0, le=20, description="re-allocation rounds for failed jobs")
    max_rounds: int = Field(200, ge=1, le=100_000, description="offers per phase negotiation (CBBA: consensus rounds)")
    max_time_s: float = Field(1800.0, gt=0, le=86_400, description="mission time limit (and the negotiation's horizon), s")
    dt: float = Field(0.1, gt=0, le=1, description="world step, s")
    cbba_lambda: float = Field(0.95, gt=0, le=1, description="CBBA discount per tau")
    cbba_tau_s: float = Field(60.0, gt=0, description="CBBA discount time scale, s")
    pose: PoseSkillConfig = Field(default_factory=PoseSkillConfig, description="what the inspecting camera sees")
    binpick: BinPickSkillConfig = Field(default_factory=BinPickSkillConfig, description="the bins' depth images")
    random_layout: bool = Field(
        False, description="draw every job's site (and a carry's drop point) anew from each seed; shared sites stay shared")
    gif: bool = Field(False, description="save an animated GIF of the negotiation's run in plots/")
    gif_every_s: float = Field(2.0, gt=0, description="simulated seconds between GIF frames")

    @model_validator(mode="after")
    def _names(self):
        jn = [j.name for j in self.jobs]
        distinct_names("job", jn)
        distinct_names("robot", [r.name for r in self.robots])
        if not self.jobs or not self.robots:
            raise ValueError("a team mission needs at least one job and one robot")
        for j in self.jobs:
            bad = [a for a in j.after if a not in jn]
            if bad:
                raise ValueError(f"job {j.name!r}: `after` names unknown job(s) {bad}; jobs: {jn}")
        phases = self.phase_list()
        seen = [n for p in phases for n in p]
        if sorted(seen) != sorted(jn):
            raise ValueError(f"phases must list every job exactly once; jobs: {jn}, phases: {phases}")
        rank = {n: k for k, p in enumerate(phases) for n in p}
        for j in self.jobs:
            late = [a for a in j.after if rank[a] >= rank[j.name]]
            if late:
                raise ValueError(f"job {j.name!r} comes after {late}, which must be in an earlier phase")
        if "negotiation" not in self.methods:
            raise ValueError("methods must include 'negotiation'")
        W, H = self.world.width, self.world.height
        for name, p in [(j.name, j.at) for j in self.jobs] + [(j.name, j.to) for j in self.jobs if j.to]:
            if not (0 < p[0] < W and 0 < p[1] < H):
                raise ValueError(f"job {name!r}: {p} lies outside the {W:g} x {H:g} m world")
        for r in self.robots:
            r.check_inside(W, H, "world")
        for j in self.jobs:
            derived = self.job_terrain(j.at, j.to, self.survey_box(j, j.at) if j.kind == "survey" else None)
            if j.terrain is not None and j.terrain != derived:
                raise ValueError(f"job {j.name!r} says terrain {j.terrain!r} but {j.at}" + (f" -> {j.to}" if j.to else "")
                                 + f" lies on {derived!r} ground of the world (rough boxes: {self.world.rough})")
        return self

    def terrain_at(self, xy) -> str:
        """'rough' when ``xy`` (m) lies in a rough box of the world, else 'flat'."""
        return "rough" if any(b[0] <= xy[0] <= b[2] and b[1] <= xy[1] <= b[3] for b in self.world.rough) else "flat"

    def job_terrain(self, at, to=None, box=None) -> str:
        """'rough' when a job's site or its drop point lies on rough ground, or a survey's box
        overlaps rough ground, else 'flat'."""
        if box is not None and any(b[0] < box[2] and box[0] < b[2] and b[1] < box[3] and box[1] < b[3]
                                   for b in self.world.rough):
            return "rough"
        return "rough" if "rough" in (self.terrain_at(at), self.terrain_at(to) if to else "flat") else "flat"

    @staticmethod
    def survey_box(job: "JobConfig", at) -> list[float]:
        """A survey's area as [x0, y0, x1, y1] (m): its region, else the square of area_m2 at ``at``."""
        if job.region is not None and list(at) == list(job.at):
            return list(job.region)
        h = math.sqrt(job.area_m2) / 2.0
        return [at[0] - h, at[1] - h, at[0] + h, at[1] + h]

    def phase_list(self) -> list[list[str]]:
        if self.phases is not None:
            return [list(p) for p in self.phases if p]
        return [[j.name for j in self.jobs if j.kind == k] for k in KIND_ORDER
                if any(j.kind == k for j in self.jobs)]


D = [2.0, 8.0]


def default_jobs() -> list[JobConfig]:
    j = [dict(name="survey_A", kind="survey", at=[10.0, 8.0], area_m2=48.0),
         dict(name="survey_B", kind="survey", at=[19.0, 8.0], area_m2=9.0),
         dict(name="inspect_1", kind="inspect", at=[8.0, 13.0], uses=3, target="satellite", after=["survey_A"]),
         dict(name="inspect_2", kind="inspect", at=[13.0, 3.0], uses=3, target="cube", after=["survey_A"]),
         dict(name="pick_bin1", kind="pick", at=[9.0, 5.0], uses=3, after=["survey_A"]),
         dict(name="pick_bin2", kind="pick", at=[12.0, 11.0], uses=3, after=["survey_A"]),
         dict(name="carry_bin1", kind="carry", at=[9.0, 5.0], to=D, uses=3, mass=2.0, after=["pick_bin1"]),
         dict(name="carry_bin2", kind="carry", at=[12.0, 11.0], to=D, uses=3, mass=2.0, after=["pick_bin2"]),
         dict(name="carry_B", kind="carry", at=[19.5, 9.0], to=[15.0, 8.0], uses=1, mass=0.5, after=["survey_B"])]
    return [JobConfig(**x) for x in j]


def default_robots() -> list[TeamRobot]:
    r = [dict(name="wheel_a", position=[2.0, 6.0], speed=1.0, energy_per_m=25.0, footprint=1.5, payload=10.0,
              skills=["pose_estimation"]),
         dict(name="wheel_b", position=[2.0, 10.0], speed=1.0, energy_per_m=25.0, footprint=1.5, payload=10.0,
              skills=["bin_picking"], skill_figures={"bin_picking": "coarse"}, terrain=["flat", "rough"],
              rough_speed=0.25),
         dict(name="arm", position=[8.0, 8.0], speed=0.3, energy_per_m=60.0, footprint=0.0, payload=3.0,
              skills=["bin_picking"]),
         dict(name="walker", position=[15.0, 8.0], footprint=0.6, payload=1.0, sensor_range=2.0, radius=0.25,
              evolved=dict(genome="team_mission_walker.json"))]
    return [TeamRobot(**x) for x in r]
