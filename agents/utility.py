"""A robot's utility of a sub-task: reward minus cost, with hard limits.

Tasks (``negotiation``) describe a candidate part for one robot by a :class:`PartStats` — public
geometry only (how far it is, how much to sweep or walk, what it is worth). The robot turns it
into time, energy and utility with its private capabilities (``agents.robot.Robot``):

    time    = (travel_m + path_m) / speed + sweep_m2 / (speed * sensor_width)      [s]
    energy  = power * time                                                          [J]
    utility = reward · D(t) - cost_per_s * time                                     [value]

(the issue's coverage time = travel time + area / (speed * sensor width)).

**Rough terrain.** A part may state the share of its path and sweep that lies on
rough ground (``PartStats.rough_path_m``, ``rough_sweep_m2``; public geometry). It is priced at
the robot's private rough speed ``v_r = Robot.speed_rough`` (its measured rough-terrain speed,
or ``speed`` when it has none), with the plain swath model of :func:`sweep_time`:

    time += rough_path_m / v_r + rough_sweep_m2 / (v_r * sensor_width)               [s]

and energy stays ``power * time`` (so rough ground costs ``power / v_r`` J/m). Whether the
robot may go there at all is the task's ``requires["terrain:rough"]``; a rough sweep needs a
footprint sensor like a flat one.

**Coverage lanes.** When the part states its extent across its lanes
(``PartStats.lane_extent_m`` = ``E`` m, public geometry: lanes run along the part's longer
side), the sweep is priced the way the mission executor
(:func:`envs.task_world.executors.boustrophedon`) drives it, with the robot's private swath
``w = sensor_width`` (m), lane overlap ``o = lane_overlap`` (lanes at most ``o·w`` apart) and
top yaw rate ``ω = turn_rate`` (rad/s). The executor puts the first and last lanes half a swath
inside the part and spaces the rest evenly, so for a non-empty part

    n_lanes = 1 if E <= w else ceil((E − w) / (o·w)) + 1                              [lanes]
    sweep   = n_lanes · (sweep_m2 / E) / speed                                        [s]
    links   = max(E − w, 0) / speed          (n_lanes − 1 links of (E − w)/(n_lanes − 1) m)
    turns   = (n_lanes − 1) · π / ω          (two 90° turns per lane change)         [s]

replacing ``sweep_m2 / (speed · sensor_width)``. ``sweep_m2 / E`` is the mean lane length
(exact for a rectangle; for a ragged part the mean chord along the lanes). The lanes are
driven whole even where their swaths overlap, so the lane time is never below the plain
``sweep_m2 / (speed · w)``; for an extent of many swaths it tends to ``sweep_m2 / (speed · w ·
o)``, the ceiling adding up to one lane. Not priced: the slow-down near every waypoint, transfers
around obstacles inside the part, and the executor's mop-up of cells missed at lane ends.
Without ``lane_extent_m`` (or with ``E = 0``) the plain swath formula above applies.

**Time-discounted value.** With a public mission *horizon* ``H`` (s, part of the
task's public data), a unit of work is worth ``value · max(0, 1 − t/H)`` where ``t`` is when
this robot finishes it — a linear decline over the mission horizon, the time-discounted
reward device of multi-robot allocation (CBBA scores bundles with ``λ^t``) and the reading of
Rubinstein's δ as the cost of delay. Work accrues uniformly from the robot's arrival
``t_a = travel_m / speed`` to its finish ``t_e`` (the time above), so the reward is
``reward · D(t_a, t_e)`` with ``D`` the mean of ``max(0, 1 − t/H)`` over ``[t_a, t_e]``
(closed form in :func:`discount_factor`). Exact for sweeping at a constant rate; for tours
and round trips it takes the robot's value accrual as uniform in time (a documented
approximation). ``H = None`` keeps the undiscounted value (``D = 1``).

*Why capability shapes the ideal claim.* For an area ``a`` swept at coverage rate ``c``
after a travel time ``τ = d / v``: ``t_e = τ + a / c`` and, before ``H``, the reward is
``V a (1 − (2τ + a/c) / (2H))``, whose derivative in ``a`` is the marginal unit's value
``V (1 − t_e / H)``. With time priced only by the decline (``cost_per_s = 0``, the default),
the ideal claim is every unit the robot finishes before ``H``: ``a* = c (H − τ)``, which
grows with the coverage rate ``c`` and shrinks with the distance ``d`` (through ``τ``). A
robot is never priced out of work it can reach before the horizon, whatever its speed: the
mission hauler sweeping 0.96 m²/s at 1 value/m² against 1 value/s lost money on every m² under
the old reward-minus-cost model and claimed nothing. An operating cost
``cost_per_s = k > 0`` still works and moves the ideal finish to ``H (1 − k / (V c))``; it
prices a robot out when ``V c <= k``, which is why it is opt-in. A part is
*unacceptable* (``feasible = False``) when it breaks a hard limit: energy > battery, time >
the task's deadline, an object heavier than the payload, a skill the robot lacks, or a rule of
the task itself (``PartStats.feasible``). An empty part (dim 0) costs nothing and is always
acceptable. Everything is vectorised over a population of candidate parts.

Skills with measured figures. A part may *use* skills: ``PartStats.skill_uses``
maps a skill name to the number of successful uses the part needs (inspection frames, picks).
For a robot whose figure of that skill (:class:`agents.skill_registry.SkillFigure`) has
success rate ``p`` and time per attempt ``t_use``, attempts are independent, so a success takes
``1 / p`` attempts on average and the part costs expected retries on top of the above:

    time   += Σ_skill uses_skill * t_use_skill / p_skill                                [s]

A part that uses a skill the robot lacks, or whose success rate is 0, is unacceptable (a
use count implies a requirement). A part with area to sweep is unacceptable to a robot
without a footprint sensor (``Robot.has_footprint = False``). A skill the robot names without
a measured figure costs no time and always succeeds (the behaviour before figures existed).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from agents.robot import Robot

__all__ = ["PartStats", "Evaluation", "evaluate_part", "skill_time", "discount_factor", "lane_count",
           "sweep_time"]


@dataclass
class PartStats:
    """Public description of one robot's part for each of ``pop`` candidate splits.

    dim: the seed's dim(T_i) (m^2, value, m or count); reward: value units; travel_m: distance
    from the robot to the part; path_m: distance walked inside the part (round trips, tours,
    arcs); sweep_m2: area to sweep with the sensor; max_mass: heaviest object in the part, kg;
    feasible: task-level rule satisfied; requires: skill name -> bool array (part needs it);
    skill_uses: skill name -> successful uses the part needs (count array; > 0 also requires it);
    lane_extent_m: the part's extent (m) across its coverage lanes (lanes along its longer
    side), or None to price sweeping by the swath alone (module docstring); rough_path_m,
    rough_sweep_m2: distance walked (m) and area swept (m²) on rough terrain, priced at the
    robot's rough speed (None = 0; ``path_m`` and ``sweep_m2`` are then the flat shares).
    """

    dim: np.ndarray
    reward: np.ndarray
    travel_m: np.ndarray
    path_m: np.ndarray
    sweep_m2: np.ndarray
    max_mass: np.ndarray | None = None
    feasible: np.ndarray | None = None
    requires: dict[str, np.ndarray] = field(default_factory=dict)
    skill_uses: dict[str, np.ndarray] = field(default_factory=dict)
    lane_extent_m: np.ndarray | None = None
    rough_path_m: np.ndarray | None = None
    rough_sweep_m2: np.ndarray | None = None


def skill_time(robot: Robot, skill_uses: dict[str, np.ndarray], n: int) -> tuple[np.ndarray, np.ndarray]:
    """Expected seconds the skill uses cost ``robot`` (Σ uses * time_per_use / success_rate)
    and whether it can do them at all (has every used skill with success rate > 0); (n,) each."""
    t, ok, _ = _skill_time(robot, skill_uses, n)
    return t, ok


def _skill_time(robot: Robot, skill_uses: dict[str, np.ndarray], n: int):
    """:func:`skill_time` plus, per skill the robot cannot use, the candidates that need it."""
    t = np.zeros(n)
    ok = np.ones(n, bool)
    cant: dict[str, np.ndarray] = {}
    for skill, uses in skill_uses.items():
        u = np.broadcast_to(np.asarray(uses, dtype=float), (n,))
        need = u > 0
        fig = robot.figure(skill)
        if skill.lower() not in robot.skills or (fig is not None and fig.success_rate <= 0):
            ok &= ~need
            cant[skill] = need
            continue
        if fig is not None:
            t = t + np.where(need, u * fig.time_per_use_s / fig.success_rate, 0.0)
    return t, ok, cant


@dataclass
class Evaluation:
    """Per-candidate utility (value units), time (s), energy (J), and acceptability.

    ``limits`` holds the hard limits in the order :func:`evaluate_part` checks them, each as
    ``(broken, text)``: a boolean array (the candidates that break it) and a function of the
    candidate's index giving the reason in words. :attr:`reason` reads them: per candidate the
    first limit it breaks, or None when it is acceptable. The texts are built only when read,
    so the negotiation's hot loop pays for the masks alone.
    """

    utility: np.ndarray
    time_s: np.ndarray
    energy_j: np.ndarray
    feasible: np.ndarray
    limits: list[tuple[np.ndarray, Callable[[int], str]]] = field(default_factory=list, repr=False)

    @property
    def reason(self) -> list[str | None]:
        """Why each candidate is unacceptable (its first broken hard limit, in words: "cannot
        cross rough terrain", "no footprint sensor", "payload 3 kg < 5 kg", "lacks
        bin_picking", "bin_picking never succeeds", "energy ... > battery ...", "time ... >
        deadline ...", "breaks a rule of the task"); None where it is acceptable."""
        out: list[str | None] = []
        for i, ok in enumerate(np.asarray(self.feasible, dtype=bool)):
            why = None if ok else next((text(i) for broken, text in self.limits if broken[i]),
                                       "unacceptable")
            out.append(why)
        return out


def _kg(v: float) -> str:
    """A mass for a reason text, kg (6 decimals)."""
    return f"{round(float(v), 6):g}"


def discount_factor(t_start, t_end, horizon_s: float | None) -> np.ndarray:
    """Mean of ``max(0, 1 − t / H)`` over ``t`` uniform in ``[t_start, t_end]`` (s), elementwise;
    the value share kept by work done over that interval under the linear decline to the
    horizon ``H``. ``t_end == t_start`` gives the point value; ``H = None`` gives 1."""
    a = np.asarray(t_start, dtype=float)
    b = np.maximum(np.asarray(t_end, dtype=float), a)
    if horizon_s is None:
        return np.ones(np.broadcast(a, b).shape)
    x, y = a / horizon_s, b / horizon_s
    span = y - x
    before = 1.0 - 0.5 * (x + y)                                  # wholly before H
    straddle = 0.5 * np.square(np.maximum(1.0 - x, 0.0)) / np.where(span > 0, span, 1.0)
    point = np.maximum(1.0 - x, 0.0)
    return np.where(span <= 0, point, np.where(y <= 1.0, before, np.where(x >= 1.0, 0.0, straddle)))


def lane_count(extent_m, width_m: float, overlap: float) -> np.ndarray:
    """Number of boustrophedon lanes (elementwise) that a swath of ``width_m`` m with lanes at
    most ``overlap · width_m`` m apart lays across ``extent_m`` m: 1 when the extent fits in one
    swath, else ``ceil((extent − width) / (overlap · width)) + 1`` (the executor's count)."""
    e = np.asarray(extent_m, dtype=float)
    more = np.ceil((e - width_m) / (overlap * width_m) - 1e-9) + 1.0
    return np.where(e > width_m, more, 1.0)


def sweep_time(robot: Robot, sweep_m2, lane_extent_m=None, *, speed: float | None = None) -> np.ndarray:
    """Seconds ``robot`` takes to sweep ``sweep_m2`` m² (elementwise): by the swath alone without
    ``lane_extent_m``, else lanes + links + turns over that extent (module docstring); at
    ``speed`` m/s (default the robot's flat ``speed``; its rough speed for rough ground)."""
    v = robot.speed if speed is None else float(speed)
    a = np.asarray(sweep_m2, dtype=float)
    plain = a / (v * robot.sensor_width)
    if lane_extent_m is None:
        return plain
    e = np.broadcast_to(np.asarray(lane_extent_m, dtype=float), a.shape)
    w = robot.sensor_width
    n = lane_count(e, w, robot.lane_overlap)
    has = e > 0
    es = np.where(has, e, 1.0)
    lanes = n * (a / es) / v
    links = np.maximum(e - w, 0.0) / v
    turns = (n - 1.0) * np.pi / robot.turn_rate
    return np.where(has & (a > 0), lanes + links + turns, plain)


def evaluate_part(robot: Robot, stats: PartStats, deadline_s: float | None = None,
                  horizon_s: float | None = None) -> Evaluation:
    """Time, energy, utility and hard-limit check of ``robot`` doing each candidate part;
    ``horizon_s`` (the task's public horizon) discounts the reward (module docstring)."""
    dim = np.asarray(stats.dim, dtype=float)
    empty = dim <= 0
    travel_t = np.asarray(stats.travel_m, dtype=float) / robot.speed
    t = travel_t + np.asarray(stats.path_m) / robot.speed + sweep_time(robot, stats.sweep_m2, stats.lane_extent_m)
    rough_sweep = np.zeros(len(dim)) if stats.rough_sweep_m2 is None else np.asarray(stats.rough_sweep_m2, float)
    if stats.rough_path_m is not None:
        t = t + np.asarray(stats.rough_path_m, dtype=float) / robot.speed_rough
    if stats.rough_sweep_m2 is not None:
        t = t + sweep_time(robot, rough_sweep, speed=robot.speed_rough)
    st, can, cant = _skill_time(robot, stats.skill_uses, len(dim))
    t = np.where(empty, 0.0, t + st)
    e = robot.power * t
    reward = np.asarray(stats.reward, dtype=float)
    if horizon_s is not None:
        reward = reward * discount_factor(np.minimum(travel_t, t), t, horizon_s)
    u = np.where(empty, 0.0, reward - robot.cost_per_s * t)
    # hard limits, in the order a reason names them: (broken mask, reason text of candidate i)
    limits: list[tuple[np.ndarray, Callable[[int], str]]] = []
    for skill, need in stats.requires.items():
        if skill.lower() not in robot.skills:
            what = (f"cannot cross {skill.split(':', 1)[1]} terrain" if skill.lower().startswith("terrain:")
                    else f"lacks {skill}")
            limits.append((np.broadcast_to(np.asarray(need, dtype=bool), (len(dim),)), lambda i, w=what: w))
    if not robot.has_footprint:
        limits.append(((np.asarray(stats.sweep_m2, dtype=float) > 0) | (rough_sweep > 0),
                       lambda i: "no footprint sensor"))
    if stats.max_mass is not None:
        mass = np.broadcast_to(np.asarray(stats.max_mass, dtype=float), (len(dim),))
        limits.append((~(mass <= robot.payload),
                       lambda i: f"payload {_kg(robot.payload)} kg < {_kg(mass[i])} kg"))
    for skill, broken in cant.items():
        limits.append((broken, lambda i, s=skill: f"lacks {s}" if s.lower() not in robot.skills
                       else f"{s} never succeeds"))
    limits.append((~(e <= robot.battery * (1 + 1e-12)),
                   lambda i: f"energy {e[i]:.4g} J > battery {robot.battery:.4g} J"))
    if deadline_s is not None:
        limits.append((~(t <= deadline_s * (1 + 1e-12)), lambda i: f"time {t[i]:.4g} s > deadline {deadline_s:g} s"))
    if stats.feasible is not None:
        limits.append((~np.asarray(stats.feasible, dtype=bool), lambda i: "breaks a rule of the task"))
    ok = ~empty
    for broken, _ in limits:
        ok &= ~broken
    ok |= empty
    return Evaluation(utility=u, time_s=t, energy_j=e, feasible=ok, limits=limits)
