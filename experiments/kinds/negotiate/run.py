"""One seed of ``negotiate``: negotiate the seed's task, measure the split against the
centralized plan; and the cross-seed ``by_task_type`` figures."""

from __future__ import annotations

import time

import numpy as np

from experiments.kinds.negotiate.schema import PLANNER_MAX_ASSIGNMENTS, STARVED_SHARE, NegotiateConfig

def plan_shares(task, robots, plan) -> dict[str, float]:
    """Each robot's fraction of the work (dim) in the centralized plan.

    Divisible tasks: ``a_i = r_i · max(0, T* − τ_i)`` (the shares that achieve ``T*``, as in
    :func:`negotiation.min_makespan` and ``envs.task_world.allocation``), over dim(T).
    Discrete tasks: the dims of the plan's min-makespan offer (``Plan.offer_makespan``)."""
    total = float(task.total())
    if total <= 0:
        return {r.name: 0.0 for r in robots}
    if task.divisible:
        rates = np.array([r.coverage_rate if task.type == "area" else r.speed for r in robots])
        tau = np.array([task.distance_to(r.position) / r.speed for r in robots])
        a = rates * np.maximum(0.0, plan.makespan_s - tau)
    elif plan.offer_makespan is not None:
        a = task.dims(np.asarray(plan.offer_makespan, dtype=float)[None], len(robots))[0]
    else:
        return {r.name: 0.0 for r in robots}
    return {r.name: float(x) / total for r, x in zip(robots, a)}


def starved_robots(dims: dict[str, float], shares: dict[str, float], total: float) -> list[str]:
    """Robots whose agreed part is empty while the plan gives them >= STARVED_SHARE of the work."""
    return [n for n, sh in shares.items()
            if sh >= STARVED_SHARE and dims.get(n, 0.0) <= 1e-9 * max(total, 1.0)]


def run(cfg: NegotiateConfig, seed: int, log) -> dict:
    from negotiation import centralized_plan, negotiate, plan_ratios

    t0 = time.perf_counter()
    task_spec, robot_specs = cfg.instance(seed)
    task = task_spec.build()
    robots = [r.build() for r in robot_specs]
    ncfg = cfg.negotiator_config()
    with log.progress(cfg.max_rounds, "negotiate") as bar:
        def on_round(rec: dict) -> None:
            log.record(**rec)
            bar.update(1)

        res = negotiate(task, robots, rng=np.random.default_rng(seed), config=ncfg,
                        max_rounds=cfg.max_rounds, timeout_s=cfg.timeout_s, on_round=on_round)
    drawn = {} if cfg.random is None else {
        "task": task_spec.model_dump(mode="json", exclude_none=True),
        "robots": [r.model_dump(mode="json", exclude_none=True) for r in robot_specs]}
    log.record(final=True, round=res.rounds, agreed=res.agreed, reason=res.reason,
               offer=None if res.offer is None else res.offer.tolist(), task_type=task.type,
               n_robots=len(robots), **drawn)
    plan = centralized_plan(task, robots, max_assignments=PLANNER_MAX_ASSIGNMENTS)
    costs = {r.name: r.cost_per_s * res.times_s[r.name] for r in robots if r.name in res.times_s}
    ratios = plan_ratios(plan, res.times_s, costs) if res.agreed else \
        {"makespan_s": None, "cost": None, "makespan_ratio": None, "cost_ratio": None}
    shares = plan_shares(task, robots, plan)
    u = list(res.utilities.values())
    return {
        "task_type": task.type, "n_robots": len(robots),
        "agreed": res.agreed, "reason": res.reason, "rounds": res.rounds, "messages": res.messages,
        "allocation": res.allocation, "offer": None if res.offer is None else res.offer.tolist(),
        "utilities": res.utilities, "dims": res.dims, "times_s": res.times_s,
        "makespan_s": ratios["makespan_s"], "optimal_makespan_s": plan.makespan_s,
        "makespan_ratio": ratios["makespan_ratio"], "cost": ratios["cost"], "optimal_cost": plan.cost,
        "cost_ratio": ratios["cost_ratio"] if ratios["cost_ratio"] is not None and np.isfinite(ratios["cost_ratio"]) else None,
        "utility_spread": (max(u) - min(u)) if u else None,
        "plan_shares": shares,
        "starved": starved_robots(res.dims, shares, float(task.total())) if res.agreed else None,
        "protocol_errors": len(res.errors), "wall_s": time.perf_counter() - t0,
        "wall_negotiation_s": res.wall_s,
    }


def by_task_type(per_seed: dict[int, dict]) -> dict[str, dict]:
    """Per task type over the seeds: ``n``, ``agreed`` (count), ``makespan_ratio_median`` /
    ``_p90`` / ``_worst`` (over the agreed seeds; null when none agreed), ``starved`` (count of
    agreed instances where some robot got nothing while the plan gives it >= 5 % of the work),
    ``rounds_median``, ``messages_median``, ``wall_negotiation_s_median`` and the ``seeds``."""
    groups: dict[str, list[tuple[int, dict]]] = {}
    for s in sorted(per_seed):
        f = per_seed[s]
        groups.setdefault(str(f.get("task_type", "?")), []).append((s, f))
    out = {}
    for t, rows in groups.items():
        ratios = np.array([f["makespan_ratio"] for _, f in rows
                           if f.get("agreed") and f.get("makespan_ratio") is not None], dtype=float)
        ratios = ratios[np.isfinite(ratios)]
        stat = (lambda fn: float(fn(ratios))) if len(ratios) else (lambda fn: None)
        med = lambda k: float(np.median([f[k] for _, f in rows if f.get(k) is not None]))  # noqa: E731
        out[t] = {"n": len(rows), "agreed": sum(bool(f.get("agreed")) for _, f in rows),
                  "makespan_ratio_median": stat(np.median),
                  "makespan_ratio_p90": stat(lambda x: np.percentile(x, 90)),
                  "makespan_ratio_worst": stat(np.max),
                  "starved": sum(bool(f.get("starved")) for _, f in rows),
                  "rounds_median": med("rounds"), "messages_median": med("messages"),
                  "wall_negotiation_s_median": med("wall_negotiation_s"),
                  "seeds": [s for s, _ in rows]}
    return out


def aggregate(cfg: NegotiateConfig, per_seed: dict[int, dict]) -> dict:
    """The kind's cross-seed figures, added to summary.json by the runner: ``by_task_type``."""
    return {"by_task_type": by_task_type(per_seed)}
