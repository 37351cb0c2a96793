"""One capability model for every robot of a team: locomotion, sensing, payload, skills.

A :class:`Capabilities` record is plain data: how a robot moves (``Locomotion``:
speed, energy per metre, the terrain it can cross, and its speed and energy per metre on rough
ground, measured for an evolved walker on a heightfield), what it senses (``Sensing``: range and
footprint), what it carries (payload) and which skills it has, each skill with the figures
*measured* by that skill's own experiment (:class:`agents.skill_registry.SkillFigure`, read from
a run directory or the bundled figures file, never typed in). Wheeled robots, picking arms and
evolved walkers all reach the negotiation side as such a record; ``agents`` never imports
``modules`` (an evolved body is measured in ``experiments.evolved`` and arrives here as
numbers).

The negotiation layer reads a record through :meth:`Capabilities.to_robot`, the private
:class:`agents.robot.Robot` of its negotiator (the negotiation-side truth: a ``Capabilities``
record is the richer description a team is configured and reported with, and is never priced
directly; it is not a subset of ``Robot`` nor ``Robot`` of it — ``range_m``, ``energy_per_m``,
``rough_energy_per_m`` and ``origin`` live only here, ``turn_rate``, ``lane_overlap`` and free
skill names only there — so the two stay two records joined by this one conversion):

- ``Robot.speed`` = locomotion speed (m/s); ``Robot.power`` = energy_per_m * speed (W), so
  the energy of a part is energy_per_m * distance while moving (the utility's power * time);
- ``Robot.rough_speed`` = the rough-terrain speed (m/s; None, the same as ``speed``, when not
  given); the negotiator prices a part's rough path and sweep at it. Energy stays
  power * time, so on rough ground it implies ``power / rough_speed`` J/m; the measured
  ``rough_energy_per_m`` is kept in the record for reports;
- ``Robot.sensor_width`` = footprint (m); a footprint of 0 means no footprint sensor
  (``has_footprint = False``: mapping parts are refused);
- each terrain kind the robot can cross becomes the skill ``"terrain:<kind>"`` (a task
  element in rough terrain requires ``"terrain:rough"``);
- each skill becomes a skill name with its measured figure (priced as expected retries).

``ignore_skills=True`` builds the robot a skill-blind allocator would assume: every registered
skill, free and certain (locomotion, terrain, sensing and payload still count). It is the
baseline of the ``team_mission`` kind.

Choices: ``battery`` defaults to unlimited and ``cost_per_s`` to 1 value unit per second, as in
``agents.robot``; the sensor ``range_m`` is kept for reports and environments (the negotiation
tasks price footprints, not ranges).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Mapping

from agents.robot import Robot
from agents.skill_registry import SKILLS, SkillFigure, resolve_figure, skill_spec
from common.checks import nonempty_text, point2, positive

__all__ = ["Locomotion", "Sensing", "Capabilities", "capabilities_from_config", "TERRAINS", "terrain_skill"]

#: terrain kinds a task element may lie on
TERRAINS = ("flat", "rough")


def terrain_skill(kind: str) -> str:
    """The skill name that stands for crossing terrain ``kind`` (``"terrain:rough"``)."""
    if kind not in TERRAINS:
        raise ValueError(f"unknown terrain {kind!r}; allowed: {', '.join(TERRAINS)}")
    return f"terrain:{kind}"


@dataclass(frozen=True)
class Locomotion:
    """speed (m/s), energy_per_m (J/m while moving), terrain: kinds it can cross; on rough
    ground rough_speed (m/s) and rough_energy_per_m (J/m).

    A robot can cross rough ground iff ``"rough" in terrain``. Its rough figures are optional:
    None means not measured or not given, and then a robot that can cross rough ground moves
    there as on flat ground (:meth:`speed_on`, :meth:`energy_per_m_on`). A rough figure for a
    robot that cannot cross rough ground is an error.
    """

    speed: float
    energy_per_m: float
    terrain: frozenset[str] = frozenset({"flat"})
    rough_speed: float | None = None
    rough_energy_per_m: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "speed", positive("locomotion speed", self.speed))
        object.__setattr__(self, "energy_per_m", positive("locomotion energy_per_m", self.energy_per_m))
        if isinstance(self.terrain, str):
            raise TypeError(f"terrain must be a list of kinds, got {self.terrain!r}")
        t = frozenset(self.terrain)
        for k in t:
            terrain_skill(k)
        if not t:
            raise ValueError(f"terrain must name at least one of {', '.join(TERRAINS)}")
        object.__setattr__(self, "terrain", t)
        for f in ("rough_speed", "rough_energy_per_m"):
            v = getattr(self, f)
            if v is None:
                continue
            if "rough" not in t:
                raise ValueError(f"locomotion {f} = {v!r} given for a robot that cannot cross rough terrain "
                                 f"(terrain {sorted(t)}); add 'rough' to its terrain or drop {f}")
            object.__setattr__(self, f, positive(f"locomotion {f}", v))

    @property
    def can_cross_rough(self) -> bool:
        return "rough" in self.terrain

    def speed_on(self, kind: str) -> float | None:
        """Speed (m/s) on terrain ``kind``; None where it cannot go (rough defaults to flat)."""
        terrain_skill(kind)
        if kind not in self.terrain:
            return None
        return self.rough_speed if kind == "rough" and self.rough_speed is not None else self.speed

    def energy_per_m_on(self, kind: str) -> float | None:
        """Energy per metre (J/m) on terrain ``kind``; None where it cannot go."""
        terrain_skill(kind)
        if kind not in self.terrain:
            return None
        if kind == "rough" and self.rough_energy_per_m is not None:
            return self.rough_energy_per_m
        return self.energy_per_m

    def to_dict(self) -> dict:
        """speed, energy_per_m, terrain and the rough figures in effect (None: cannot cross)."""
        return {"speed": self.speed, "energy_per_m": self.energy_per_m, "terrain": sorted(self.terrain),
                "rough_speed": self.speed_on("rough"), "rough_energy_per_m": self.energy_per_m_on("rough"),
                "rough_measured": self.rough_speed is not None}


@dataclass(frozen=True)
class Sensing:
    """range_m: reach of its range sensors (m); footprint_m: swath of its footprint sensor
    (m; 0 = none)."""

    range_m: float = 4.0
    footprint_m: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "range_m", positive("sensing range_m", self.range_m))
        object.__setattr__(self, "footprint_m", positive("sensing footprint_m", self.footprint_m, zero=True))


@dataclass(frozen=True)
class Capabilities:
    """A robot's capabilities as data (see module docstring). Units: m, s, J, kg.

    skills: measured figures, one per skill; origin: where the record came from (e.g. the
    evolved genome's run and hash) as (key, value) pairs.
    """

    name: str
    position: tuple[float, float]
    locomotion: Locomotion
    sensing: Sensing = field(default_factory=Sensing)
    payload_kg: float = math.inf
    skills: tuple[SkillFigure, ...] = ()
    battery_j: float = math.inf
    cost_per_s: float = 1.0
    origin: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        nonempty_text("robot name", self.name)
        if not isinstance(self.locomotion, Locomotion) or not isinstance(self.sensing, Sensing):
            raise TypeError(f"robot {self.name!r}: locomotion/sensing must be Locomotion/Sensing values")
        object.__setattr__(self, "payload_kg", positive(f"robot {self.name!r} payload_kg", self.payload_kg,
                                                        zero=True, inf=True))
        object.__setattr__(self, "battery_j", positive(f"robot {self.name!r} battery_j", self.battery_j, inf=True))
        object.__setattr__(self, "cost_per_s", positive(f"robot {self.name!r} cost_per_s", self.cost_per_s))
        sk = tuple(self.skills)
        if not all(isinstance(s, SkillFigure) for s in sk):
            raise TypeError(f"robot {self.name!r}: skills must be SkillFigure values (use capabilities_from_config)")
        for s in sk:
            skill_spec(s.name)
        names = [s.name for s in sk]
        if len(set(names)) != len(names):
            raise ValueError(f"robot {self.name!r}: a skill is listed twice in {names}")
        object.__setattr__(self, "skills", sk)
        object.__setattr__(self, "position", point2(f"robot {self.name!r} position", self.position))
        if isinstance(self.origin, Mapping):
            object.__setattr__(self, "origin", tuple((str(k), str(v)) for k, v in self.origin.items()))

    @property
    def skill_names(self) -> list[str]:
        return sorted(s.name for s in self.skills)

    def skill(self, name: str) -> SkillFigure | None:
        """This robot's figure of skill ``name`` (None when it lacks it)."""
        name = skill_spec(name).name
        return next((s for s in self.skills if s.name == name), None)

    def without_skill(self, name: str) -> "Capabilities":
        """The same robot without skill ``name`` (error if it does not have it)."""
        name = skill_spec(name).name
        if self.skill(name) is None:
            raise ValueError(f"robot {self.name!r} has no skill {name!r}; it has {self.skill_names}")
        return replace(self, skills=tuple(s for s in self.skills if s.name != name))

    def with_skill(self, figure: SkillFigure) -> "Capabilities":
        """The same robot with ``figure`` as its (only) figure of that skill."""
        return replace(self, skills=tuple(s for s in self.skills if s.name != figure.name) + (figure,))

    def to_robot(self, *, ignore_skills: bool = False) -> Robot:
        """The negotiator's private :class:`~agents.robot.Robot` (see module docstring)."""
        loc, sen = self.locomotion, self.sensing
        terrain = {terrain_skill(k) for k in loc.terrain}
        if ignore_skills:
            skills, figures = set(SKILLS) | terrain, ()
        else:
            skills, figures = terrain, self.skills
        return Robot(self.name, self.position, loc.speed,
                     sensor_width=sen.footprint_m if sen.footprint_m > 0 else sen.range_m,
                     battery=self.battery_j, power=loc.energy_per_m * loc.speed,
                     payload=self.payload_kg if self.payload_kg > 0 else 1e-9,
                     skills=frozenset(skills), cost_per_s=self.cost_per_s, figures=tuple(figures),
                     has_footprint=sen.footprint_m > 0, rough_speed=loc.rough_speed)

    def to_dict(self) -> dict:
        """JSON-able record (inf as the string "inf")."""
        def j(v: float):
            return "inf" if math.isinf(v) else v
        return {"name": self.name, "position": list(self.position),
                "locomotion": self.locomotion.to_dict(),
                "sensing": {"range_m": self.sensing.range_m, "footprint_m": self.sensing.footprint_m},
                "payload_kg": j(self.payload_kg), "battery_j": j(self.battery_j), "cost_per_s": self.cost_per_s,
                "skills": {s.name: s.to_dict() for s in self.skills}, "origin": dict(self.origin)}


_KEYS = {"name", "position", "speed", "energy_per_m", "terrain", "rough_speed", "rough_energy_per_m",
         "sensor_range", "footprint", "payload", "skills", "skill_figures", "battery", "cost_per_s", "origin"}


def capabilities_from_config(d: Mapping[str, Any], figures: Mapping[str, Mapping[str, SkillFigure]] | None = None
                             ) -> Capabilities:
    """A record from a config table (keys: name, position [m], speed [m/s], energy_per_m [J/m],
    terrain [kinds], rough_speed [m/s], rough_energy_per_m [J/m], sensor_range [m], footprint [m, 0 = none], payload [kg], skills [names],
    skill_figures {skill: variant | {run = DIR} | {file = PATH, variant = V}}, battery [J],
    cost_per_s, origin). Each named skill's figure is *measured*: the default variant of
    ``figures`` (the bundled figures file unless given) or the source ``skill_figures`` names."""
    if not isinstance(d, Mapping):
        raise TypeError(f"a robot must be a table, got {d!r}")
    unknown = set(d) - _KEYS
    name = d.get("name", "?")
    if unknown:
        raise ValueError(f"robot {name!r}: unknown key(s) {sorted(unknown)}; allowed: {sorted(_KEYS)}")
    for k in ("name", "position", "speed", "energy_per_m"):
        if k not in d:
            raise ValueError(f"robot {name!r}: missing key {k!r}")
    skills = d.get("skills", [])
    if isinstance(skills, str) or not all(isinstance(s, str) for s in skills):
        raise TypeError(f"robot {name!r}: skills must be a list of skill names, got {skills!r}")
    sources = dict(d.get("skill_figures", {}) or {})
    for s in sources:
        if s.lower() not in [x.lower() for x in skills]:
            raise ValueError(f"robot {name!r}: skill_figures names {s!r}, which is not in its skills {list(skills)}")
    figs = tuple(resolve_figure(s, sources.get(s), figures) for s in skills)
    return Capabilities(
        name=d["name"], position=tuple(d["position"]),
        locomotion=Locomotion(d["speed"], d["energy_per_m"], frozenset(d.get("terrain", ["flat"])),
                              rough_speed=d.get("rough_speed"), rough_energy_per_m=d.get("rough_energy_per_m")),
        sensing=Sensing(d.get("sensor_range", 4.0), d.get("footprint", 1.0)),
        payload_kg=d.get("payload", math.inf), skills=figs, battery_j=d.get("battery", math.inf),
        cost_per_s=d.get("cost_per_s", 1.0), origin=tuple((str(k), str(v)) for k, v in dict(d.get("origin", {})).items()))
