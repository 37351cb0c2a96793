"""Random negotiation instances: a task and a team drawn from a seed, as plain config data.

:func:`random_instance` returns ``(task, robots)``: ``task`` is a ``[task]`` table of the
``negotiate`` kind (``{"type": ..., "polygon" | "objects" | "points" | "curve": ...}``, plus
``value`` where the type takes one), ``robots`` a list of ``[[robots]]`` tables (``name``,
``position`` [x, y] m, ``speed`` m/s, ``sensor_width`` m). The same draw can be written into a
TOML config or built directly (``make_task(task["type"], ...)``, ``agents.Robot``). Everything
is public instance data: no deadline, nothing derived from the optimum (no T*, no plan).

The draw is deterministic: ``numpy.random.default_rng([seed, stream])`` with one fixed stream
number per task type, so seed ``s`` gives the same instance on every machine and the four
types draw independent instances for the same seed.

What is drawn (the seeds are silent on a random benchmark; these are the choices):

- **size** ``L`` (m), uniform in ``size``: the task's characteristic radius (areas, perimeters)
  or half-width of the box that holds its items (foraging, target points), centred at (0, 0).
- **area**: a star-shaped polygon — ``n`` in [5, 12] vertices at sorted random angles (drawn
  as gaps, so no two coincide) and random radii in [0.3, 1]·L. Varying radii make most of them
  concave. Each polygon is checked simple and valid with shapely; a draw that is not (rare,
  after rounding) is drawn again from the same generator.
- **perimeter**: a closed curve drawn the same way (the perimeter task's curve is a closed
  ring; open arcs are not a task type), with [4, 10] vertices.
- **foraging**: ``M`` objects uniform in [−L, L]², values uniform in [20, 300]; masses (kg)
  uniform in ``mass`` when given (rows ``[x, y, value, mass]``), else rows ``[x, y, value]``.
- **target_points**: ``M`` points uniform in [−L, L]², ``value`` (per point) uniform in
  [20, 200].
- ``M`` is uniform in ``items`` and then capped so that ``R^M <= max_assignments``: both the
  negotiators' complete discrete search (``NegotiatorConfig.enumerate_limit``) and the
  centralized planner's exact enumeration (``centralized_plan(max_assignments=...)``) must
  stay exact, so pass the smaller of the two.
- **divisible values**: area ``value`` per m² uniform in [1, 5]; perimeter ``value`` per m
  uniform in [2, 10].
- **team**: ``R`` uniform in ``robots`` (inclusive), named ``r0 .. r{R-1}``; speeds and sensor
  widths uniform in their ranges; each start is *inside* the task's extent (uniform in
  [−L, L]²) with probability (1 − far_fraction)/2, *near* outside (distance 1.2–2 L from the
  centre) with the same probability, or *far* away (distance 3–8 L) with ``far_fraction``.

Numbers are rounded (positions to 1 cm, speeds and widths to 0.01, values to 0.1) so that a
TOML written from the draw reads back to the very same instance.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from shapely.geometry import Polygon

__all__ = ["RANDOM_TASK_TYPES", "random_instance", "star_polygon", "capped_items"]

RANDOM_TASK_TYPES = ("area", "foraging", "target_points", "perimeter")
_STREAM = {"area": 1, "foraging": 2, "target_points": 3, "perimeter": 4}


def _uniform(rng: np.random.Generator, lo_hi: Sequence[float]) -> float:
    lo, hi = float(lo_hi[0]), float(lo_hi[1])
    return lo if hi <= lo else float(rng.uniform(lo, hi))


def _rounded(rng: np.random.Generator, lo_hi: Sequence[float], digits: int = 2) -> float:
    """Uniform in ``lo_hi``, rounded to ``digits`` and kept inside the range."""
    return min(max(round(_uniform(rng, lo_hi), digits), float(lo_hi[0])), float(lo_hi[1]))


def _integer(rng: np.random.Generator, lo_hi: Sequence[int]) -> int:
    return int(rng.integers(int(lo_hi[0]), int(lo_hi[1]) + 1))


def star_polygon(rng: np.random.Generator, n: int, radius: float, *, min_radius: float = 0.3,
                 tries: int = 100) -> list[list[float]]:
    """A simple star-shaped polygon: ``n`` vertices at sorted random angles around (0, 0), radii
    uniform in [min_radius, 1]·radius (m), rounded to 1 cm; redrawn until shapely finds it simple
    and valid with positive area."""
    for _ in range(tries):
        gaps = rng.uniform(0.3, 1.0, n)
        theta = np.cumsum(gaps) / gaps.sum() * 2 * np.pi + rng.uniform(0, 2 * np.pi)
        rho = radius * rng.uniform(min_radius, 1.0, n)
        v = np.round(np.column_stack([rho * np.cos(theta), rho * np.sin(theta)]), 2)
        poly = Polygon(v)
        if poly.is_valid and poly.exterior.is_simple and poly.area > 0:
            return v.tolist()
    raise RuntimeError(f"no simple star polygon in {tries} draws")  # pragma: no cover


def capped_items(R: int, M: int, max_assignments: int) -> int:
    """The largest ``m <= M`` (and >= 1) with ``R^m <= max_assignments``."""
    m = max(1, int(M))
    while m > 1 and R ** m > max_assignments:
        m -= 1
    return m


def _start(rng: np.random.Generator, L: float, far_fraction: float) -> list[float]:
    u = rng.uniform()
    if u < far_fraction:
        d, a = rng.uniform(3.0, 8.0) * L, rng.uniform(0, 2 * np.pi)
        p = (d * math.cos(a), d * math.sin(a))
    elif u < far_fraction + (1 - far_fraction) / 2:
        d, a = rng.uniform(1.2, 2.0) * L, rng.uniform(0, 2 * np.pi)
        p = (d * math.cos(a), d * math.sin(a))
    else:
        p = tuple(rng.uniform(-L, L, 2))
    return [round(float(p[0]), 2), round(float(p[1]), 2)]


def random_instance(task_type: str, seed: int, *, robots: Sequence[int] = (2, 6),
                    speed: Sequence[float] = (0.5, 3.0), sensor_width: Sequence[float] = (0.5, 3.0),
                    size: Sequence[float] = (20.0, 60.0), items: Sequence[int] = (3, 8),
                    mass: Sequence[float] | None = None, far_fraction: float = 0.2,
                    max_assignments: int = 50_000) -> tuple[dict, list[dict]]:
    """One random instance of ``task_type`` (one of :data:`RANDOM_TASK_TYPES`) from ``seed``.

    Ranges are inclusive ``(low, high)`` pairs: ``robots`` (team size), ``speed`` (m/s),
    ``sensor_width`` (m), ``size`` (m, the task's radius or half-width), ``items`` (objects or
    points, before the ``R^M <= max_assignments`` cap), ``mass`` (kg, foraging; None = no masses).
    ``far_fraction``: probability that a robot starts far away. Returns ``(task, robots)`` as
    plain config tables (see the module docstring).
    """
    if task_type not in _STREAM:
        raise ValueError(f"random instances exist for {list(RANDOM_TASK_TYPES)}, not {task_type!r}")
    if int(robots[0]) < 2 or int(robots[1]) < int(robots[0]):
        raise ValueError(f"robots must be (low, high) with 2 <= low <= high, got {tuple(robots)}")
    if not 0.0 <= far_fraction <= 1.0:
        raise ValueError(f"far_fraction must be in [0, 1], got {far_fraction}")
    rng = np.random.default_rng([int(seed), _STREAM[task_type]])
    L = _uniform(rng, size)
    R = _integer(rng, robots)
    if task_type == "area":
        task = {"type": "area", "polygon": star_polygon(rng, _integer(rng, (5, 12)), L),
                "value": round(_uniform(rng, (1.0, 5.0)), 1)}
    elif task_type == "perimeter":
        task = {"type": "perimeter", "curve": star_polygon(rng, _integer(rng, (4, 10)), L),
                "value": round(_uniform(rng, (2.0, 10.0)), 1)}
    else:
        M = capped_items(R, _integer(rng, items), max_assignments)
        xy = np.round(rng.uniform(-L, L, (M, 2)), 2)
        if task_type == "foraging":
            cols = [xy, np.round(rng.uniform(20.0, 300.0, (M, 1)), 1)]
            if mass is not None:
                cols.append(np.round(rng.uniform(float(mass[0]), float(mass[1]), (M, 1)), 1))
            task = {"type": "foraging", "objects": np.hstack(cols).tolist()}
        else:
            task = {"type": "target_points", "points": xy.tolist(),
                    "value": round(_uniform(rng, (20.0, 200.0)), 1)}
    team = [{"name": f"r{i}", "position": _start(rng, L, far_fraction),
             "speed": _rounded(rng, speed), "sensor_width": _rounded(rng, sensor_width)}
            for i in range(R)]
    return task, team
