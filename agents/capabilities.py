"""A team's robots from their measured capabilities: locomotion, sensing, payload, skills.

Wheeled robots, picking arms and evolved walkers all reach the negotiation side as one
:class:`agents.robot.Robot` each, the one negotiation-side record; this module builds it from
the quantities a team is described with (``agents`` never imports ``modules``: an evolved body
is measured in ``ecosystem.capabilities`` and arrives here as numbers):

- locomotion: speed (m/s) and energy per metre while moving (J/m) become ``Robot.speed`` and
  ``Robot.power = energy_per_m * speed`` (W), so the energy of a part is energy_per_m *
  distance while moving (the utility's power * time); the terrain kinds it can cross become
  the skills ``"terrain:<kind>"`` (a task element in rough terrain requires
  ``"terrain:rough"``); its rough-terrain speed becomes ``Robot.rough_speed`` (None: the same
  as on flat ground), at which the negotiator prices a part's rough path and sweep. Energy
  stays power * time, so on rough ground it implies ``power / rough_speed`` J/m; the measured
  ``rough_energy_per_m`` is kept in the record for reports and the executed energy;
- sensing: the footprint (m) becomes ``Robot.sensor_width``; a footprint of 0 means no
  footprint sensor (``has_footprint = False``: mapping parts are refused; ``sensor_width``
  then holds the range, which nothing prices); the range (m) is kept as ``sensor_range``;
- each skill comes with the figure *measured* by that skill's own experiment
  (:class:`agents.skill_registry.SkillFigure`, read from a run directory or the bundled
  figures file, never typed in), priced as expected retries.

:func:`skill_blind` is the robot a skill-blind allocator would assume: every registered skill,
free and certain (locomotion, terrain, sensing and payload still count). It is the baseline of
the ``team_mission`` kind. :func:`capabilities_record` writes a robot in these terms for the
run's summary.

Choices: ``battery`` defaults to unlimited and ``cost_per_s`` to 1 value unit per second for a
team built here (``Robot`` alone defaults ``cost_per_s`` to 0); the sensor range is kept for
reports and environments (the negotiation tasks price footprints, not ranges); a rough-terrain
figure for a robot that cannot cross rough terrain is an error, not ignored.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import replace
from typing import Any

from agents.robot import TERRAINS, Robot, terrain_skill
from agents.skill_registry import SKILLS, SkillFigure, resolve_figure, skill_spec
from common.checks import nonempty_text, positive

__all__ = ["robot_from_capabilities", "capabilities_from_config", "skill_blind", "capabilities_record",
           "TERRAINS", "terrain_skill"]


def robot_from_capabilities(name: str, position, speed: float, energy_per_m: float, *,
                            terrain: Iterable[str] = ("flat",), rough_speed: float | None = None,
                            rough_energy_per_m: float | None = None, sensor_range: float = 4.0,
                            footprint: float = 1.0, payload: float = math.inf,
                            skills: Iterable[SkillFigure] = (), battery: float = math.inf,
                            cost_per_s: float = 1.0, origin: Mapping[str, str] | Iterable = ()) -> Robot:
    """The :class:`~agents.robot.Robot` of a robot described by its capabilities (see the
    module docstring). Units: speed, rough_speed m/s; energy_per_m, rough_energy_per_m J/m;
    sensor_range, footprint m (footprint 0: no footprint sensor); payload kg; battery J;
    cost_per_s value units per s. ``skills``: one measured figure per skill; ``terrain``: the
    kinds of :data:`~agents.robot.TERRAINS` it can cross."""
    nonempty_text("robot name", name)
    who = f"robot {name!r}"
    speed = positive(f"{who} locomotion speed", speed, unit="m/s")
    energy_per_m = positive(f"{who} locomotion energy_per_m", energy_per_m, unit="J/m")
    if isinstance(terrain, str):
        raise TypeError(f"{who}: terrain must be a list of kinds, got {terrain!r}")
    kinds = frozenset(terrain)
    for k in kinds:
        terrain_skill(k)
    if not kinds:
        raise ValueError(f"{who}: terrain must name at least one of {', '.join(TERRAINS)}")
    for f, v in (("rough_speed", rough_speed), ("rough_energy_per_m", rough_energy_per_m)):
        if v is not None and "rough" not in kinds:
            raise ValueError(f"{who}: locomotion {f} = {v!r} given for a robot that cannot cross rough terrain "
                             f"(terrain {sorted(kinds)}); add 'rough' to its terrain or drop {f}")
    footprint = positive(f"{who} sensing footprint_m", footprint, zero=True)
    sensor_range = positive(f"{who} sensing range_m", sensor_range)
    figures = tuple(skills)
    if not all(isinstance(s, SkillFigure) for s in figures):
        raise TypeError(f"{who}: skills must be SkillFigure values (use capabilities_from_config)")
    names = [skill_spec(s.name).name for s in figures]
    if len(set(names)) != len(names):
        raise ValueError(f"{who}: a skill is listed twice in {names}")
    return Robot(name, position, speed, sensor_width=footprint if footprint > 0 else sensor_range,
                 battery=battery, power=energy_per_m * speed, payload=payload,
                 skills=frozenset(terrain_skill(k) for k in kinds), cost_per_s=cost_per_s, figures=figures,
                 has_footprint=footprint > 0, rough_speed=rough_speed, sensor_range=sensor_range,
                 rough_energy_per_m=rough_energy_per_m, origin=origin)


def skill_blind(robot: Robot) -> Robot:
    """The robot a skill-blind allocator assumes: every registered skill free and certain."""
    return replace(robot, skills=frozenset(SKILLS) | robot.skills, figures=())


def capabilities_record(robot: Robot) -> dict:
    """JSON-able record of ``robot`` in capability terms (inf as the string "inf"): name,
    position, locomotion (speed, energy_per_m, terrain, the rough figures in effect — None
    where it cannot cross — and whether they were measured), sensing (range_m, footprint_m),
    payload_kg, battery_j, cost_per_s, skills (measured figures) and origin."""
    def j(v: float):
        return "inf" if math.isinf(v) else v
    loc = {"speed": robot.speed, "energy_per_m": robot.energy_per_m, "terrain": sorted(robot.terrain),
           "rough_speed": robot.speed_on("rough"), "rough_energy_per_m": robot.energy_per_m_on("rough"),
           "rough_measured": robot.rough_speed is not None}
    return {"name": robot.name, "position": list(robot.position), "locomotion": loc,
            "sensing": {"range_m": robot.sensor_range, "footprint_m": robot.footprint_m},
            "payload_kg": j(robot.payload), "battery_j": j(robot.battery), "cost_per_s": robot.cost_per_s,
            "skills": {s.name: s.to_dict() for s in robot.figures}, "origin": dict(robot.origin)}


_KEYS = {"name", "position", "speed", "energy_per_m", "terrain", "rough_speed", "rough_energy_per_m",
         "sensor_range", "footprint", "payload", "skills", "skill_figures", "battery", "cost_per_s", "origin"}


def capabilities_from_config(d: Mapping[str, Any], figures: Mapping[str, Mapping[str, SkillFigure]] | None = None
                             ) -> Robot:
    """The robot of a config table (keys: name, position [m], speed [m/s], energy_per_m [J/m],
    terrain [kinds], rough_speed [m/s], rough_energy_per_m [J/m], sensor_range [m], footprint [m,
    0 = none], payload [kg], skills [names], skill_figures {skill: variant | {run = DIR} |
    {file = PATH, variant = V}}, battery [J], cost_per_s, origin). Each named skill's figure is *measured*: the default variant of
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
    return robot_from_capabilities(
        d["name"], tuple(d["position"]), d["speed"], d["energy_per_m"], terrain=d.get("terrain", ["flat"]),
        rough_speed=d.get("rough_speed"), rough_energy_per_m=d.get("rough_energy_per_m"),
        sensor_range=d.get("sensor_range", 4.0), footprint=d.get("footprint", 1.0),
        payload=d.get("payload", math.inf), skills=figs, battery=d.get("battery", math.inf),
        cost_per_s=d.get("cost_per_s", 1.0), origin=dict(d.get("origin", {})))
