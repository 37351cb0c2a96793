"""The abstract negotiable task: a real parameter array that splits one task among R robots.

Seed (slides "EAs as negotiators", Fig. 1): "All tasks can be defined by an array of real
numbers"; a split ``T(x) = {T1(x1), ..., TR(xR)}`` is disjoint and covers ``T``.

Modelling choices (the slides do not fix them):

- **An offer is a whole split.** As in Rubinstein's game, where the proposer says "p for me,
  1 - p for you", an offer ``x`` is the parameter array of a complete partition of the task
  into R parts, part ``i`` for the robot in seat ``i``. Disjointness and cover therefore hold
  for *every* offer by construction, and the agreed offer is the allocation. The part a robot
  gives itself in its own offer is its *claim*; counter-offers shrink the proposer's claim by
  δ and reduce its overlap with the others' claims.
- **Elements for overlaps.** Every task is discretised into weighted *elements* (area sample
  points, perimeter samples, objects, relays, points); the overlap of part ``i`` of offer X
  with part ``j`` of offer Y is the weight of the elements both give to those robots. For
  discrete tasks this is exact; for areas and arcs it is accurate to one sample spacing,
  while dims themselves are exact (see :mod:`negotiation.area`).
- **Deadline and horizon** (public). ``deadline_s`` is an optional hard limit (a part that
  takes longer is unacceptable); ``horizon_s`` is the mission horizon over which the value of
  work declines linearly to zero (:mod:`agents.utility`): what makes time matter, and so what
  turns each robot's private speed and position into a claim of its own size.
- **Search space vs offers.** ``search_bounds`` is the box an EA explores; ``canonical`` maps a
  search point to a valid offer (e.g. normalises area fractions), optionally *pinning* one
  seat's dim to a target so the shrinking rule dim(T(t)) = δ·dim(T(t-1)) holds exactly where
  the task is divisible. ``validate`` is what the protocol applies to offers on the wire.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np

from agents.utility import PartStats

__all__ = ["OfferError", "Task", "DiscreteTask"]


class OfferError(ValueError):
    """A malformed offer. ``code`` is one of shape, nonfinite, bounds, constraint."""

    def __init__(self, code: str, message: str) -> None:
        super().__init__(message)
        self.code = code


def _check_parties(R: int) -> int:
    if not isinstance(R, (int, np.integer)) or isinstance(R, bool) or R < 1:
        raise ValueError(f"number of robots must be an integer >= 1, got {R!r}")
    return int(R)


def _optional_positive(name: str, v: Any) -> float | None:
    if v is None:
        return None
    f = float(v)
    if not np.isfinite(f) or f <= 0:
        raise ValueError(f"{name} must be a finite positive number or None, got {v!r}")
    return f


class Task(ABC):
    """A task split among R robots by a real parameter array (see module docstring).

    Subclasses define the parameterisation; all array methods take a population ``X`` of
    shape ``(pop, n_params(R))`` and are vectorised over it.
    """

    type: ClassVar[str] = "task"
    #: True where offers are finite assignments that can be enumerated (complete search).
    discrete: ClassVar[bool] = False
    #: True where ``canonical(..., pin=...)`` makes the pinned seat's dim exact.
    divisible: ClassVar[bool] = False
    #: unit of dim(.) for reports
    dim_unit: ClassVar[str] = ""
    #: True where ``part_stats`` of a stack of offers gives every row bitwise the stats of that
    #: offer alone (elementwise arithmetic only: no matmul, einsum or sums whose order may depend
    #: on the stack). :func:`negotiation.negotiate`'s history then values all rounds' offers in
    #: one call; otherwise (the default, and the library's geometric tasks) round by round.
    rowwise_stats: ClassVar[bool] = False

    def __init__(self, *, deadline_s: float | None = None, horizon_s: float | None = None) -> None:
        self.deadline_s = _optional_positive("deadline_s", deadline_s)
        self.horizon_s = _optional_positive("horizon_s", horizon_s)

    # --- parameterisation -------------------------------------------------------------
    @abstractmethod
    def n_params(self, R: int) -> int:
        """Length of an offer for R robots."""

    @abstractmethod
    def bounds(self, R: int) -> np.ndarray:
        """``(n, 2)`` bounds of a valid offer."""

    def search_bounds(self, R: int) -> np.ndarray:
        """``(n, 2)`` box the search explores (mapped to offers by :meth:`canonical`)."""
        return self.bounds(R)

    def canonical(self, raw: np.ndarray, R: int, pin: tuple[int, float] | None = None,
                  shares=None) -> np.ndarray:
        """Map search points ``(pop, n)`` to valid offers. Divisible tasks honour ``pin=(i, d)``
        (dim of part i = d) and ``shares`` (R target dims); indivisible ones only clip."""
        if shares is not None and not self.divisible:
            raise ValueError(f"{self.type} is indivisible: shares cannot be imposed")
        return np.clip(np.asarray(raw, dtype=float), self.bounds(R)[:, 0], self.bounds(R)[:, 1])

    def validate(self, x, R: int) -> np.ndarray:
        """Return ``x`` as a float array if it is a valid offer for R robots, else raise
        :class:`OfferError` (wrong length, NaN/inf, out of bounds, broken task constraint)."""
        R = _check_parties(R)
        try:
            raw = np.asarray(x)
        except (TypeError, ValueError, OverflowError):  # ragged nesting, odd objects
            raise OfferError("shape", f"offer must be an array of numbers, got {type(x).__name__}") from None
        if raw.dtype.kind not in "iufO":  # bools, strings, complex, dates are not parameters
            raise OfferError("shape", f"offer must be an array of real numbers, got {raw.dtype} values")
        try:
            a = raw.astype(float)
        except OverflowError:                            # integers beyond float range
            raise OfferError("bounds", "offer has a value too large for a float") from None
        except (TypeError, ValueError):
            raise OfferError("shape", f"offer must be an array of numbers, got {type(x).__name__}") from None
        if raw.dtype.kind == "O" and any(isinstance(v, (bool, np.bool_, complex, str, bytes))
                                         for v in raw.reshape(-1)):
            raise OfferError("shape", "offer must be an array of real numbers, got a mix of types")
        n = self.n_params(R)
        if a.shape != (n,):
            raise OfferError("shape", f"{self.type} offer for {R} robots needs {n} parameters, got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise OfferError("nonfinite", f"offer has NaN or infinite values at {np.flatnonzero(~np.isfinite(a)).tolist()}")
        b = self.bounds(R)
        out = np.flatnonzero((a < b[:, 0]) | (a > b[:, 1]))
        if out.size:
            k = int(out[0])
            raise OfferError("bounds", f"offer parameter {k} = {a[k]} is outside [{b[k, 0]}, {b[k, 1]}]")
        self._check_constraints(a, R)
        return a

    def _check_constraints(self, x: np.ndarray, R: int) -> None:
        """Task-specific constraints beyond the bounds (raise OfferError('constraint', ...))."""

    # --- measures ---------------------------------------------------------------------
    @abstractmethod
    def total(self) -> float:
        """dim(T) of the whole task."""

    @abstractmethod
    def dims(self, X: np.ndarray, R: int) -> np.ndarray:
        """``(pop, R)`` dim of every part of every offer."""

    @property
    @abstractmethod
    def element_weights(self) -> np.ndarray:
        """``(M,)`` weight (in dim units) of each element."""

    @abstractmethod
    def labels(self, X: np.ndarray, R: int) -> np.ndarray:
        """``(pop, M)`` seat owning each element under each offer."""

    def overlap(self, X: np.ndarray, i: int, y: np.ndarray, j: int, R: int) -> np.ndarray:
        """``(pop,)`` dim of (part i of each offer in X) ∩ (part j of offer y)."""
        lx = self.labels(np.atleast_2d(X), R)
        ly = self.labels(np.atleast_2d(y), R)[0]
        both = (lx == i) & (ly == j)[None, :]
        return both.astype(float) @ self.element_weights

    @abstractmethod
    def part_stats(self, X: np.ndarray, R: int, i: int, position) -> PartStats:
        """Public description of part ``i`` of each offer for a robot starting at ``position``."""

    @abstractmethod
    def describe_part(self, x: np.ndarray, R: int, i: int) -> Any:
        """A JSON-able description of part i of offer x (for reports)."""

    def to_json(self) -> dict:
        """The task's public data (JSON-able)."""
        return {"type": self.type, "deadline_s": self.deadline_s, "horizon_s": self.horizon_s}


class DiscreteTask(Task):
    """A task made of indivisible items; an offer gives each item an owner seat.

    Offer ``x`` has one real per item in ``[0, R]``; the owner is ``min(floor(x_m), R - 1)``
    (a real-coded EA can search it; complete search enumerates owners ``k + 0.5``).
    """

    discrete = True
    #: subclasses set ``self._weights`` (M,)

    @property
    def n_items(self) -> int:
        return len(self._weights)

    @property
    def element_weights(self) -> np.ndarray:
        return self._weights

    def n_params(self, R: int) -> int:
        _check_parties(R)
        return self.n_items

    def bounds(self, R: int) -> np.ndarray:
        R = _check_parties(R)
        return np.tile([0.0, float(R)], (self.n_items, 1))

    def owners(self, X: np.ndarray, R: int) -> np.ndarray:
        """``(pop, M)`` owner seat of each item."""
        return np.clip(np.floor(np.atleast_2d(X)), 0, R - 1).astype(np.int64)

    def labels(self, X: np.ndarray, R: int) -> np.ndarray:
        return self.owners(X, R)

    def offer_from_owners(self, owners) -> np.ndarray:
        """The offer that gives item m to seat ``owners[m]``."""
        return np.asarray(owners, dtype=float) + 0.5

    def enumerate_offers(self, R: int, limit: int = 200_000) -> np.ndarray | None:
        """All ``R ** M`` offers (complete discrete search), or None when more than ``limit``."""
        M = self.n_items
        if R ** M > limit:
            return None
        grid = np.indices((R,) * M).reshape(M, -1).T if M else np.zeros((1, 0), int)
        return grid.astype(float) + 0.5

    def total(self) -> float:
        return float(self._weights.sum())

    def dims(self, X: np.ndarray, R: int) -> np.ndarray:
        own = self.owners(X, R)
        onehot = own[:, :, None] == np.arange(R)[None, None, :]
        return np.einsum("pmr,m->pr", onehot, self._weights)

    def describe_part(self, x: np.ndarray, R: int, i: int) -> list[int]:
        return np.flatnonzero(self.owners(x, R)[0] == i).tolist()
