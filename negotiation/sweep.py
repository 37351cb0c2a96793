"""Divisible tasks split into consecutive pieces along a sweep coordinate (areas, perimeters).

Offer layout for R robots (``2R + 1`` reals)::

    x = (phi, f_1, ..., f_R, k_1, ..., k_R)

``phi`` orients the sweep (an angle for areas, a start point along the curve for perimeters);
``f_i >= 0`` with ``sum f = 1`` is the *fraction of dim(T)* given to seat i — so dims are exact:
dim(T_i) = f_i · dim(T); the random keys ``k_i`` in [0, 1] give the order of the pieces along
the sweep (seat with the smallest key first; ties broken by seat index). Random-key encoding
(Bean 1994) keeps the order searchable by a real-coded EA. Pieces are consecutive, so any
offer is a disjoint cover.

The search space replaces ``f`` by unnormalised weights ``w`` in [0, 1]; :meth:`canonical`
normalises them and, with ``pin=(i, d)`` (``d`` a number or one per search point), sets
``f_i = d / dim(T)`` exactly and scales the
other weights to fill ``1 - f_i``; with ``shares`` it sets all fractions at once.
"""

from __future__ import annotations

from abc import abstractmethod

import numpy as np

from negotiation.task import OfferError, Task, _check_parties

__all__ = ["SweepTask"]


class SweepTask(Task):
    divisible = True
    phi_range: tuple[float, float] = (0.0, 1.0)
    #: True where :meth:`sweep_coords` wrap around (a closed curve), so means are circular
    periodic_sweep: bool = False

    def n_params(self, R: int) -> int:
        return 2 * _check_parties(R) + 1

    def bounds(self, R: int) -> np.ndarray:
        R = _check_parties(R)
        return np.array([list(self.phi_range)] + [[0.0, 1.0]] * (2 * R))

    def canonical(self, raw, R: int, pin: tuple[int, float] | None = None,
                  shares=None) -> np.ndarray:
        """Valid offers from search points; ``pin=(i, d)`` sets dim(T_i) = d, ``shares`` (R,)
        sets every part's dim (normalised to sum to dim(T)) so only angle and order remain."""
        X = np.atleast_2d(np.asarray(raw, dtype=float)).copy()
        b = self.bounds(R)
        X = np.clip(X, b[:, 0], b[:, 1])
        w = X[:, 1:1 + R]
        if shares is not None:
            sh = np.maximum(np.asarray(shares, dtype=float), 0.0)
            if sh.shape != (R,) or not np.all(np.isfinite(sh)) or sh.sum() <= 0:
                raise ValueError(f"shares must be {R} finite non-negative numbers with a positive sum")
            f = np.broadcast_to(sh / sh.sum(), w.shape)
        elif pin is None:
            s = w.sum(axis=1, keepdims=True)
            f = np.where(s > 0, w / np.where(s > 0, s, 1.0), 1.0 / R)
        else:
            i, d = pin
            fi = np.clip(np.asarray(d, dtype=float) / self.total(), 0.0, 1.0)
            fi = np.broadcast_to(fi.reshape(-1, 1) if fi.ndim else fi, (len(X), 1))
            others = np.delete(np.arange(R), i)
            wo = w[:, others]
            so = wo.sum(axis=1, keepdims=True)
            fo = np.where(so > 0, wo / np.where(so > 0, so, 1.0), 1.0 / max(R - 1, 1)) * (1.0 - fi)
            f = np.empty_like(w)
            f[:, i] = fi[:, 0] if R > 1 else 1.0
            f[:, others] = fo
        X[:, 1:1 + R] = f
        return X

    def _check_constraints(self, x: np.ndarray, R: int) -> None:
        s = float(x[1:1 + R].sum())
        if abs(s - 1.0) > 1e-6:
            raise OfferError("constraint", f"{self.type} offer fractions f_1..f_R must sum to 1, got {s:.9g}")

    def dims(self, X, R: int) -> np.ndarray:
        X = np.atleast_2d(X)
        return X[:, 1:1 + R] * self.total()

    def order(self, X, R: int) -> np.ndarray:
        """``(pop, R)`` seats in sweep order."""
        X = np.atleast_2d(X)
        return np.argsort(X[:, 1 + R:1 + 2 * R], axis=1, kind="stable")

    def cumulative(self, X, R: int) -> np.ndarray:
        """``(pop, R + 1)`` cumulative fractions at the piece boundaries, in sweep order."""
        X = np.atleast_2d(X)
        f = np.take_along_axis(X[:, 1:1 + R], self.order(X, R), axis=1)
        c = np.concatenate([np.zeros((len(X), 1)), np.cumsum(f, axis=1)], axis=1)
        c[:, -1] = 1.0
        return c

    def sweep_coords(self, X) -> np.ndarray:
        """``(pop, M)`` position of every element along the sweep of each offer (its
        orientation ``phi`` only; the unit of the cuts). Public geometry, e.g. to order the
        pieces by where each robot's claims lie."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        return self._element_coords(X, 1)[0]

    @abstractmethod
    def _element_coords(self, X: np.ndarray, R: int) -> tuple[np.ndarray, np.ndarray]:
        """``coords (pop, M)`` of the elements along the sweep and the ``(pop, R - 1)`` inner
        cut positions in the same coordinate."""

    def labels(self, X, R: int) -> np.ndarray:
        X = np.ascontiguousarray(np.atleast_2d(X), dtype=float)
        key = (R, X.shape, X.tobytes())
        cache = getattr(self, "_label_cache", None)
        if cache is not None and cache[0] == key:        # same population asked twice in a row
            return cache[1]
        coords, cuts = self._element_coords(X, R)
        pos = (coords[:, :, None] >= cuts[:, None, :]).sum(axis=2)
        lab = np.take_along_axis(self.order(X, R), pos, axis=1)
        lab.setflags(write=False)
        self._label_cache = (key, lab)
        return lab

    def _travel(self, X: np.ndarray, R: int, i: int, position, points: np.ndarray,
                dist: np.ndarray | None = None) -> np.ndarray:
        """Distance (m) from ``position`` to the nearest element of part i; 0 for empty parts.

        ``dist`` (M,): the distances to the elements when not straight lines (e.g. around
        obstacles). A non-empty part too thin to hold an element falls back to the nearest
        element of the whole task (documented approximation, below one sample spacing in extent)."""
        d = np.hypot(points[:, 0] - position[0], points[:, 1] - position[1]) if dist is None else dist
        X = np.atleast_2d(X)
        coords, cuts = self._element_coords(X, R)          # part i only: between its two cuts
        p = np.argmax(self.order(X, R) == i, axis=1)
        edges = np.concatenate([np.full((len(X), 1), -np.inf), cuts, np.full((len(X), 1), np.inf)], axis=1)
        lo = np.take_along_axis(edges, p[:, None], 1)
        hi = np.take_along_axis(edges, p[:, None] + 1, 1)
        mine = np.where((coords >= lo) & (coords < hi), d[None, :], np.inf).min(axis=1)
        mine = np.where(np.isfinite(mine), mine, d.min())
        return np.where(self.dims(X, R)[:, i] > 0, mine, 0.0)
