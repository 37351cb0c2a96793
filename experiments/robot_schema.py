"""The robot config schema the team kinds share: ``[[robots]]`` tables of ``negotiate``,
``mission`` and ``team_mission``.

:class:`RobotConfig` holds the fields every kind's robot has, with one meaning and one check:
``name`` (non-empty), ``position`` (:data:`experiments.schema_types.Point2`, m), ``speed``
(m/s, > 0), ``payload`` (kg, >= 0) and ``skills`` (names). Each kind subclasses it and adds
only its own fields (``negotiate``: ``sensor_width``, ``battery``, ``power``, ``cost_per_s``;
``mission``: the world body's ``type``, ``heading``, ``mass``, ...; ``team_mission``:
``energy_per_m``, ``terrain``, ``evolved``, ...), or narrows a shared field's default or bound
where its library record needs it (``negotiate`` requires ``speed`` and a payload > 0, as
:class:`agents.Robot` does). The team-level checks are shared too: :func:`check_team` (enough
robots, distinct names) and :meth:`RobotConfig.check_inside` (a start inside the map).
"""

from __future__ import annotations

from typing import Sequence

from pydantic import Field

from experiments.registry import StrictModel
from experiments.schema_types import Point2

__all__ = ["RobotConfig", "check_team", "distinct_names"]


class RobotConfig(StrictModel):
    """One robot of a team: the fields every kind shares (see module docstring)."""

    name: str = Field(..., min_length=1, description="unique robot name")
    position: Point2 = Field(..., description="[x, y] start, m")
    speed: float | None = Field(None, gt=0, description="top speed, m/s")
    payload: float | None = Field(None, ge=0, description="heaviest load, kg")
    skills: list[str] = Field(default_factory=list, description="skill names")

    def check_inside(self, width: float, height: float, where: str = "map") -> None:
        """Error unless the start lies strictly inside the ``width`` x ``height`` m ``where``."""
        x, y = self.position
        if not (0 < x < width and 0 < y < height):
            raise ValueError(f"robot {self.name!r} position {self.position} is off the "
                             f"{width:g} x {height:g} m {where}")


def distinct_names(what: str, names: Sequence[str]) -> None:
    """Error naming the repeated ones unless ``names`` are distinct."""
    dup = sorted({n for n in names if list(names).count(n) > 1})
    if dup:
        raise ValueError(f"{what} names must be distinct, got {list(names)} (repeated: {dup})")


def check_team(robots: Sequence[RobotConfig], *, minimum: int = 1, why: str = "a team") -> None:
    """Error unless there are at least ``minimum`` robots with distinct names."""
    if len(robots) < minimum:
        raise ValueError(f"{why} needs at least {minimum} robot{'s' if minimum > 1 else ''}, "
                         f"got {len(robots)}")
    distinct_names("robot", [r.name for r in robots])
