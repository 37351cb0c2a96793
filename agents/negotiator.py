"""The built-in negotiator agent: the search level of the slides' Fig. 3 for one seat.

A :class:`Negotiator` knows its own :class:`~agents.robot.Robot` (private) and the public task;
it sees the others only through their offers. It can play any seat of the alternating-offers
protocol (:mod:`negotiation.protocol`), bilateral or multilateral:

- ``propose()`` — its next offer, a whole split (see :mod:`negotiation.task`). Its k-th own
  offer claims a part of dim ``δ^k · d0`` (the seed's dim(T(t)) = δ·dim(T(t−1))), where
  ``d0`` is the dim of its *ideal* part (the acceptable part of highest utility). Shrinking
  stops at a floor, dim(T) minus the others' first claims (known once all have offered):
  conceding further would hand the others more than they ever asked for, which they may be
  unable to do (our choice; the slides do not say what happens there). Among such
  splits the search maximises its own utility and minimises how much of every other seat's
  last claim falls outside that seat's part (which includes the overlap of the new claim with
  the others' claims) — "reducing the overlapping". For divisible tasks the rest of dim(T) is
  shared among the others in proportion to their *first* claims (public: they were offers),
  which reveal how much each is willing to take on; the search then only places the parts.
  For indivisible tasks the mismatch is the part of a seat's last claim it is not given plus,
  counted twice, the items given to it outside its *first* claim (its ideal set, which it can
  do; items outside it may break its hidden limits).
- ``respond(offer)`` — "evaluate offer (search!)": it searches for the best part it would
  claim at its *next* demand and accepts when the offered part is acceptable and worth at
  least that much (Rubinstein's concession rule: accept when offered at least what you would
  demand next). Once its demand is held at the floor it cannot concede in size any more, so
  it concedes in value: the threshold is multiplied by δ for every offer it made at the floor
  (otherwise two robots wanting the same indivisible item would deadlock). For indivisible
  tasks a proposer also penalises repeating an assignment it already offered (0.25 per time
  offered): an offer that was rejected says nothing about why (a missing skill, a payload), so
  it tries the next best assignment instead of insisting. A part of negative
  utility is never accepted (individual rationality): an unprofitable task ends without
  agreement.
- ``observe(offer, sender)`` — records the sender's claim (its own part in that offer).

**With a public horizon** (``task.horizon_s = H`` — every bundled config and mission
has one) the negotiator follows a *clock* instead, Rubinstein's δ read as the cost of delay:

- its k-th claim is the best part it finishes within ``h_k = H·δ^k`` (and its battery and the
  task's deadline): :meth:`claim_at`. Under the time-discounted value of :mod:`agents.utility`
  every unit finished before H adds value, so the claim is the *largest* part it can finish by
  ``h_k`` — for an area at coverage rate c and start delay τ, ``c·(h_k − τ)``: private speed,
  sensor width and distance set its size, and a faster twin never claims less. For a robot
  already at the task this is the seed's dim(T(t)) = δ·dim(T(t−1)); with travel it shrinks a
  little faster. The claim is searched with the EA over placements, the own dim solved per
  placement by secant steps on the robot's own time model.
- *divisible tasks*: claims are linear in the clock, ``r·(h − τ)``, so every seat's public
  offers put points on its claim line (:meth:`supply`, :meth:`_record_public`). Each offer gives
  every seat, the proposer included, its claim at the common clock ``h*`` at which the claims
  exactly fill the task (:meth:`_clocked_shares`) — equal finish times, the makespan optimum
  when the lines are right; a claim under 2 % of the task counts as none (a sliver costs its
  robot a whole trip). The others read ``h*`` off another seat's part through that seat's
  public line, so every offer adds a point to the proposer's line too. The EA only places the
  parts: own utility, own part no slower than the proposer's own best part of that size, the
  others' last claims kept inside their parts; it starts from the others' placements,
  re-ordered by where their claims lie. A capped claim (the whole task) is only a lower bound
  and stays off the lines. Before every seat has a line, the proposer claims its part and
  shares the rest in proportion to the others' first claims.
- *indivisible items*: the proposer keeps its claim, takes no more than it finishes by its
  clock (or the team's pace, once its clock is below it) and assigns the rest by least
  estimated makespan, another seat's time for a set estimated from its public claims that
  contain it (:meth:`_propose_discrete`); a responder also rejects a part that would take it
  longer than the team's *pace* (the clock at which the claims fill the task, :meth:`pace`),
  with 15 % of slack per own offer made below the pace.
- ``respond``: accept when the part is acceptable and worth at least the claim at its next
  clock (Rubinstein's rule, as above), never a non-empty part that earns nothing, and (areas,
  arcs) not a part placed much slower than its own best part of that size (3 % of slack per
  such refusal). A task that no robot profits from therefore ends at the round limit.

No seat reads another's capabilities: everything it knows of the others is their offers.

Search: a real-coded EA (:func:`evolution.ea.minimize`), warm-started from this agent's last
best points for the same purpose ("learning", slides 3.3), or, for discrete tasks small enough
(R^M <= ``enumerate_limit``), complete enumeration of all owner vectors (the slides' complete
discrete search for target points). For divisible tasks the claimed dim is exact (the task
pins it); for indivisible ones the search minimises a penalty for exceeding the target dim,
so the claim is the best part not above it.

Fitness (minimised; utilities scaled by the reward of the whole task, dims by dim(T)):
``−u/u_scale + w_mis·Σ_j mismatch_j / dim(T) + 10·[unacceptable]``, plus, for indivisible
tasks with a target dim, ``10·|dim − target| / dim(T) + [dim > target]``.

The task is used through its public methods only (``n_params``, ``search_bounds``,
``canonical``, ``labels``, ``element_weights``, ``dims``, ``part_stats``, ``total``,
``deadline_s``, ``divisible``, ``discrete``, ``enumerate_offers``); ``agents`` does not import
``negotiation``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agents.robot import Robot
from agents.utility import evaluate_part
from evolution.ea import EAConfig, minimize

__all__ = ["Negotiator", "NegotiatorConfig"]


@dataclass(frozen=True)
class NegotiatorConfig:
    """delta: demand (with a horizon: clock) shrink factor per own offer, in (0, 1); ea: settings
    of each offer search;
    claim_ea: settings of each claim search under a horizon (warm-started, so smaller);
    mismatch_weight: weight of the others' claim mismatch; enumerate_limit: largest number of
    discrete offers searched exhaustively; memory: warm-start points kept per search purpose."""

    delta: float = 0.7
    ea: EAConfig = field(default_factory=lambda: EAConfig(pop_size=14, generations=8, elite=2,
                                                         mutation_rate=0.3, mutation_sigma=0.1))
    claim_ea: EAConfig = field(default_factory=lambda: EAConfig(pop_size=10, generations=4, elite=2,
                                                               mutation_rate=0.3, mutation_sigma=0.1))
    mismatch_weight: float = 1.0
    enumerate_limit: int = 50_000
    memory: int = 4

    def __post_init__(self) -> None:
        if not (0.0 < self.delta < 1.0):
            raise ValueError(f"delta must be in (0, 1), got {self.delta}")
        if not (self.mismatch_weight >= 0 and np.isfinite(self.mismatch_weight)):
            raise ValueError(f"mismatch_weight must be finite and >= 0, got {self.mismatch_weight}")
        if int(self.enumerate_limit) < 0 or int(self.memory) < 1:
            raise ValueError("enumerate_limit must be >= 0 and memory >= 1")


class Negotiator:
    """One seat's EA negotiator (see module docstring).

    robot: this agent's private capabilities; task: the public task; seat: index in the
    negotiation (0 = starter); n_parties: R; rng: its own random generator.
    """

    def __init__(self, robot: Robot, task: Any, seat: int, n_parties: int, rng: np.random.Generator,
                 config: NegotiatorConfig | None = None) -> None:
        if not isinstance(robot, Robot):
            raise TypeError(f"robot must be an agents.Robot, got {type(robot).__name__}")
        if not (0 <= seat < n_parties):
            raise ValueError(f"seat must be in [0, {n_parties}), got {seat}")
        self.robot = robot
        self.task = task
        self.seat = int(seat)
        self.R = int(n_parties)
        self.rng = rng
        self.config = config if config is not None else NegotiatorConfig()
        self.name = robot.name
        self.k = 0                                   # own offers made so far
        self._stuck = 0                              # own offers held at the floor
        self._proposed: dict[bytes, tuple[np.ndarray, int]] = {}   # discrete: own offers made
        self.claims: dict[int, np.ndarray] = {}      # seat -> last offer from that seat
        self.first_claims: dict[int, float] = {}     # seat -> dim of its first claim
        self.first_offers: dict[int, np.ndarray] = {}  # seat -> its first offer
        self._memory: dict[str, np.ndarray] = {}
        self._desired: dict[tuple[int, float], tuple[float, np.ndarray | None]] = {}
        self._d0: float | None = None
        self._u_ideal = 1.0
        self._u_scale = self._reward_scale()
        self.searches = 0
        self.evaluations = 0
        self._candidates = None
        self.claim_dims: dict[int, list[float]] = {}  # seat -> dim of its own part in each offer
        self._own_claims: list[tuple[float, float]] = []  # (clock s, dim) of this seat's claims
        self.claim_masks: dict[int, list[tuple[float, np.ndarray]]] = {}  # discrete: (clock, set)
        self._claims_at: dict[float, tuple[np.ndarray | None, float, float]] = {}
        self._slope: float | None = None
        self._t_ideal: float | None = None
        self._ck = 0                                 # clock index of the next claim
        self._pace: float | None = None
        self._place_refused = 0
        self._public: dict[int, list[tuple[float, float]]] = {}  # seat -> public (clock, dim) points
        self._n_offers: dict[int, int] = {}          # seat -> offers seen from it
        if task.discrete:
            self._candidates = task.enumerate_offers(self.R, int(self.config.enumerate_limit))

    # ------------------------------------------------------------------ evaluation
    def _reward_scale(self) -> float:
        """Reward of the whole task for this seat: the utility scale of the search fitness."""
        task = self.task
        if task.divisible:
            full = task.canonical(np.zeros((1, task.n_params(self.R))), self.R, (self.seat, task.total()))
        else:
            full = task.offer_from_owners(np.full(task.n_params(self.R), self.seat))[None]
        st = task.part_stats(full, self.R, self.seat, self.robot.position)
        return max(float(np.asarray(st.reward)[0]), 1e-9)

    def evaluate(self, X, deadline_s: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(utility, feasible, dim) of this seat's part in each offer of X (pop, n); a
        ``deadline_s`` tighter than the task's own applies as an extra hard limit."""
        u, ok, dim, _ = self._evaluate(X, deadline_s)
        return u, ok, dim

    def _evaluate(self, X, deadline_s: float | None = None):
        X = np.atleast_2d(np.asarray(X, dtype=float))
        stats = self.task.part_stats(X, self.R, self.seat, self.robot.position)
        dl = self.task.deadline_s
        if deadline_s is not None:
            dl = deadline_s if dl is None else min(dl, deadline_s)
        ev = evaluate_part(self.robot, stats, dl, getattr(self.task, "horizon_s", None))
        return ev.utility, ev.feasible, np.asarray(stats.dim, dtype=float), ev.time_s

    def utility_of(self, offer) -> float:
        """Utility (value units) of this seat's part in ``offer``; -inf when unacceptable."""
        u, ok, _ = self.evaluate(offer)
        return float(u[0]) if ok[0] else -np.inf

    # ------------------------------------------------------------------ search
    def _shares(self, target: float) -> np.ndarray:
        """Dims of every part in this seat's next split: ``target`` for itself, the rest of
        dim(T) shared among the others in proportion to their first claims (an offer is public,
        and a first claim reveals what that robot is willing to take on); equal shares for seats
        that have not offered yet (their share is the mean of the known first claims)."""
        R, total = self.R, self.task.total()
        target = min(max(target, 0.0), total)
        first = np.full(R, np.nan)
        for j, d in self.first_claims.items():
            first[j] = d
        first[self.seat] = np.nan
        others = [j for j in range(R) if j != self.seat]
        known = first[others]
        fill = np.nanmean(known) if np.any(np.isfinite(known)) else 1.0
        wts = np.where(np.isfinite(known), known, fill)
        wts = np.maximum(wts, 0.0)
        if wts.sum() <= 0:
            wts = np.ones(len(others))
        sh = np.zeros(R)
        sh[self.seat] = target
        sh[others] = (total - target) * wts / wts.sum()
        return sh

    def _search(self, purpose: str, target: float | None, use_claims: bool, *, shares=None,
                deadline_s: float | None = None) -> tuple[np.ndarray, float]:
        """Best offer for ``purpose`` (EA or complete search): own utility (under the extra
        ``deadline_s``), the pinned ``target`` dim or the given ``shares``, and the mismatch
        with the others' claims (module docstring); returns (offer, fitness)."""
        task, R, cfg = self.task, self.R, self.config
        total = task.total()
        claims = [(j, y) for j, y in self.claims.items() if j != self.seat] if use_claims else []
        claim_masks = [(j, task.labels(y, R)[0] == j) for j, y in claims]
        claim_dims = [float(task.dims(y, R)[0, j]) for j, y in claims]
        first_masks = {j: task.labels(y, R)[0] == j for j, y in self.first_offers.items()} if use_claims else {}
        w = task.element_weights
        pin = None
        if shares is None and target is not None and task.divisible:   # given shares win
            if use_claims and R > 1 and total - target > 0:
                shares = self._shares(target)
            else:
                pin = (self.seat, target)

        def to_offer(raw):
            if not task.divisible:
                return np.atleast_2d(raw)
            return task.canonical(raw, R, pin, shares) if shares is not None else task.canonical(raw, R, pin)

        best_t = None                       # own part placed no worse than its own best of that size
        if shares is not None and self.clocked and task.divisible and self._own_claims and shares[self.seat] > 0:
            best_t = self._own_clock_for(float(shares[self.seat]))

        def fitness(raw):
            X = to_offer(raw)
            u, ok, dim, t = self._evaluate(X, deadline_s)
            f = -u / self._u_scale + np.where(ok, 0.0, 10.0)
            if best_t is not None:
                f = f + cfg.mismatch_weight * np.maximum(t - best_t, 0.0) / best_t
            if target is not None and not task.divisible:
                f = (f + 10.0 * np.abs(dim - target) / total
                     + np.where(dim > target + 1e-9 * total, 1.0, 0.0))
            if purpose == "propose" and task.discrete and self._proposed:
                own = task.labels(X, R)
                for prev, times in self._proposed.values():
                    f = f + 0.25 * times * np.all(own == prev[None, :], axis=1)
            if claim_masks:
                lab = task.labels(X, R)
                dims = task.dims(X, R)
                for (j, mask), dj in zip(claim_masks, claim_dims):
                    ov = ((lab == j) & mask[None, :]).astype(float) @ w
                    if task.divisible:       # dims are fixed: keep each claim inside its owner's part
                        f = f + cfg.mismatch_weight * (dj - ov) / total
                    else:                    # last claim not given + items outside its first claim
                        fm = first_masks.get(j)
                        outside = dims[:, j] - (((lab == j) & fm[None, :]).astype(float) @ w) if fm is not None else 0.0
                        f = f + cfg.mismatch_weight * (dj - ov + 2.0 * outside) / total
            return f

        extra = None
        if use_claims and task.divisible and claims:     # the others' own placements are good starts,
            extra = np.vstack([y for _, y in claims])    # and each re-ordered by where the claims lie
            if shares is not None and hasattr(task, "sweep_coords"):
                masks = dict(claim_masks)
                own = self._claims_at.get(self._own_claims[-1][0], (None,))[0] if self._own_claims else None
                if own is not None:
                    masks[self.seat] = task.labels(own, R)[0] == self.seat
                    extra = np.vstack([extra, own[None]])
                c = task.sweep_coords(extra)
                rows = []
                periodic = bool(getattr(task, "periodic_sweep", False))

                def where(cx, m):                   # weighted (circular, on a closed curve) mean
                    if not m.any():
                        return float(np.median(cx))
                    if not periodic:
                        return float((cx[m] * w[m]).sum() / w[m].sum())
                    a = 2 * np.pi * cx[m]
                    return float(np.mod(np.arctan2((w[m] * np.sin(a)).sum(), (w[m] * np.cos(a)).sum()) / (2 * np.pi), 1.0))

                for x, cx in zip(extra, c):
                    at = np.array([where(cx, masks[j]) if j in masks else float(np.median(cx)) for j in range(R)])
                    y = x.copy()
                    y[1 + R:1 + 2 * R] = (np.argsort(np.argsort(at, kind="stable"), kind="stable") + 0.5) / R
                    rows.append(y)
                extra = np.vstack([np.asarray(rows), extra])
        return self._minimize(purpose, fitness, to_offer, extra=extra)

    def _minimize(self, purpose: str, fitness, to_offer=np.atleast_2d, ea: EAConfig | None = None,
                  extra: np.ndarray | None = None):
        """Complete search over the enumerated discrete offers, else the EA warm-started from
        this purpose's memory; returns (offer, fitness)."""
        cfg = self.config
        self.searches += 1
        if self._candidates is not None:
            best_f, best = np.inf, None
            for s in range(0, len(self._candidates), 20_000):
                chunk = self._candidates[s:s + 20_000]
                f = fitness(chunk)
                i = int(np.argmin(f))
                if f[i] < best_f:
                    best_f, best = float(f[i]), chunk[i]
            self.evaluations += len(self._candidates)
            return np.asarray(best, dtype=float), best_f
        init = self._memory.get(purpose)
        if extra is not None:
            init = extra if init is None else np.vstack([init, extra])
            init = init[: (ea or cfg.ea).pop_size]
        res = minimize(fitness, self.task.search_bounds(self.R), self.rng, config=ea or cfg.ea, init=init)
        self.evaluations += res.evaluations
        order = np.argsort(res.fitness, kind="stable")[: cfg.memory]
        self._memory[purpose] = np.vstack([res.x[None], res.population[order]])[: cfg.memory]
        return to_offer(res.x[None])[0], res.f

    # ------------------------------------------------------------------ clocked claims
    @property
    def clocked(self) -> bool:
        """True when the task has a public horizon: claims follow the clock H·δ^k."""
        return getattr(self.task, "horizon_s", None) is not None

    def clock(self, k: int | None = None) -> float:
        """Seconds of work this seat's k-th own claim fits in (default: its next claim):
        ``H · δ^k`` — the horizon, discounted by δ for every offer it made (the cost of delay)."""
        k = self._next_index() if k is None else k
        return float(self.task.horizon_s) * self.config.delta ** k

    def _next_index(self) -> int:
        """Clock index of this seat's next claim."""
        return self._ck

    def ideal_time(self) -> float:
        """Finish time (s) of this robot's ideal part under the horizon: inf without an
        operating cost (every unit finished before H adds value, so a claim at clock h
        finishes at h), else the time of the best part found by search (0 if none pays)."""
        if self.robot.cost_per_s <= 0:
            return np.inf
        if self._t_ideal is None:
            x, _ = self._search("ideal", None, use_claims=False)
            u, ok, _, t = self._evaluate(x)
            self._t_ideal = float(t[0]) if ok[0] and u[0] > 0 else 0.0
        return self._t_ideal

    def _time_limit(self, h: float) -> float:
        lim = min(h, self.robot.endurance_s, self.ideal_time())
        if self.task.deadline_s is not None:
            lim = min(lim, self.task.deadline_s)
        return lim

    def claim_at(self, h: float) -> tuple[np.ndarray | None, float, float]:
        """(offer, utility, dim) of this seat's best part that it finishes within ``h`` seconds
        (and its battery and the task's deadline): its claim at clock ``h``. (None, 0, 0) when
        no such part pays."""
        key = float(h)
        if key in self._claims_at:
            return self._claims_at[key]
        lim = self._time_limit(h)
        if lim <= 0:
            self._claims_at[key] = (None, 0.0, 0.0)
            return self._claims_at[key]
        if self.task.divisible:
            x = self._claim_divisible(lim)
        else:
            x, _ = self._search("claim", None, use_claims=False, deadline_s=lim * (1 + 1e-9))
        u, ok, dim = self.evaluate(x, lim * (1 + 1e-6))
        out = (x, float(u[0]), float(dim[0])) if ok[0] and u[0] > 0 and dim[0] > 0 else (None, 0.0, 0.0)
        self._claims_at[key] = out
        return out

    def _claim_divisible(self, lim: float) -> np.ndarray:
        """EA over part placements; for each, the own dim whose time is ``lim`` (secant steps
        on this robot's own time model), so the search only places the part."""
        task, R, seat = self.task, self.R, self.seat
        total = task.total()
        guess = self._own_claims[-1][1] if self._own_claims and self._own_claims[-1][1] > 0 else total

        def time_of(raw, d):
            X = task.canonical(raw, R, (seat, d))
            return X, self._evaluate(X)[3]

        def solve(raw):
            raw = np.atleast_2d(raw)
            da = np.full(len(raw), guess)
            _, ta = time_of(raw, da)
            if self._slope is None:              # seconds per unit dim, from two sizes once
                _, tb = time_of(raw, 0.5 * da)
                ok = ta - tb > 1e-12
                self._slope = float(np.median(((ta - tb) / (0.5 * da))[ok])) if ok.any() else float(ta.max() / guess)
            slope = max(self._slope, 1e-12)
            d = np.clip(da + (lim - ta) / slope, 0.0, total)
            X, t = time_of(raw, d)
            d = np.clip(d - (t - lim) / slope, 0.0, total)
            X, t = time_of(raw, d)
            over = t > lim * (1 + 1e-9)
            if over.any():                       # travel grew with the part: back off the rest
                d = np.where(over, np.clip(d - (t - lim) / slope - 1e-9 * total, 0.0, total), d)
                X, t = time_of(raw, d)
            return X

        def fitness(raw):
            X = solve(raw)
            u, ok, _ = self.evaluate(X, lim * (1 + 1e-6))
            return -u / self._u_scale + np.where(ok, 0.0, 10.0)

        return self._minimize("claim", fitness, solve, self.config.claim_ea)[0]

    def supply(self, seat: int, h: float) -> float | None:
        """Estimated dim seat ``seat`` would claim at clock ``h``. A claim finishing by h has
        dim ``r·(h − τ)`` for a robot of rate r and start delay τ — linear in h — so for
        divisible tasks this is the line through the seat's last two points (:meth:`_line`):
        its own claims for this seat, the public points of its offers for the others
        (:meth:`_record_public`). For indivisible items, the step function of its claims (the
        claim at the largest clock not above h). None before it has offered."""
        total = self.task.total()
        if self.task.discrete:
            if seat == self.seat:
                hist = self._own_claims
            else:
                hist = [(self.clock(k), d) for k, d in enumerate(self.claim_dims.get(seat, []))]
            if not hist:
                return None
            at = [d for hm, d in hist if hm <= h * (1 + 1e-12)]     # a step function
            return float(max(at)) if at else float(hist[-1][1] * h / hist[-1][0])
        if seat == self.seat:
            return self._own_line(h)
        pts = [(hm, d) for hm, d in self._public.get(seat, []) if d < total * (1 - 1e-9)]
        return self._line(pts, h, total) if pts else None     # a capped claim is a lower bound only

    def _own_line(self, h: float) -> float | None:
        """This seat's own claim line: through its claims at its last clock and the next ones
        down the schedule (private, exact; computed as needed and cached — they are the claims
        it would make next anyway), skipping claims capped at the whole task."""
        if not self._own_claims:
            return None
        total = self.task.total()
        k0 = self._ck - 1
        pts = []
        for k in range(k0, k0 + 40):
            d = self.claim_at(self.clock(k))[2]
            if d < total * (1 - 1e-9):
                pts.append((self.clock(k), d))
            if len(pts) == 2 or (pts and d <= 0):
                break
        if not pts:
            return total
        return self._line(pts[::-1], h, total)

    @staticmethod
    def _line_params(hist, total: float):
        """(h0, d0, slope) of the line through the last two points of ``hist`` at distinct
        clocks below the cap (slope > 0), else the proportional line through the last point;
        None without points."""
        if not hist:
            return None
        hk, dk = hist[-1]
        for hp, dp in reversed(hist[:-1]):
            if abs(hp - hk) <= 0.02 * max(hp, hk):
                continue                    # points at (nearly) one clock say nothing of the slope
            if max(dp, dk) < total * (1 - 1e-9):
                slope = (dp - dk) / (hp - hk)
                if slope > 0:
                    return hk, dk, slope
            break
        return hk, dk, (dk / hk if hk > 0 else 0.0)

    def _line(self, hist, h: float, total: float) -> float | None:
        p = self._line_params(hist, total)
        if p is None:
            return None
        hk, dk, slope = p
        return float(np.clip(dk + slope * (h - hk), 0.0, total))

    def _own_clock_for(self, d: float) -> float | None:
        """The clock at which this seat's own claim line reaches dim ``d``: how long its own
        best part of that size takes (None without a line or beyond the horizon)."""
        top = self.clock(0)
        line = self._own_line(top)
        if line is None or line < d:
            return None
        lo, hi = 0.0, top
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if self._own_line(mid) < d else (lo, mid)
        return hi

    def _has_line(self, seat: int) -> bool:
        total = self.task.total()
        return any(d < total * (1 - 1e-9) for _, d in self._public.get(seat, []))

    def _record_public(self, offer, sender: int) -> None:
        """Add the public point of ``sender``'s offer to its line. Before every other seat has
        a point, a proposer's own part is its claim at its clock (``H·δ^k``, k = its offers so
        far). After that, every part of an offer is its seat's claim at one common clock
        ``h*`` (:meth:`_clocked_shares`), the others' from the same public lines every seat
        keeps, so ``h*`` is read off another seat's part through that seat's public line, and
        ``(h*, sender's part)`` is a point on the sender's line."""
        R, total = self.R, self.task.total()
        d = self.task.dims(np.atleast_2d(offer), R)[0]
        k = self._n_offers.get(sender, 0)
        self._n_offers[sender] = k + 1
        if not all(self._has_line(j) for j in range(R) if j != sender):
            self._public.setdefault(sender, []).append((self.clock(k), float(d[sender])))
            return
        best = None
        for j in range(R):
            if j == sender or not (0 < d[j] < total * (1 - 1e-9)):
                continue
            p = self._line_params([(hm, dm) for hm, dm in self._public[j] if dm < total * (1 - 1e-9)], total)
            if p is not None and p[2] > 0 and (best is None or d[j] > best[1]):
                best = (j, d[j], p)
        if best is None:
            return
        _, dj, (hk, dk, slope) = best
        hs = hk + (dj - dk) / slope
        if hs > 0:
            self._public.setdefault(sender, []).append((float(hs), float(d[sender])))

    #: a divisible claim below this share of the task counts as none: near its line's intercept a
    #: claim is unreliable, and a sliver costs its robot a whole trip (the issue allows a robot
    #: without work where the optimum gives it under 5 %)
    SLIVER = 0.02
    #: slack of the bottleneck test (indivisible items), per own offer made below the pace
    PACE_SLACK = 0.15
    #: slack of the placement test (areas, arcs), per placement refused
    PLACE_SLACK = 0.03

    def _share_at(self, seat: int, h: float) -> float:
        d = self.supply(seat, h)
        if d is None:
            return 0.0
        return d if (self.task.discrete or d >= self.SLIVER * self.task.total()) else 0.0

    def _fill_clock(self, h: float) -> float | None:
        """The common clock ``h*`` at which the claims (every seat's :meth:`supply`) exactly
        fill the task; None before every seat has offered."""
        R, total = self.R, self.task.total()
        if any(self.supply(j, h) is None for j in range(R)):
            return None

        def filled(hh: float) -> float:
            return float(sum(self._share_at(j, hh) for j in range(R)))

        lo, hi = 0.0, h
        while filled(hi) < total and hi < 1e6 * h:
            lo, hi = hi, 2.0 * hi
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if filled(mid) < total else (lo, mid)
        return hi

    def pace(self) -> float:
        """The team's pace for indivisible items as this seat sees it from the public claims:
        the fill clock (:meth:`_fill_clock`, where everybody's claim lines add up to the
        task) at its last claim's clock, frozen once its own clock has gone below it (claims
        made under the pace shrink towards nothing and no longer tell it). A part that would
        take this robot longer than the pace, with ``PACE_SLACK · (1 + n)`` of slack after n own
        offers below it, makes it the bottleneck, and it rejects it. The horizon before the
        claims are known."""
        if self._pace is not None:
            return self._pace
        if not self._own_claims:
            return float(self.task.horizon_s)
        h = self._own_claims[-1][0]
        hf = self._fill_clock(h)
        if hf is None:
            return float(self.task.horizon_s)
        if h < hf:
            self._pace = hf
        return hf

    def _clocked_shares(self, h: float, own: float) -> np.ndarray:
        """Dims of every part in this seat's offer at clock ``h`` (own claim ``own``): every
        seat's claim at the common clock ``h*`` at which the claims exactly fill the task —
        its own from its own claims, the others' estimated from their offers (:meth:`supply`).
        Equal finish times: the makespan optimum when the estimates are exact. A seat whose
        next claim is bigger (its clock is still above ``h*``) rejects, so agreement comes
        once every clock has passed ``h*``. Before every seat has offered, the others share
        the rest in proportion to their first claims (:meth:`_shares`)."""
        hs = self._fill_clock(h)
        if hs is None:
            return self._shares(own)
        v = np.array([self._share_at(j, hs) for j in range(self.R)], dtype=float)
        return v * self.task.total() / v.sum() if v.sum() > 0 else self._shares(own)

    def ideal_dim(self) -> float:
        """d0: dim of this robot's ideal (highest-utility acceptable) part; 0 if none pays.
        With a horizon: its claim at the full horizon H."""
        if self.clocked:
            return self.claim_at(self.clock(0))[2]
        if self._d0 is None:
            x, _ = self._search("ideal", None, use_claims=False)
            u, ok, dim = self.evaluate(x)
            if ok[0] and u[0] > 0:
                self._d0 = float(dim[0])
                self._u_ideal = float(u[0])      # the ideal part's utility (inspected by tests)
            else:
                self._d0 = 0.0
        return self._d0

    def floor_dim(self) -> float:
        """dim(T) minus the others' first claims, once every other seat has offered (else 0):
        below it the rest of the team would have to take more than it ever asked for."""
        others = [j for j in range(self.R) if j != self.seat]
        if self.clocked or not all(j in self.first_claims for j in others):
            return 0.0
        return max(self.task.total() - sum(self.first_claims[j] for j in others), 0.0)

    def demand(self, k: int | None = None) -> float:
        """The dim this seat claims in its k-th own offer (default: its next one):
        ``min(d0, max(δ^k · d0, floor_dim()))`` — the shrinking rule, stopped at the floor."""
        k = self.k if k is None else k
        if self.clocked:
            return self.claim_at(self.clock(k))[2]
        d0 = self.ideal_dim()
        return min(d0, max(self.config.delta ** k * d0, self.floor_dim()))

    def desired_utility(self) -> float:
        """Utility of the best part at its next demand (what it would claim next)."""
        if self.clocked:
            u = self.claim_at(self.clock())[1]
            return u * self.config.delta ** self._stuck if u > 0 else u
        k = self.k
        d = self.demand(k)
        key = (k, d)
        if key not in self._desired:
            if d <= 0:
                self._desired[key] = (0.0, None)
            else:
                x, _ = self._search("desired", d, use_claims=False)
                u, ok, _ = self.evaluate(x)
                self._desired[key] = (float(u[0]) if ok[0] else 0.0, x)
        u = self._desired[key][0]
        return u * self.config.delta ** self._stuck if u > 0 else u

    # ------------------------------------------------------------------ protocol side
    def join(self, task_info: dict | None = None) -> bool:
        """Accept to take part (the built-in agent always does)."""
        return True

    def observe(self, offer, sender: int) -> None:
        """Record a valid offer from seat ``sender``: its part in it is that seat's claim."""
        if sender != self.seat:
            x = np.asarray(offer, dtype=float).copy()
            self.claims[int(sender)] = x
            if self.clocked and self.task.divisible:
                self._record_public(x, int(sender))
            self.claim_dims.setdefault(int(sender), []).append(float(self.task.dims(x, self.R)[0, int(sender)]))
            if self.task.discrete and self.clocked:     # (clock, set) of each of its claims
                k = len(self.claim_dims[int(sender)]) - 1
                self.claim_masks.setdefault(int(sender), []).append(
                    (self.clock(k), self.task.labels(x, self.R)[0] == int(sender)))
            if int(sender) not in self.first_claims:
                self.first_claims[int(sender)] = float(self.task.dims(x, self.R)[0, int(sender)])
                self.first_offers[int(sender)] = x

    def propose(self) -> np.ndarray:
        """This seat's next offer (claim dim δ^k·d0, or its claim at clock H·δ^k), then k += 1."""
        if self.clocked:
            return self._propose_clocked()
        d = self.demand()
        if d > self.config.delta ** self.k * self.ideal_dim() * (1 + 1e-12):
            self._stuck += 1                         # held at the floor: concede in value instead
        x, _ = self._search("propose", d, use_claims=True)
        if self.task.discrete:
            lab = self.task.labels(x, self.R)[0]
            key = lab.tobytes()
            self._proposed[key] = (lab, self._proposed.get(key, (lab, 0))[1] + 1)
        self.k += 1
        self.claims[self.seat] = x.copy()
        return x

    def _propose_clocked(self) -> np.ndarray:
        i = self._next_index()
        self._ck = i + 1
        h = self.clock(i)
        if self.task.discrete and h < self.pace():
            self._stuck += 1                         # below the team's pace: concede in time too
        xc, _, d = self.claim_at(h)
        self._own_claims.append((h, d))
        task = self.task
        if task.divisible:
            x, _ = self._search("propose", None, use_claims=True, shares=self._clocked_shares(h, d))
            self._record_public(x, self.seat)
        else:
            x = self._propose_discrete(h, xc)
            lab = task.labels(x, self.R)[0]
            key = lab.tobytes()
            self._proposed[key] = (lab, self._proposed.get(key, (lab, 0))[1] + 1)
        self.k += 1
        self.claims[self.seat] = x.copy()
        return x

    def _propose_discrete(self, h: float, xc: np.ndarray | None) -> np.ndarray:
        """Offer at clock ``h`` for indivisible items: the assignment of least estimated
        makespan in which this seat keeps its claim and takes no more than it finishes by its
        clock, or by the team's pace once its clock is below it (the others record the part at
        its clock, so they then overrate its speed by up to pace / clock). Its own time is exact; another seat's
        time for a set ``S`` is estimated from its public claims: ``h_m · dim(S) / dim(S_m)``
        for the claims ``S_m ⊇ S`` (it said it finishes ``S_m`` within ``h_m``), the smallest
        such; ``2H`` for a set outside all its claims. Ties go to this seat's utility,
        then to offers not made before."""
        task, R, seat = self.task, self.R, self.seat
        total, w = task.total(), task.element_weights
        H = float(self.task.horizon_s)
        mine = task.labels(xc, R)[0] == seat if xc is not None else np.zeros(len(w), bool)
        others = [j for j in range(R) if j != seat]
        lim = self._time_limit(max(h, min(self.pace(), self.clock(0)))) * (1 + 1e-9)

        def fitness(X):
            X = np.atleast_2d(X)
            lab = task.labels(X, R)
            u, ok, _, t = self._evaluate(X, lim)            # no more than it finishes by its clock
            f = -0.1 * u / self._u_scale + np.where(ok, 0.0, 10.0)
            f = f + 10.0 * ((lab != seat) & mine[None, :]).astype(float) @ w / total
            mk = np.where(ok, t, 0.0)
            for j in others:
                lj = lab == j
                dj = lj.astype(float) @ w
                tj = np.where(dj > 0, 2.0 * H, 0.0)
                for hm, mask in self.claim_masks.get(j, []):
                    dm = float(mask @ w)
                    if dm <= 0:
                        continue
                    inside = ~(lj & ~mask[None, :]).any(axis=1)
                    tj = np.where(inside, np.minimum(tj, hm * dj / dm), tj)
                mk = np.maximum(mk, tj)
            f = f + mk / H
            for prev, times in self._proposed.values():
                f = f + 1e-3 * times * np.all(lab == prev[None, :], axis=1)
            return f

        return self._minimize("propose", fitness)[0]

    def respond(self, offer, sender: int) -> bool:
        """Accept ``offer`` (from seat ``sender``) when its part is acceptable and worth at least
        the utility of this seat's next demand (times δ^n after n offers held at the floor or
        below the pace); under a horizon also not a non-empty part that earns nothing, not an
        indivisible part over the pace (:meth:`pace`), and not a divisible part placed much
        slower than its own best part of that size (``PLACE_SLACK`` per such refusal)."""
        u = self.utility_of(offer)
        if not np.isfinite(u):
            return False
        tol = 1e-9 * self._u_scale
        if self.clocked and self.task.discrete:     # not the team's bottleneck
            t = float(self._evaluate(offer)[3][0])
            if t > self.pace() * (1 + self.PACE_SLACK * (1 + self._stuck)) * (1 + 1e-9):
                return False
        if self.clocked and self.task.divisible and self._own_claims:
            # placed where it serves me: no slower than my own best part of that size (the
            # clock at which my claim line reaches it), a step of slack per placement refused
            _, _, d, t = self._evaluate(offer)
            if d[0] > 0:
                hb = self._own_clock_for(float(d[0]))
                if hb is not None and t[0] > hb * (1 + self.PLACE_SLACK * (1 + self._place_refused)):
                    self._place_refused += 1
                    return False
        if self.clocked and u <= tol and float(self.evaluate(offer)[2][0]) > 0:
            return False                            # work that earns nothing is not a deal
        return bool(u >= -tol and u >= self.desired_utility() - tol)  # never a loss-making part
