"""Perimeter task (patrolling): a closed curve split into consecutive arcs.

Choices: the curve is a closed polyline (the slides' Fig. 1d parametrises curves; a polyline
approximates any of them). Offers follow :mod:`negotiation.sweep` with ``phi`` in [0, 1) the
start of the first arc as a fraction of the length from vertex 0, so dims (arc lengths, m) are
exact. Elements are ``n_samples`` points evenly spaced by arc length. A robot's cost is
travel to the nearest sample of its arc plus walking the arc once (path = arc length);
reward = ``value_per_m`` × length.
"""

from __future__ import annotations

import numpy as np

from agents.utility import PartStats
from common.checks import finite_rows
from negotiation.sweep import SweepTask

__all__ = ["PerimeterTask"]


class PerimeterTask(SweepTask):
    """A closed curve given by vertices ``curve = [[x, y], ...]`` (m), first not repeated."""

    type = "perimeter"
    dim_unit = "m"
    phi_range = (0.0, 1.0)
    periodic_sweep = True          # sweep coordinates are fractions of a closed curve, mod 1

    def __init__(self, curve, *, value_per_m: float = 1.0, deadline_s: float | None = None,
                 horizon_s: float | None = None,
                 n_samples: int = 720) -> None:
        super().__init__(deadline_s=deadline_s, horizon_s=horizon_s)
        v = finite_rows("perimeter curve", curve, "[x, y] (vertices)", width=2, min_rows=3)
        seg = np.roll(v, -1, axis=0) - v
        lens = np.hypot(seg[:, 0], seg[:, 1])
        if np.any(lens <= 0):
            raise ValueError("perimeter curve has repeated consecutive vertices")
        if not (np.isfinite(value_per_m) and value_per_m >= 0):
            raise ValueError(f"value_per_m must be finite and >= 0, got {value_per_m}")
        self.vertices = v
        self.value_per_m = float(value_per_m)
        self._cum = np.concatenate([[0.0], np.cumsum(lens)])
        self._length = float(self._cum[-1])
        M = int(n_samples)
        if M < 8:
            raise ValueError(f"n_samples must be >= 8, got {n_samples}")
        self._s = (np.arange(M) + 0.5) * self._length / M
        self.points = self.point_at(self._s)
        self._weights = np.full(M, self._length / M)

    def point_at(self, s) -> np.ndarray:
        """Points (.., 2) at arc length ``s`` (m, taken modulo the length) from vertex 0."""
        s = np.mod(np.asarray(s, dtype=float), self._length)
        k = np.clip(np.searchsorted(self._cum, s, side="right") - 1, 0, len(self.vertices) - 1)
        seg = np.roll(self.vertices, -1, axis=0) - self.vertices
        t = (s - self._cum[k]) / (self._cum[k + 1] - self._cum[k])
        return self.vertices[k] + t[..., None] * seg[k]

    def total(self) -> float:
        return self._length

    @property
    def element_weights(self) -> np.ndarray:
        return self._weights

    def _element_coords(self, X, R):
        g = np.mod(self._s[None, :] / self._length - X[:, :1], 1.0)
        return g, self.cumulative(X, R)[:, 1:-1]

    def part_stats(self, X, R: int, i: int, position) -> PartStats:
        X = np.atleast_2d(X)
        d = self.dims(X, R)[:, i]
        zero = np.zeros(len(X))
        return PartStats(dim=d, reward=self.value_per_m * d, travel_m=self._travel(X, R, i, position, self.points),
                         path_m=d, sweep_m2=zero)

    def arcs(self, x, R: int) -> list[tuple[float, float]]:
        """``(start_m, end_m)`` of each seat's arc, arc length from vertex 0 (end may wrap)."""
        x = np.asarray(x, dtype=float)
        c = self.cumulative(x[None], R)[0]
        order = self.order(x[None], R)[0]
        out: list = [None] * R
        for p in range(R):
            a = (x[0] + c[p]) * self._length
            b = (x[0] + c[p + 1]) * self._length
            out[order[p]] = (float(a % self._length), float(a % self._length + (b - a)))
        return out

    def describe_part(self, x, R: int, i: int) -> dict:
        a, b = self.arcs(x, R)[i]
        return {"start_m": a, "end_m": b}

    def to_json(self) -> dict:
        return {**super().to_json(), "curve": self.vertices.tolist(), "value_per_m": self.value_per_m}

    def distance_to(self, position) -> float:
        d = self.points - np.asarray(position, dtype=float)
        return float(np.hypot(d[:, 0], d[:, 1]).min())
