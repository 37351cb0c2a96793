"""Experiment kind ``mission``: a heterogeneous team executes a split of a mission in the 2-D world.

``mission = "search_and_rescue" | "cooperative_mapping" | "cooperative_transport"``. The same
map and team run once per allocation method, in one run: ``negotiation`` (the alternating-offers
negotiation of :mod:`negotiation`), and the baselines ``equal_split`` (Voronoi cells of the start
positions), ``auction`` (sequential single-item auction), ``cbba`` (the consensus-based bundle
algorithm of Choi, Brunet & How 2009 with time-discounted rewards: the decentralized peer of the
negotiation, over the auction's blocks / objects; ``cbba_lambda``, ``cbba_tau_s``) and
``centralized`` (the omniscient planner). See :mod:`envs.task_world.allocation`,
:mod:`envs.task_world.cbba` and :mod:`envs.task_world.mission`.

Config: ``[map]`` (size, obstacles or a number of random ones, victims / objects or how many to
draw, drop zone), ``[[robots]]`` as in the ``negotiate`` kind (``name``, ``position``, optional
``speed``, ``sensor_width``, ``battery``, ``payload``, ``skills``) plus ``type`` (``scout``,
``ugv``, ``hauler``: defaults for the rest, see :mod:`envs.task_world.robots`; the power draw
comes from the world's energy model, so ``power`` is not a key here), optional ``[failure]``
(``robot``, ``at_s``: removed mid-mission, the survivors re-split its remaining work).
``gif = true`` also saves ``plots/<method>_seed<S>.gif``, an animated GIF of each run.
Random map content is drawn from the seed.

Records: ``type = "sample"`` (method, t, coverage, victims_found, delivered, energy_j, pos:
robot -> [x, y]) every ``record_every_s``; ``type = "event"`` (method, event = allocation |
failure | renegotiation | help, t, split, ...). Summary: ``completion_s`` (method -> s, null when
not completed by ``max_time_s``), ``completed``, ``ratio_vs_best_baseline`` (negotiation / best
completed baseline), ``distance_m`` / ``energy_j`` / ``idle_s`` (robot -> value, for the
negotiated run), the same per method in ``*_by_method``, ``planned_makespan_s`` (method -> the
allocation's own makespan estimate, s, where it has one), ``negotiation`` (agreed, rounds,
messages, fallback), ``renegotiations``, ``refused_objects``, ``final`` per method, ``wall_s``.
"""

from experiments.kinds.mission.plots import plot
from experiments.kinds.mission.run import build_setup, run
from experiments.kinds.mission.schema import (BASELINES, METHODS, FailureConfig, MapConfig, MissionConfig,
                                              MissionRobot)
from experiments.registry import Kind, register

__all__ = ["MissionConfig", "MapConfig", "MissionRobot", "FailureConfig", "METHODS", "BASELINES",
           "build_setup", "run", "plot", "KIND"]

KIND = register(Kind(name="mission", schema=MissionConfig, run=run, plot=plot,
                     description="a heterogeneous team executes negotiated vs equal-split/auction/cbba/centralized "
                                 "splits of a mission (negotiation beats auction and CBBA in all four bundled "
                                 "missions, <= 1.04 x centralized)"))
