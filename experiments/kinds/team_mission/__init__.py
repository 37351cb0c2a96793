"""Experiment kind ``team_mission``: wheeled robots, an evolved walker and a picking arm split a
find-inspect-pick-carry mission from their measured capabilities and execute it in the pymunk
task world, where every skill use calls the skill's own code.

**The mission** is a list of jobs: *survey* an area (needs a footprint sensor), *inspect* a
target (``uses`` pose estimates by EvoPose; needs ``pose_estimation``), *pick* the objects of a
bin (needs ``bin_picking``), *carry* objects to a drop point (needs the payload). ``after``
orders the work. The world (``world``) has rough-terrain boxes: a job whose site lies in one is
on rough ground (wheeled robots without ``rough`` in their terrain cannot go there; with it they
are slow: ``rough_speed``), and obstacles.

**The team**: each robot is an :class:`agents.Robot` record (built by
:func:`agents.capabilities.capabilities_from_config`) — wheeled robots
and the arm from the config, their skills' figures *measured* (``agents/data/skill_figures.json``
or a run directory of the skill's kind), the walker from an evolved genome (a committed genome
file or ``evolved = {run = "RUN_DIR", individual = "best"}`` of a ``locomotion`` or ``ecosystem``
run), its flat and rough-terrain speed and energy per metre measured from pybullet rollouts of
its own body and brain (rough: a ``GEOM_HEIGHTFIELD`` ground, :mod:`modules.terrain`).

**Methods** (:mod:`envs.task_world.job_allocation`, each executed in the same world with the
same seed): ``negotiation`` (alternating offers, phase by phase), ``auction`` (sequential
single-item), ``cbba``, ``centralized`` (the omniscient reference), and ``skills_ignored`` (the
negotiation with every robot priced as if it had every skill: the ablation). All price jobs from
the same capability figures. **Execution** (:mod:`envs.task_world.jobs`): robots drive in the
world along their planners' paths, sweep surveys, stand at inspect view points and call EvoPose
on the target's points projected from their actual pose, render and match bins with PPF and time
the arm's trajectory, carry objects to their zones; failed or skipped jobs are re-allocated when
the round is over (``max_recoveries``).

Records: ``type = "map"`` (the world and the job sites), ``"allocation"`` (method, round, phase,
parts, agreed, rounds, fallback), ``"job"`` (method, round, robot, job, kind, depart/arrive/start/
end s, wait_s, attempts, successes, ok, reason), ``"skill_call"`` (method, robot, job, skill, t,
ok, time_s, reason, errors), ``"sample"`` (method, t, positions), ``"timeline"`` (method, robot ->
[label, job, t0, t1] segments). Summary: ``executed_in = "task_world"``, ``completion_s`` (method
-> s, null when incomplete), ``completed``, ``headline`` (negotiation against the best of auction
and CBBA, and against centralized), ``speedup`` (skills ignored / negotiation), ``skill_calls``
(skill -> calls, successes, time_s, for the negotiation; ``skill_calls_by_method``),
``assignment`` (the negotiation's first round with every robot's price or refusal), ``plans``,
``unassignable`` (method -> job -> each robot's reason), ``failures``, ``recoveries``,
``energy_j``, ``distance_m``, ``team``, ``wall_s``.
"""

from experiments.kinds.team_mission.plots import plot
from experiments.kinds.team_mission.run import build_setup, build_team, run
from experiments.kinds.team_mission.schema import DATA, METHODS, TeamMissionConfig
from experiments.registry import Kind, register

__all__ = ["TeamMissionConfig", "METHODS", "DATA", "build_team", "build_setup", "run", "plot", "KIND"]

KIND = register(Kind(name="team_mission", schema=TeamMissionConfig, run=run, plot=plot,
                     description="wheeled robots, an evolved walker and a picking arm negotiate a mission from their "
                                 "measured capabilities and execute it in the task world, vs auction, CBBA, "
                                 "centralized and skills ignored"))
