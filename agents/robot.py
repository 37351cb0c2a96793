"""A robot's private capabilities, as a plain validated value.

A :class:`Robot` is what one negotiator knows about *itself* and never sends to others
(slides, "EAs as negotiators": "one agent does not need to know information about the private
characteristics of the team-mates"). Units: metres, seconds, joules, watts, kilograms.

**The one negotiation-side record.** :func:`agents.utility.evaluate_part`,
:class:`agents.Negotiator`, the planner and every allocation method price parts from a
``Robot`` and nothing else, and a team described by measured capabilities *is* a list of
``Robot`` values: :func:`agents.capabilities.robot_from_capabilities` (and its config-table
form ``capabilities_from_config``) builds one from locomotion, sensing, payload and measured
skill figures, :func:`agents.capabilities.skill_blind` gives the robot a skill-blind allocator
would assume, :func:`agents.capabilities.capabilities_record` writes it for reports. The
``negotiate`` kind's ``[[robots]]`` tables build it directly
(``experiments.kinds.negotiate.schema.NegotiateRobot.build``). Bodies are not records of this
kind: :class:`envs.task_world.RobotSpec` is a pymunk body (mass, radius, rays, power model) whose
record at its current position and battery is :meth:`~envs.task_world.RobotSpec.to_robot`,
and ``modules.Robot`` is a pybullet body. Arguments are checked with :mod:`common.checks`.

Choices where the seed and issue are silent:

- ``power`` (W) is the robot's mean power draw while working or moving, so the energy of a
  sub-task is ``power * time``; it turns ``battery`` (J) into an endurance limit.
- ``cost_per_s`` (value units per second) is an optional operating cost, so that utility =
  discounted reward - ``cost_per_s`` * time (:mod:`agents.utility`). It defaults to 0: time is
  priced by the decline of the task's value over its public horizon, and a positive cost
  prices out every robot whose coverage rate times the value per m² is below it.
  Robots of one team share value units.
- Missing ``battery`` / ``payload`` mean "no limit" (``inf``).
- Skills are free-form lower-case names (e.g. ``"fly"`` lets a robot reach relay points above
  the ground; ``"camera"``); a task part that needs a skill the robot lacks is unacceptable.
- Measured skills: ``figures`` holds a :class:`agents.skill_registry.SkillFigure`
  (success rate, time per use) per measured skill; their names join ``skills``. A part that
  uses a skill ``n`` times costs ``n * time_per_use / success_rate`` extra seconds (expected
  retries). A skill named in ``skills`` without a figure is free and certain (as before).
  ``has_footprint = False`` marks a robot without a footprint sensor (a picking arm): parts
  with area to sweep are unacceptable to it. Terrain is a skill name ``"terrain:<kind>"``
  (:func:`terrain_skill`; :attr:`Robot.terrain` reads the kinds back).
  Build a team's robots with :func:`agents.capabilities.robot_from_capabilities` rather than
  by hand: it turns measured energy per metre into ``power`` and the terrain into skills.
- Descriptive fields, kept for reports and simulated bodies and never priced:
  ``sensor_range`` (reach of the range sensors, m), ``rough_energy_per_m`` (measured energy
  per metre on rough ground, J/m; the negotiation prices energy as ``power * time``) and
  ``origin`` (where the record came from, e.g. an evolved genome's run, as (key, value)
  pairs).
- ``payload`` 0 means it carries nothing (a part with any load is refused).
- Coverage lanes: ``turn_rate`` (rad/s, top yaw rate) and ``lane_overlap`` (the
  fraction of the swath a lane keeps: lanes at most ``lane_overlap · sensor_width`` m apart,
  in (0, 1]) say how the robot's executor drives boustrophedon lanes, so that a part that
  states its extent across the lanes (``PartStats.lane_extent_m``) is priced with its lane
  count, the links between lanes and the turns (:mod:`agents.utility`). The defaults (``inf``:
  turns cost nothing; 1.0) give the plain swath model.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import numpy as np

from agents.skill_registry import SkillFigure
from common.checks import nonempty_text, number, point2, positive

__all__ = ["Robot", "TERRAINS", "terrain_skill"]

#: terrain kinds a task element may lie on
TERRAINS = ("flat", "rough")


def terrain_skill(kind: str) -> str:
    """The skill name that stands for crossing terrain ``kind`` (``"terrain:rough"``)."""
    if kind not in TERRAINS:
        raise ValueError(f"unknown terrain {kind!r}; allowed: {', '.join(TERRAINS)}")
    return f"terrain:{kind}"


@dataclass(frozen=True)
class Robot:
    """Private capabilities of one robot.

    name: unique id; position: (x, y) start point in m; speed: m/s; sensor_width: width of the
    swath its sensor covers while moving, m (coverage rate = speed * sensor_width, m^2/s);
    battery: usable energy, J; power: mean draw, W; payload: heaviest load it can carry, kg;
    skills: names of skills it has; cost_per_s: operating cost, value units per s (default 0);
    figures: measured figures of its skills (see module docstring); has_footprint: whether it
    carries a footprint sensor (parts that sweep an area need one); turn_rate: top yaw rate,
    rad/s (default inf: turning costs no time); lane_overlap: lane spacing as a fraction of
    sensor_width, in (0, 1] (default 1.0: lanes a full swath apart); rough_speed: speed on
    rough terrain, m/s (default None: the same as ``speed``; whether it may go there at all is
    the skill ``"terrain:rough"``); sensor_range (m), rough_energy_per_m (J/m) and origin:
    descriptive, never priced (see module docstring).
    """

    name: str
    position: tuple[float, float]
    speed: float
    sensor_width: float = 1.0
    battery: float = math.inf
    power: float = 100.0
    payload: float = math.inf
    skills: frozenset[str] = field(default_factory=frozenset)
    cost_per_s: float = 0.0
    figures: tuple[SkillFigure, ...] = ()
    has_footprint: bool = True
    turn_rate: float = math.inf
    lane_overlap: float = 1.0
    rough_speed: float | None = None
    sensor_range: float = 4.0
    rough_energy_per_m: float | None = None
    origin: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        nonempty_text("robot name", self.name)
        who = f"robot {self.name!r}"
        object.__setattr__(self, "position", point2(f"{who} position", self.position))
        for f, inf in (("speed", False), ("sensor_width", False), ("battery", True), ("power", False),
                       ("sensor_range", False)):
            object.__setattr__(self, f, positive(f"{who} {f}", getattr(self, f), inf=inf))
        object.__setattr__(self, "payload", positive(f"{who} payload", self.payload, zero=True, inf=True))
        object.__setattr__(self, "cost_per_s", positive(f"{who} cost_per_s", self.cost_per_s, zero=True))
        skills = self.skills
        if isinstance(skills, str) or not all(isinstance(s, str) for s in skills):
            raise TypeError(f"robot {self.name!r}: skills must be a list of names, got {skills!r}")
        figs = tuple(self.figures.values()) if isinstance(self.figures, dict) else tuple(self.figures)
        if not all(isinstance(f, SkillFigure) for f in figs):
            raise TypeError(f"robot {self.name!r}: figures must be SkillFigure values, got {self.figures!r}")
        names = [f.name for f in figs]
        if len(set(names)) != len(names):
            raise ValueError(f"robot {self.name!r}: one figure per skill, got {names}")
        object.__setattr__(self, "figures", figs)
        object.__setattr__(self, "skills", frozenset(s.lower() for s in skills) | frozenset(names))
        if not isinstance(self.has_footprint, (bool, np.bool_)):
            raise TypeError(f"robot {self.name!r}: has_footprint must be true or false, got {self.has_footprint!r}")
        object.__setattr__(self, "has_footprint", bool(self.has_footprint))
        object.__setattr__(self, "turn_rate", positive(f"{who} turn_rate", self.turn_rate, inf=True,
                                                       unit="rad/s"))
        ov = number(f"{who} lane_overlap", self.lane_overlap)
        if not (0.0 < ov <= 1.0):      # also rejects nan
            raise ValueError(f"robot {self.name!r} lane_overlap must be a fraction of the swath in (0, 1], "
                             f"got {self.lane_overlap!r}")
        object.__setattr__(self, "lane_overlap", ov)
        if self.rough_speed is not None:
            object.__setattr__(self, "rough_speed", positive(f"{who} rough_speed", self.rough_speed))
        if self.rough_energy_per_m is not None:
            object.__setattr__(self, "rough_energy_per_m",
                               positive(f"{who} rough_energy_per_m", self.rough_energy_per_m, unit="J/m"))
        origin = self.origin.items() if isinstance(self.origin, Mapping) else self.origin
        object.__setattr__(self, "origin", tuple((str(k), str(v)) for k, v in origin))

    @property
    def speed_rough(self) -> float:
        """Speed on rough terrain, m/s (``rough_speed``, or ``speed`` when it is None)."""
        return self.speed if self.rough_speed is None else self.rough_speed

    def figure(self, skill: str) -> SkillFigure | None:
        """The measured figure of ``skill`` (None when unmeasured or not carried)."""
        skill = skill.lower()
        for f in self.figures:
            if f.name == skill:
                return f
        return None

    def with_figure(self, figure: SkillFigure) -> "Robot":
        """The same robot with ``figure`` as its (only) figure of that skill."""
        return replace(self, figures=tuple(f for f in self.figures if f.name != figure.name) + (figure,))

    def without_skill(self, skill: str) -> "Robot":
        """The same robot without ``skill`` and its figure (error if it does not have it)."""
        skill = skill.lower()
        if skill not in self.skills:
            raise ValueError(f"robot {self.name!r} has no skill {skill!r}; it has {sorted(self.skills)}")
        return replace(self, skills=self.skills - {skill}, figures=tuple(f for f in self.figures if f.name != skill))

    @property
    def terrain(self) -> frozenset[str]:
        """The terrain kinds it may cross (its ``"terrain:<kind>"`` skills)."""
        return frozenset(k for k in TERRAINS if terrain_skill(k) in self.skills)

    def speed_on(self, kind: str) -> float | None:
        """Speed (m/s) on terrain ``kind``; None where it may not go."""
        if terrain_skill(kind) not in self.skills:
            return None
        return self.speed_rough if kind == "rough" else self.speed

    @property
    def energy_per_m(self) -> float:
        """Energy per metre while moving on flat ground, J/m (power / speed)."""
        return self.power / self.speed

    def energy_per_m_on(self, kind: str) -> float | None:
        """Energy per metre (J/m) on terrain ``kind``: the measured ``rough_energy_per_m`` on
        rough ground when given, else :attr:`energy_per_m`; None where it may not go."""
        if terrain_skill(kind) not in self.skills:
            return None
        if kind == "rough" and self.rough_energy_per_m is not None:
            return self.rough_energy_per_m
        return self.energy_per_m

    @property
    def footprint_m(self) -> float:
        """Swath of its footprint sensor, m (0 when it has none)."""
        return self.sensor_width if self.has_footprint else 0.0

    @property
    def coverage_rate(self) -> float:
        """Area swept per second, m^2/s (speed * sensor_width)."""
        return self.speed * self.sensor_width

    @property
    def endurance_s(self) -> float:
        """Seconds of work the battery allows (battery / power); inf without a battery limit."""
        return self.battery / self.power
