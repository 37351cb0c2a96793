"""Robot bodies of the task world: types, physical specs and the energy model.

A :class:`RobotSpec` is the physical robot the 2-D world simulates (mass, radius, top speed,
turn rate, sensors, battery, payload). ``ROBOT_TYPES`` gives defaults per type; a config names
a ``type`` and may override any field.

Which record is which: a ``RobotSpec`` is the *body* (what the world simulates: mass, radius,
rays, the power model below), not a negotiation record. The negotiation side never reads it:
it reads :class:`agents.Robot`, the one negotiation-side record, made from a body by
:meth:`RobotSpec.to_robot` (the robot's current position and battery at each allocation). A
team described by measured capabilities (the ``team_mission`` kind) goes the other way: its
members are ``agents.Robot`` records (:func:`agents.capabilities.robot_from_capabilities`)
and their bodies come from ``envs.task_world.job_mission.robot_spec``.

Energy model (the seed and issue only say "battery drained by motion and work"; chosen here):

    P = idle_w + (mass + load) * g * crr * |v| + turn_w * |omega| / turn_rate + work_w * working

in watts, with ``crr`` a rolling-resistance coefficient (0.05, a wheeled robot on a floor),
``working`` = 1 while the footprint sensor sweeps or an object is held. The battery (J) loses
``P * dt`` each step; at zero the robot dies. :meth:`RobotSpec.cruise_power` is ``P`` at top
speed with no load and the sensor on: the constant mean draw the negotiation layer's
``agents.robot.Robot.power`` expects, so endurance = battery / cruise_power.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from common.checks import nonempty_text, point2, positive

__all__ = ["RobotSpec", "ROBOT_TYPES", "make_robot", "G", "CRR", "ROUGH_FACTOR"]

G = 9.81
CRR = 0.05
#: a wheeled robot's speed on rough terrain, as a fraction of its top speed (when not given)
ROUGH_FACTOR = 0.3


@dataclass(frozen=True)
class RobotSpec:
    """One simulated robot. Units: m, s, kg, rad, J, W.

    speed: top forward speed (m/s); turn_rate: top yaw rate (rad/s); radius: body disc (m);
    sensor_range: reach of the range rays (m); sensor_width: swath of the footprint sensor
    (m, coverage and victim detection within sensor_width / 2 of the centre); n_rays: range
    sensors spread over ``fov`` (rad) around the heading; comm_range: radio range (m);
    rough_speed: top speed on rough terrain (m/s; 0 = it cannot drive there, None = the
    wheeled default :data:`ROUGH_FACTOR` × speed).
    """

    name: str
    type: str = "ugv"
    position: tuple[float, float] = (0.0, 0.0)
    heading: float = 0.0
    mass: float = 20.0
    radius: float = 0.35
    speed: float = 1.0
    turn_rate: float = 2.0
    sensor_range: float = 4.0
    sensor_width: float = 1.5
    n_rays: int = 5
    fov: float = math.pi
    battery: float = 30000.0
    payload: float = 10.0
    comm_range: float = 15.0
    idle_w: float = 5.0
    work_w: float = 5.0
    turn_w: float = 2.0
    skills: frozenset[str] = field(default_factory=frozenset)
    rough_speed: float | None = None

    def __post_init__(self) -> None:
        nonempty_text("robot name", self.name)
        who = f"robot {self.name!r}"
        object.__setattr__(self, "position", point2(f"{who} position", self.position))
        object.__setattr__(self, "heading", float(self.heading))
        for f in ("mass", "radius", "speed", "turn_rate", "sensor_range", "sensor_width", "fov", "comm_range"):
            object.__setattr__(self, f, positive(f"{who} {f}", getattr(self, f)))
        object.__setattr__(self, "battery", positive(f"{who} battery", self.battery, inf=True))
        object.__setattr__(self, "payload", positive(f"{who} payload", self.payload, zero=True, inf=True))
        for f in ("idle_w", "work_w", "turn_w"):
            object.__setattr__(self, f, positive(f"{who} {f}", getattr(self, f), zero=True))
        if self.rough_speed is not None:
            object.__setattr__(self, "rough_speed", positive(f"{who} rough_speed", self.rough_speed, zero=True))
        if not isinstance(self.n_rays, int) or isinstance(self.n_rays, bool) or self.n_rays < 2:
            raise ValueError(f"robot {self.name!r}: n_rays must be an integer >= 2, got {self.n_rays!r}")
        if isinstance(self.skills, str):
            raise TypeError(f"robot {self.name!r}: skills must be a list of names, got {self.skills!r}")
        object.__setattr__(self, "skills", frozenset(str(s).lower() for s in self.skills))

    @property
    def rough_top_speed(self) -> float:
        """Top speed on rough terrain (m/s; 0 when it cannot go there)."""
        return ROUGH_FACTOR * self.speed if self.rough_speed is None else self.rough_speed

    def power(self, v: float, omega: float = 0.0, load: float = 0.0, working: bool = True) -> float:
        """Electrical power (W) at forward speed ``v`` (m/s), yaw rate ``omega``, ``load`` kg."""
        return (self.idle_w + (self.mass + load) * G * CRR * abs(v)
                + self.turn_w * abs(omega) / self.turn_rate + self.work_w * float(working))

    def cruise_power(self) -> float:
        """Mean draw (W) at top speed, no load, sensor on: the negotiation layer's ``power``."""
        return self.power(self.speed, 0.0, 0.0, True)

    def to_robot(self, position=None, battery: float | None = None):
        """The negotiation side's private :class:`agents.Robot` of this body, at ``position``
        (m; default its start) with ``battery`` J left (default full): power = the cruise draw,
        its top yaw rate and the executor's lane overlap
        (:data:`envs.task_world.executors.LANE_OVERLAP`), so parts are priced with the lanes
        the executor drives. The one conversion from a body to the negotiation's record."""
        from agents import Robot
        from envs.task_world.executors import LANE_OVERLAP

        pos = self.position if position is None else tuple(map(float, position))
        left = self.battery if battery is None else battery
        return Robot(name=self.name, position=pos, speed=self.speed, sensor_width=self.sensor_width,
                     battery=max(float(left), 1e-9), power=self.cruise_power(), payload=self.payload,
                     skills=self.skills, turn_rate=self.turn_rate, lane_overlap=LANE_OVERLAP)


#: defaults per robot type; a light fast scout, a general ground vehicle, a slow heavy hauler.
ROBOT_TYPES: dict[str, dict] = {
    "scout": dict(mass=5.0, radius=0.25, speed=1.6, turn_rate=3.0, sensor_range=5.0, sensor_width=2.5,
                  battery=15000.0, payload=3.0, comm_range=20.0, idle_w=3.0, work_w=4.0),
    "ugv": dict(mass=20.0, radius=0.35, speed=1.0, turn_rate=2.0, sensor_range=4.0, sensor_width=1.5,
                battery=30000.0, payload=10.0, comm_range=15.0, idle_w=5.0, work_w=5.0),
    "hauler": dict(mass=60.0, radius=0.5, speed=0.6, turn_rate=1.0, sensor_range=3.0, sensor_width=1.0,
                   battery=80000.0, payload=40.0, comm_range=15.0, idle_w=8.0, work_w=6.0),
}


def make_robot(name: str, type: str = "ugv", **overrides) -> RobotSpec:
    """A :class:`RobotSpec` of ``type`` (one of ``ROBOT_TYPES``) with fields overridden."""
    if type not in ROBOT_TYPES:
        raise ValueError(f"unknown robot type {type!r}; allowed: {', '.join(sorted(ROBOT_TYPES))}")
    fields = {**ROBOT_TYPES[type], **{k: v for k, v in overrides.items() if v is not None}}
    unknown = set(fields) - set(RobotSpec.__dataclass_fields__)
    if unknown:
        raise ValueError(f"unknown robot field(s) {sorted(unknown)}")
    return RobotSpec(name=name, type=type, **fields)

