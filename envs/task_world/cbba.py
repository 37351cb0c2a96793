"""The consensus-based bundle algorithm (CBBA) with time-discounted rewards.

Choi, Brunet & How, "Consensus-Based Decentralized Auctions for Robust Task Allocation",
IEEE Trans. Robotics 25(4), 2009. Each robot ``i`` keeps a *bundle* ``b_i`` (tasks in the order it
added them), a *path* ``p_i`` (the same tasks in the order it will do them), and its beliefs about
every task ``j``: the winning bid ``y_ij``, the winner ``z_ij`` (-1: none) and, per robot ``k``,
the time stamp ``s_ik`` of its latest information from ``k``. One *round* is:

1. **Bundle construction** (phase 1, Section IV-A, eqs. 3-4): while a task can be added, the robot
   computes for every task ``j`` not in its bundle the marginal score of inserting ``j`` at the
   best position of its path, ``c_ij = max_n S_i(p_i ⊕_n j) - S_i(p_i)``; it may bid where
   ``c_ij > y_ij`` (``h_ij``; an equal bid wins for the lower robot index), adds the best such task
   (eq. 4; ties: lowest task index, earliest position), and records ``y_ij = c_ij``, ``z_ij = i``.
2. **Consensus** (phase 2, Section IV-B): every robot sends ``(y, z, s)`` to its neighbours in the
   communication graph; each receiver applies the update / reset / leave rules of Table 1 of the
   paper task by task, then the time stamps (eq. 5: ``s_ik`` = now for a neighbour ``k``, else the
   newest a neighbour holds). Messages are processed against the senders' state at the start of
   the exchange (information moves one hop per round), in increasing sender index.
3. **Bundle release** (eqs. 6-7): from the first bundle task the robot has been outbid on, that task
   and every task it added after it leave its bundle and path; those later tasks it still believed
   it had won are reset (``y = 0``, ``z = -1``) since their bids assumed the lost task was done.

The run has *converged* when, after a bundle construction (after which no robot can bid on
anything more given what it knows), all robots of every connected component of the graph hold the
same winners and bids: that state is a fixed point of both phases. Theorem 1 of
the paper bounds the rounds by ``N_t · D`` (``N_t`` tasks, ``D`` the graph diameter) for a
connected graph and a score with *diminishing marginal gain* (DMG). A run that has not converged
after ``max_rounds`` consensus rounds stops with ``converged = False, reason = "round_limit"``; its
assignment is then made conflict-free by keeping each multiply claimed task with its highest bidder
(``conflicts`` counts them).

**Score** (Section V, time-discounted reward): ``S_i(p) = Σ_{j∈p} c_j · λ^(t_ij(p) / τ)`` where
``t_ij(p)`` is the time (s) at which robot ``i`` *finishes* task ``j`` along path ``p``: travel
from its start (or the end of the previous task) at its speed, plus the task's work time. With
``β = ln(1/λ) / τ`` the marginal of inserting ``j`` at position ``n`` is (vectorised over all
``n`` and ``j``) ``c_j e^{-β t_j} - (1 - e^{-β Δ}) Σ_{k≥n} c_k e^{-β t_k}``, ``Δ`` the delay the
insertion causes to the tasks after it. The paper's convergence proof needs DMG (a task's
marginal never grows as the path grows); with travel between tasks, best-insertion marginals of
this score can break it for some geometries (a numerical check on random points in the plane finds
a larger marginal for a superset path in about one case in ten). So bids are *warped* to be
non-increasing along the bundle, ``y = min(c_ij, y_last)`` (Johnson, Ponda, Choi & How 2010,
"Improving the efficiency of a decentralized tasking algorithm for UAV teams with asynchronous
communications"), which restores the property the proof uses; where the greedy marginals already
decrease, it changes nothing. The task chosen is still the one of largest true marginal. A robot never bids on a task it cannot do (``can``) or whose insertion would make its
path end later than its time budget (battery / power, s).

**Defaults.** ``λ = 0.95`` per ``τ = T_max / 10`` (``T_max``: the mission's time limit;
``DEFAULT_TAU_S = 40 s`` for the mission kind's default 400 s): a task finished at the deadline
keeps ``0.95^10 ≈ 60 %`` of its value. The discount is gentle on purpose: to first order the score
is ``Σ c_j − β Σ c_j t_j``, i.e. the robots trade value-weighted finish times (which spreads the
work over the team rather than letting the nearest robot take everything), while the total value
still dominates so no doable task is left out because it is late. ``λ = 1`` is allowed (no time
preference: every marginal is ``c_j`` and ties go to the lowest robot index).

Units: metres, seconds, value units. Deterministic: no randomness, ties by robot then task index.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["CBBAResult", "cbba", "check_discount", "graph_diameter", "default_tau_s", "DEFAULT_LAMBDA", "DEFAULT_TAU_S"]

DEFAULT_LAMBDA = 0.95
DEFAULT_TAU_S = 40.0


def default_tau_s(max_time_s: float) -> float:
    """The default discount time scale τ (s) for a mission limited to ``max_time_s``: T_max / 10."""
    if not (np.isfinite(max_time_s) and max_time_s > 0):
        raise ValueError(f"max_time_s must be a finite number > 0, got {max_time_s!r}")
    return float(max_time_s) / 10.0


@dataclass
class CBBAResult:
    """paths[i]: robot i's tasks in execution order; bundles[i]: in the order it added them;
    finish_s[i]: its finish time (s) at each path task; winner (M,): robot per task, -1 none;
    bid (M,): the winning bids; score: Σ over robots of S_i(p_i); rounds: consensus rounds;
    messages: (y, z, s) messages sent (one per directed edge per round); reason: "converged" or
    "round_limit"; conflicts: tasks claimed by more than one robot when the run stopped."""

    paths: list[list[int]]
    bundles: list[list[int]]
    finish_s: list[np.ndarray]
    winner: np.ndarray
    bid: np.ndarray
    score: float
    rounds: int
    messages: int
    converged: bool
    reason: str
    conflicts: int = 0
    unassigned: list[int] = field(default_factory=list)

    @property
    def makespan_s(self) -> float:
        """Latest planned finish time over the robots, s (0 with nothing assigned)."""
        return max((float(t[-1]) for t in self.finish_s if len(t)), default=0.0)


def check_discount(lam: float, tau_s: float) -> None:
    """ValueError unless λ is in (0, 1] and τ (s) is finite and > 0."""
    if isinstance(lam, bool) or not (isinstance(lam, (int, float, np.floating)) and 0.0 < lam <= 1.0):
        raise ValueError(f"lam (the CBBA discount λ per τ) must be in (0, 1], got {lam!r}")
    if isinstance(tau_s, bool) or not (isinstance(tau_s, (int, float, np.floating)) and np.isfinite(tau_s)
                                       and tau_s > 0):
        raise ValueError(f"tau_s (the CBBA discount time scale τ, s) must be a finite number > 0, got {tau_s!r}")


def graph_diameter(adjacency) -> float:
    """Longest shortest path (hops) of the graph ``adjacency`` (R, R); inf if not connected."""
    A = _check_adjacency(adjacency, len(np.asarray(adjacency)))
    R = len(A)
    worst = 0
    for s in range(R):
        dist = np.full(R, -1)
        dist[s] = 0
        frontier = [s]
        while frontier:
            nxt = []
            for u in frontier:
                for v in np.flatnonzero(A[u]):
                    if dist[v] < 0:
                        dist[v] = dist[u] + 1
                        nxt.append(int(v))
            frontier = nxt
        if (dist < 0).any():
            return float("inf")
        worst = max(worst, int(dist.max()))
    return float(worst)


def _check_adjacency(adjacency, R: int) -> np.ndarray:
    A = np.asarray(adjacency)
    if A.shape != (R, R):
        raise ValueError(f"adjacency must be a ({R}, {R}) matrix of 0/1, got shape {A.shape}")
    if not np.isin(A, (0, 1)).all():
        raise ValueError("adjacency must hold only 0/1 (or False/True) entries")
    A = A.astype(bool).copy()
    np.fill_diagonal(A, False)
    return A


def _components(A: np.ndarray) -> np.ndarray:
    R = len(A)
    label = np.full(R, -1)
    for s in range(R):
        if label[s] >= 0:
            continue
        label[s] = s
        stack = [s]
        while stack:
            u = stack.pop()
            for v in np.flatnonzero(A[u] | A[:, u]):
                if label[v] < 0:
                    label[v] = s
                    stack.append(int(v))
    return label


def cbba(values, start_m, between_m, speed, work_s, *, tau_s: float, lam: float = DEFAULT_LAMBDA,
         can=None, budget_s=None, adjacency=None, max_rounds: int = 200,
         max_bundle: int | None = None) -> CBBAResult:
    """Allocate M tasks among R robots by CBBA (see the module docstring for the algorithm).

    values (M,): task rewards ``c_j``; start_m (R, M): distance (m) from robot i's start to where
    task j begins; between_m (M, M): distance (m) from where task a ends to where task b begins;
    speed (R,): m/s; work_s (R, M): time robot i spends on task j once there, s; tau_s: discount
    time scale τ, s (> 0); lam: discount λ per τ, in (0, 1]; can (R, M) bool: robot i may take
    task j (default all); budget_s (R,): latest finish time of a robot's whole path, s (battery /
    power; default inf); adjacency (R, R) 0/1: the communication graph (default: everyone talks to
    everyone); max_rounds: consensus rounds before giving up (>= 1); max_bundle: the paper's bundle
    limit ``L_t`` (default M)."""
    c = np.asarray(values, float).reshape(-1)
    M = len(c)
    speed = np.asarray(speed, float).reshape(-1)
    R = len(speed)
    check_discount(lam, tau_s)
    if not (isinstance(max_rounds, (int, np.integer)) and max_rounds >= 1):
        raise ValueError(f"max_rounds must be an integer >= 1, got {max_rounds!r}")
    if R < 1:
        raise ValueError("cbba needs at least one robot (speed has no entries)")
    if not (np.isfinite(speed).all() and (speed > 0).all()):
        raise ValueError(f"speed must be finite and > 0 (m/s), got {speed.tolist()}")
    if not (np.isfinite(c).all() and (c >= 0).all()):
        raise ValueError("values must be finite and >= 0")
    start_m = np.asarray(start_m, float).reshape(R, M)
    between_m = np.asarray(between_m, float).reshape(M, M)
    work_s = np.asarray(work_s, float).reshape(R, M)
    can = np.ones((R, M), bool) if can is None else np.asarray(can, bool).reshape(R, M).copy()
    for name, arr in (("start_m", start_m), ("between_m", between_m), ("work_s", work_s)):
        if (np.nan_to_num(arr, posinf=0.0) < 0).any() or np.isnan(arr).any():
            raise ValueError(f"{name} must be >= 0 (inf allowed for unreachable), got negative or NaN entries")
    can &= np.isfinite(start_m) & np.isfinite(work_s)
    budget = np.full(R, np.inf) if budget_s is None else np.asarray(budget_s, float).reshape(R)
    A = np.ones((R, R), bool) if adjacency is None else _check_adjacency(adjacency, R)
    np.fill_diagonal(A, False)
    L_t = M if max_bundle is None else int(max_bundle)
    if L_t < 1 and M:
        raise ValueError(f"max_bundle must be >= 1, got {max_bundle!r}")
    beta = -np.log(lam) / float(tau_s)
    tol = 1e-12 * max(1.0, float(c.max()) if M else 1.0)
    start_m = np.where(np.isfinite(start_m), start_m, 0.0)       # (those tasks are excluded via can)
    work_s = np.where(np.isfinite(work_s), work_s, 0.0)

    y = np.zeros((R, M))
    z = np.full((R, M), -1, np.int64)
    s = np.zeros((R, R))
    bundles: list[list[int]] = [[] for _ in range(R)]
    bundle_bid: list[list[float]] = [[] for _ in range(R)]
    paths: list[list[int]] = [[] for _ in range(R)]

    def times(i: int, path: list[int]) -> np.ndarray:
        """Finish time (s) of robot i at each task of ``path``."""
        if not path:
            return np.zeros(0)
        p = np.asarray(path)
        legs = np.concatenate([[start_m[i, p[0]]], between_m[p[:-1], p[1:]]]) / speed[i]
        return np.cumsum(legs + work_s[i, p])

    def marginals(i: int) -> tuple[np.ndarray, np.ndarray]:
        """(c_ij (M,), best insertion position (M,)): eq. 3 for every task at once; -inf where
        robot i may not or cannot take j."""
        p = np.asarray(paths[i], np.int64)
        L = len(p)
        t = times(i, paths[i])
        t_prev = np.concatenate([[0.0], t])                                      # (L+1,)
        d_in = np.vstack([start_m[i][None, :], between_m[p]]) / speed[i]         # (L+1, M) from prev(n)
        t_j = t_prev[:, None] + d_in + work_s[i][None, :]                       # finish at j if put at n
        finish = t_j.copy()
        delta = np.zeros_like(t_j)
        if L:
            d_out = between_m[:, p].T / speed[i]                                 # (L, M): j -> p[n]
            d_pn = np.concatenate([[start_m[i, p[0]]], between_m[p[:-1], p[1:]]]) / speed[i]
            delta[:L] = np.maximum(d_in[:L] + work_s[i][None, :] + d_out - d_pn[:, None], 0.0)
            finish[:L] = t[-1] + delta[:L]
        ok = can[i][None, :] & np.isfinite(finish) & (finish <= budget[i] * (1 + 1e-12))
        t_j, delta = np.where(ok, t_j, 0.0), np.where(ok, delta, 0.0)
        gain = c[None, :] * np.exp(-beta * t_j)
        if L:
            tail = np.cumsum((c[p] * np.exp(-beta * t))[::-1])[::-1]             # Σ_{k>=n} c_k e^{-β t_k}
            gain[:L] -= (1.0 - np.exp(-beta * delta[:L])) * tail[:, None]
        gain = np.where(ok, gain, -np.inf)
        gain[:, p] = -np.inf
        pos = np.argmax(gain, axis=0)
        return gain[pos, np.arange(M)], pos

    def eligible(i: int, bid: np.ndarray) -> np.ndarray:
        """h_ij: robot i's bid beats its current belief about j (equal bids: lower robot wins)."""
        tie = (np.abs(bid - y[i]) <= tol) & (z[i] > i)
        return np.isfinite(bid) & (bid > tol) & ((bid > y[i] + tol) | tie)

    def build(i: int) -> None:
        """Phase 1 for robot i (eqs. 3-4, warped bids)."""
        while len(bundles[i]) < L_t:
            gain, pos = marginals(i)
            last = bundle_bid[i][-1] if bundle_bid[i] else np.inf
            bid = np.minimum(gain, last)
            h = eligible(i, bid)
            if not h.any():
                break
            j = int(np.argmax(np.where(h, gain, -np.inf)))
            bundles[i].append(j)
            bundle_bid[i].append(float(bid[j]))
            paths[i].insert(int(pos[j]), j)
            y[i, j], z[i, j] = bid[j], i

    def receive(i: int, k: int, yk: np.ndarray, zk: np.ndarray, sk: np.ndarray) -> None:
        """Table 1 of the paper: receiver i, sender k, for every task at once."""
        yi, zi, si = y[i], z[i], s[i]

        def stamp(st, who):
            return np.where(who >= 0, st[np.clip(who, 0, None)], -np.inf)

        newer_m = stamp(sk, zk) > stamp(si, zk)          # sender's news on its winner m is newer
        older_m = stamp(si, zk) > stamp(sk, zk)
        newer_n = stamp(sk, zi) > stamp(si, zi)          # sender's news on receiver's winner n is newer
        better = (yk > yi + tol) | ((np.abs(yk - yi) <= tol) & (zk < zi))
        A_, B_, D_ = zk == k, zk == i, zk < 0
        C_ = ~(A_ | B_ | D_)
        ci, ck, cn = zi == i, zi == k, zi < 0
        co = ~(ci | ck | cn)
        same = zi == zk
        upd = ((A_ & ci & better) | (A_ & ck) | (A_ & cn) | (A_ & co & (newer_n | better))
               | (C_ & ci & newer_m & better) | (C_ & ck & newer_m) | (C_ & co & same & newer_m)
               | (C_ & co & ~same & newer_m & (newer_n | better)) | (C_ & cn & newer_m)
               | (D_ & ck) | (D_ & co & newer_n))
        rst = ((B_ & ck) | (B_ & co & newer_n) | (C_ & ck & ~newer_m)
               | (C_ & co & ~same & ~(newer_m & (newer_n | better)) & newer_n & older_m))
        y[i] = np.where(upd, yk, np.where(rst, 0.0, yi))
        z[i] = np.where(upd, zk, np.where(rst, -1, zi))

    def release(i: int) -> None:
        """Eqs. 6-7: drop the first outbid bundle task and everything added after it."""
        b = bundles[i]
        lost = next((n for n, j in enumerate(b) if z[i, j] != i), None)
        if lost is None:
            return
        for j in b[lost + 1:]:
            if z[i, j] == i:
                y[i, j], z[i, j] = 0.0, -1
        gone = set(b[lost:])
        bundles[i] = b[:lost]
        bundle_bid[i] = bundle_bid[i][:lost]
        paths[i] = [j for j in paths[i] if j not in gone]

    comp = _components(A)

    def agreed() -> bool:
        for g in np.unique(comp):
            members = np.flatnonzero(comp == g)
            if not ((z[members] == z[members[0]]).all() and (np.abs(y[members] - y[members[0]]) <= tol).all()):
                return False
        return True

    edges = int(A.sum())
    rounds = 0
    converged = False
    while True:
        for i in range(R):
            build(i)
        if agreed():        # nobody can bid on anything more and everyone holds the same beliefs
            converged = True
            break
        if rounds >= max_rounds:
            break
        rounds += 1
        y0, z0, s0 = y.copy(), z.copy(), s.copy()
        for i in range(R):
            for k in np.flatnonzero(A[:, i]):            # k sends to i
                receive(i, int(k), y0[k], z0[k], s0[k])
                s[i] = np.maximum(s[i], s0[k])
                s[i, k] = rounds
            s[i, i] = rounds
        for i in range(R):
            release(i)

    # the assignment: each task with the robot that has it in its path; conflicts (only possible
    # when the round limit stopped the run) go to the highest own bid, ties to the lower index
    winner = np.full(M, -1, np.int64)
    bid = np.zeros(M)
    conflicts = 0
    for j in range(M):
        claim = [i for i in range(R) if j in paths[i]]
        if len(claim) > 1:
            conflicts += 1
        if claim:
            w = max(claim, key=lambda i: (y[i, j], -i))
            winner[j], bid[j] = w, y[w, j]
    final = [[j for j in paths[i] if winner[j] == i] for i in range(R)]
    final_bundles = [[j for j in bundles[i] if winner[j] == i] for i in range(R)]
    finish = [times(i, final[i]) for i in range(R)]
    score = float(sum((c[final[i]] * np.exp(-beta * finish[i])).sum() for i in range(R)))
    doable = np.flatnonzero(can.any(axis=0) & (winner < 0))
    return CBBAResult(paths=final, bundles=final_bundles, finish_s=finish, winner=winner, bid=bid, score=score,
                      rounds=rounds, messages=rounds * edges, converged=converged,
                      reason="converged" if converged else "round_limit", conflicts=conflicts,
                      unassigned=[int(j) for j in doable])
