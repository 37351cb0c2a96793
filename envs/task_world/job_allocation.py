"""Who does which job of a team mission: the negotiation and the baselines, on the same prices.

Every method splits the mission *phase by phase* (by default the job kinds in the order survey,
inspect, pick, carry); a robot starts a phase where its jobs of the previous phase leave it, at
the time it expects to be done with them. Every method prices a bundle of jobs the same way —
each robot's own :func:`agents.utility.evaluate_part` of a :class:`negotiation.JobsTask` part,
from its own capabilities (speed, terrain, footprint, payload, measured skill figures:
``uses · time_per_use / success_rate``) — so they differ only in how they search:

- ``negotiation`` — the alternating-offers protocol (:func:`negotiation.negotiate`) with the
  task's public horizon; a phase without agreement falls back on giving each job to the robot
  that prices it lowest alone (flagged ``fallback``);
- ``auction`` — sequential single-item auction (Koenig et al., "The power of sequential
  single-item auctions for agent coordination", AAAI 2006, with the MiniMax team objective):
  each round every robot bids, for every unassigned job, the time it would finish its whole
  bundle with that job added; the lowest bid wins; repeat until every job is assigned;
- ``cbba`` — the consensus-based bundle algorithm (:mod:`envs.task_world.cbba`) with each
  robot's travel, work time and feasibility from the same prices; everyone in radio range;
- ``centralized`` — a planner that knows every robot's figures and, per phase, searches every
  assignment (up to 4096, else the auction's) for the lowest expected phase makespan, ties by
  total time: the omniscient reference, not a peer;
- any method with ``ignore_skills`` — the allocator prices every robot as if it had every skill,
  free and certain (the ablation ``skills_ignored`` uses the negotiation so).

Jobs that no robot can do (:func:`refusal` for every robot) are not allocated; they come back
in ``unassignable`` with each robot's reason.
"""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np

from agents.capabilities import skill_blind
from agents.utility import evaluate_part
from envs.task_world.cbba import cbba

__all__ = ["JOB_METHODS", "allocate_jobs", "refusal", "bundle_evaluation", "bundle_times"]

JOB_METHODS = ("negotiation", "auction", "cbba", "centralized")
_EXHAUSTIVE = 4096


def refusal(robot, job: dict, *, ignore_skills: bool = False) -> str | None:
    """Why ``robot`` (an :class:`agents.Robot`) cannot do ``job`` (a :class:`negotiation.JobsTask`
    job) alone, None when it can; skills unchecked when ignored.

    The reason is the negotiation's own: :attr:`agents.utility.Evaluation.reason` of the job
    priced for ``robot`` (or :func:`agents.capabilities.skill_blind` of it; rough terrain, footprint sensor, payload,
    skill, then energy), so the allocation and this text cannot disagree."""
    from negotiation import JobsTask
    from negotiation.jobs import JOB_KEYS

    task = JobsTask([{k: v for k, v in job.items() if k in JOB_KEYS}])
    priced = skill_blind(robot) if ignore_skills else robot
    ev = bundle_evaluation(task, priced, np.ones((1, 1), bool), robot.position)
    return ev.reason[0]


def bundle_evaluation(task, robot, owned: np.ndarray, position):
    """The :class:`agents.utility.Evaluation` of ``robot`` doing each row of ``owned`` (pop, M)
    boolean bundles of ``task`` (a :class:`negotiation.JobsTask`) from ``position`` (m)."""
    owned = np.atleast_2d(np.asarray(owned, bool))
    X = np.where(owned, 0.5, 1.5)
    return evaluate_part(robot, task.part_stats(X, 2, 0, tuple(position)), None)


def bundle_times(task, robot, owned: np.ndarray, position) -> tuple[np.ndarray, np.ndarray]:
    """Expected time (s) and acceptability of ``robot`` doing each row of ``owned`` (pop, M)
    boolean bundles of ``task`` (a :class:`negotiation.JobsTask`) from ``position`` (m)."""
    owned = np.atleast_2d(np.asarray(owned, bool))
    ev = bundle_evaluation(task, robot, owned, position)
    return np.where(owned.any(axis=1), ev.time_s, 0.0), ev.feasible


def _order(task, own: np.ndarray, position) -> list[int]:
    _, rank = task.tour(own[None, :], position)
    idx = np.flatnonzero(own)
    return [int(m) for m in idx[np.argsort(rank[0][idx])]]


def _negotiate(task, robots, positions, rng, max_rounds) -> tuple[np.ndarray, dict]:
    from negotiation import negotiate

    R, M = len(robots), task.n_items
    if R == 1:
        return np.zeros(M, np.int64), {"agreed": True, "rounds": 0, "fallback": False}
    placed = [replace(r, position=tuple(positions[k])) for k, r in enumerate(robots)]
    res = negotiate(task, placed, rng=rng, max_rounds=max_rounds)
    if res.agreed:
        return task.owners(res.offer, R)[0], {"agreed": True, "rounds": int(res.rounds), "fallback": False}
    alone = np.full((R, M), np.inf)
    for k, r in enumerate(placed):
        t, ok = bundle_times(task, r, np.eye(M, dtype=bool), positions[k])
        alone[k] = np.where(ok, t, np.inf)
    return np.argmin(alone, axis=0), {"agreed": False, "rounds": int(res.rounds), "fallback": True}


def _auction(task, robots, positions, t0) -> tuple[np.ndarray, dict]:
    R, M = len(robots), task.n_items
    owner = np.full(M, -1, np.int64)
    rounds = 0
    while (owner < 0).any():
        rounds += 1
        left = np.flatnonzero(owner < 0)
        bids = np.full((R, len(left)), np.inf)
        for k, r in enumerate(robots):
            base = owner == k
            trial = np.repeat(base[None, :], len(left), axis=0)
            trial[np.arange(len(left)), left] = True
            t, ok = bundle_times(task, r, trial, positions[k])
            bids[k] = np.where(ok, t0[k] + t, np.inf)
        if not np.isfinite(bids).any():
            break
        k, m = np.unravel_index(int(np.argmin(bids)), bids.shape)
        owner[left[m]] = k
    return owner, {"agreed": True, "rounds": rounds, "fallback": False}


def _cbba(task, robots, positions, tau_s, lam, max_rounds) -> tuple[np.ndarray, dict]:
    R, M = len(robots), task.n_items
    entry, exit_ = task.entry, task.exit
    start = np.array([np.hypot(*(entry - np.asarray(p, float)).T) for p in positions]).reshape(R, M)
    between = np.hypot(*(exit_[:, None, :] - entry[None, :, :]).transpose(2, 0, 1))
    work = np.zeros((R, M))
    can = np.zeros((R, M), bool)
    for k, r in enumerate(robots):
        for m in range(M):
            own = np.zeros(M, bool)
            own[m] = True
            t, ok = bundle_times(task, r, own, entry[m])       # at the job: its work time alone
            work[k, m], can[k, m] = t[0], ok[0]
    res = cbba(task.value, start, between, [r.speed for r in robots], work, can=can, tau_s=tau_s, lam=lam,
               max_rounds=max_rounds)
    owner = np.asarray(res.winner, np.int64)
    return owner, {"agreed": bool(res.converged), "rounds": int(res.rounds), "fallback": False}


def _centralized(task, robots, positions, t0) -> tuple[np.ndarray, dict]:
    R, M = len(robots), task.n_items
    if R ** M > _EXHAUSTIVE:
        return _auction(task, robots, positions, t0)
    combos = np.array(list(itertools.product(range(R), repeat=M)), np.int64).reshape(-1, M)
    finish = np.zeros((len(combos), R))
    for k, r in enumerate(robots):
        own = combos == k
        t, ok = bundle_times(task, r, own, positions[k])
        finish[:, k] = np.where(ok, np.where(own.any(axis=1), t0[k] + t, t0[k]), np.inf)
    key = finish.max(axis=1) + 1e-6 * finish.sum(axis=1)
    best = int(np.argmin(key))
    if not np.isfinite(key[best]):
        return _auction(task, robots, positions, t0)
    return combos[best], {"agreed": True, "rounds": int(len(combos)), "fallback": False}


def allocate_jobs(method: str, jobs: list[dict], phases: list[list[str]], robots, positions, *, rng,
                  horizon_s: float | None = None, max_rounds: int = 200, cbba_lambda: float = 0.95,
                  cbba_tau_s: float = 60.0, start_s=None) -> tuple[dict[str, list[str]], list[str], list[dict]]:
    """Split ``jobs`` (JobsTask job dicts) among ``robots`` (:class:`agents.robot.Robot`, the
    allocator's view of each) with ``method``, phase by phase; ``positions``: where each robot
    starts (m), ``start_s``: when (s, default 0). Returns robot name -> job names in work order,
    the jobs nobody can do, and one info record per phase."""
    from negotiation import JobsTask

    if method not in JOB_METHODS:
        raise ValueError(f"unknown allocation method {method!r}; allowed: {', '.join(JOB_METHODS)}")
    keys = ("kind", "at", "to", "area_m2", "uses", "mass", "terrain", "value", "skill", "name")
    byname = {j["name"]: {k: j[k] for k in keys if k in j} for j in jobs}
    R = len(robots)
    pos = [np.asarray(positions[k], float) for k in range(R)]
    t = np.zeros(R) if start_s is None else np.asarray(start_s, float).copy()
    plan: dict[str, list[str]] = {r.name: [] for r in robots}
    unassignable: list[str] = []
    info = []
    for k, phase in enumerate(phases):
        names = [n for n in phase if n in byname]
        if not names:
            continue
        task_all = JobsTask([byname[n] for n in names], horizon_s=horizon_s)
        M = len(names)
        doable = np.zeros(M, bool)
        for q, r in enumerate(robots):
            _, ok = bundle_times(task_all, r, np.eye(M, dtype=bool), pos[q])
            doable |= ok
        unassignable += [n for n, d in zip(names, doable) if not d]
        ok_names = [n for n, d in zip(names, doable) if d]
        if not ok_names:
            continue
        task = JobsTask([byname[n] for n in ok_names], horizon_s=horizon_s)
        if method == "negotiation":
            owner, meta = _negotiate(task, robots, pos, rng, max_rounds)
        elif method == "auction":
            owner, meta = _auction(task, robots, pos, t)
        elif method == "cbba":
            owner, meta = _cbba(task, robots, pos, cbba_tau_s, cbba_lambda, max_rounds)
        else:
            owner, meta = _centralized(task, robots, pos, t)
        parts = {}
        for q, r in enumerate(robots):
            own = owner == q
            parts[r.name] = [ok_names[m] for m in np.flatnonzero(own)]
            if not own.any():
                continue
            order = _order(task, own, tuple(pos[q]))
            plan[r.name] += [ok_names[m] for m in order]
            tt, _ = bundle_times(task, r, own, pos[q])
            t[q] += float(tt[0])
            pos[q] = np.asarray(byname[ok_names[order[-1]]]["to"], float)
        left = [ok_names[m] for m in np.flatnonzero(owner < 0)]
        unassignable += left
        info.append({"phase": k, "jobs": names, "parts": parts, "unassignable": [n for n in names if n not in
                                                                                  sum(parts.values(), [])],
                     **meta})
    return plan, unassignable, info
