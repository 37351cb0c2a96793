"""Experiment kind ``negotiate``: robots split a task by alternating offers, against the optimum.

A config names a task (``[task]`` with ``type`` and its data) and a team (``[[robots]]``);
each robot's capabilities stay private to its own negotiator. The run negotiates
(:func:`negotiation.negotiate`), then measures the agreed split against the centralized
omniscient planner (:func:`negotiation.centralized_plan`).

Records (metrics.jsonl): one per round — ``round``, ``proposer``, ``dims`` / ``utilities``
(robot -> dim and utility of its part in that round's offer), ``claims`` (robot -> dim of its
own last claim), ``accepts``, ``messages`` — and a last one with ``final = true`` holding the
agreed ``offer`` (parameters) so that plots can redraw the partition.

Summary: ``agreed``, ``reason``, ``rounds``, ``messages``, ``wall_s``, ``allocation`` (robot ->
its sub-task: parameters of its part), ``offer``, ``utilities``, ``dims`` (m² for areas),
``times_s``, ``makespan_s``, ``optimal_makespan_s``, ``makespan_ratio``, ``cost``,
``optimal_cost``, ``cost_ratio``, ``utility_spread`` (max − min utility), ``protocol_errors``.
Ratios are null without agreement. Also ``task_type``, ``n_robots``, ``plan_shares`` (robot ->
its fraction of the work in the centralized plan: ``r_i·max(0, T* − τ_i) / dim(T)`` for
divisible tasks, the dims of ``Plan.offer_makespan`` for discrete ones) and ``starved`` (the
robots whose agreed part is empty while the plan gives them >= 5 % of the work; null without
agreement).

Random sets: ``[random]`` (see :class:`RandomSpec`) replaces ``[task]`` and ``[[robots]]`` (the
two are mutually exclusive). Seed ``s`` negotiates task type ``task_types[s % len]`` on the
instance :func:`negotiation.instances.random_instance` draws from ``s`` — public data only, no
deadline — so ``seeds = 60`` is 60 instances; discrete instances are capped so that ``R^M``
stays within ``enumerate_limit`` (and the planner's exact enumeration). ``horizon`` goes to
every drawn task as its ``horizon_s``. The final record of each seed names its ``task_type``,
``n_robots`` and, for random sets, the drawn ``task`` and ``robots`` tables.

Cross-seed summary (:func:`aggregate`, the kind's ``Kind.aggregate`` hook, which the runner
adds to summary.json next to the generic means): ``by_task_type`` -> task type -> ``n``,
``agreed``, ``makespan_ratio_median`` / ``_p90`` / ``_worst`` over the agreed seeds,
``starved`` (instances with a starved robot), median ``rounds``, ``messages`` and
``wall_negotiation_s``, and the ``seeds``. ``robosphere show RUN_DIR`` prints it flattened
(``by_task_type.area.makespan_ratio_median`` ...).

Task data: ``area``: ``polygon`` (m); ``foraging``: ``objects`` ([x, y, value] or
[x, y, value, mass]); ``target_points``: ``points``; ``perimeter``: ``curve``; ``comm_range``:
``relays`` ([x, y, z, r]). Optional for all: ``deadline`` (s, the mission deadline, a hard
limit) and ``value`` (reward per m² / per m / per point / per relay; foraging objects carry
their own values).

What drives the split: the task's public ``horizon`` (s, default 1800) — each unit
of work is worth ``value · (1 − t/H)`` when finished at ``t`` (:mod:`agents.utility`). A
robot's k-th claim is the part it finishes within ``H · delta^k`` (:class:`agents.Negotiator`):
its private speed, sensor width and position set the claim's size; each offer grows every
seat's claim, estimated from its public offers, to the common clock at which they fill the
task. No robot reads another's capabilities, and no bundled config holds a figure derived
from the optimum; ``deadline`` is an optional public hard limit. Measured figures: README and
BENCHMARKS.md (``benchmarks/negotiation_random.py``).
"""

from experiments.kinds.negotiate.plots import plot
from experiments.kinds.negotiate.run import aggregate, by_task_type, plan_shares, run, starved_robots
from experiments.kinds.negotiate.schema import (PLANNER_MAX_ASSIGNMENTS, STARVED_SHARE, TASK_DATA,
                                                NegotiateConfig, RandomSpec, NegotiateRobot, TaskSpec)
from experiments.registry import Kind, register

__all__ = ["NegotiateConfig", "TaskSpec", "NegotiateRobot", "RandomSpec", "TASK_DATA", "PLANNER_MAX_ASSIGNMENTS",
           "STARVED_SHARE", "plan_shares", "starved_robots", "by_task_type", "aggregate", "run", "plot", "KIND"]

KIND = register(Kind(name="negotiate", schema=NegotiateConfig, run=run, plot=plot, aggregate=aggregate,
                     description="robots split a task by alternating offers over a public horizon (clocked "
                                 "claims, EA search); makespan against the omniscient planner (random set: "
                                 "areas 1.02 median, 1.16 worst x T*; discrete and arcs miss the 1.15 p90 aim)"))
