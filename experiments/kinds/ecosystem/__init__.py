"""Experiment kind ``ecosystem``: an online world of modular robots that live, learn, mate, die
and are recycled, hands-free (seed 000, part 3; :mod:`ecosystem`).

One seed runs :class:`ecosystem.Ecosystem` for ``ticks`` ticks (a tick is ``substeps`` physics
steps of ``physics.time_step`` s; every world setting is a key of :class:`ecosystem.Settings`,
embedded as it is). With ``control = true`` the seed then runs the *control arm*: the same
world and seed with selection removed (``selection.mode = "random"``: random pairs at the
evolution arm's measured birth rate, no death of hunger; :mod:`ecosystem.loop`), and every
record carries ``arm`` ("evolution" or "control"). Records (``metrics.jsonl``):

- every ``record_every`` ticks, a periodic record: ``tick``, ``sim_s``, ``population``,
  ``pending`` (in gestation), ``births``, ``deaths``, ``miscarriages`` (cumulative counts since
  the start; ``births`` are children of matings, the initial robots are ``founders`` in the
  summary), ``matings``, ``faults``, ``repairs`` (completed; ``repairs_started`` counts
  detections), ``bank_modules`` (free modules in the organ bank), ``world_modules`` (modules in
  living robots), ``mean_energy``, ``max_energy`` (J), ``intake_rate`` (J eaten per living
  robot per s since the previous record), ``mean_modules``, ``mean_speed`` (m/s),
  ``diversity`` (mean pairwise distance of body descriptors), ``source_stock`` (J), ``wall_s``;
  with ``inworld.enabled`` also ``inworld_windows`` (in-world learning windows scored) and
  ``inworld_accepted`` (trials kept), cumulative (:mod:`ecosystem.inworld`);
- ``{"event": "arena"}`` once per arm (size, sources, feeding radius, obstacles,
  ``feeding_fraction``: share of the floor within feeding range) and, every
  ``positions_every`` ticks, ``{"event": "positions", "robots": [[id, x, y, yaw], ...]}``;
- event records with ``event`` in ``birth`` (``id``, ``parents``, ``genome`` JSON,
  ``newborn_speed``: the viability test's speed, m/s, of the inherited body and brain before
  school; ``conceived`` tick), ``school`` (what the newborn learned: each stage's fitness
  before/after), ``mating`` (``ids``, ``outcome``: birth, conceived, miscarriage, no_modules or
  capacity; ``random`` in the control), ``miscarriage`` (``parents``, ``reason``), ``death``
  (``id``, ``cause``: energy, age or culled), ``fault`` (``id``, ``kind``: lock or detach),
  ``repair`` (``id``, ``fault``, ``speed_before``, ``speed_after_fault``,
  ``speed_after_repair`` in m/s), ``extinction``.

Summary: ``ticks``, ``sim_s``, ``births``, ``deaths``, ``miscarriages``, ``final_population``,
``repairs`` (completed repairs), ``faults``, ``matings``, ``max_population``, ``extinct``,
``school_gain`` (mean over school stages of fitness after minus before, m/s),
``repair_recovery`` (mean speed after repair minus after fault, m/s, over repairs of injected
faults), the fault detector's ``repair_precision`` and ``repair_recall`` against the injected
faults with ``false_alarms``, ``faults_injected``, ``faults_detected``, ``repairs_started``
(:func:`ecosystem.repair.repair_figures`), ``feeding_fraction``, ``mean_newborn_speed``, ``newborn_speed_gain`` (last-quarter over
first-quarter mean newborn speed of the children of matings, :func:`speed_gain`) and, with the
control, ``control_newborn_speed_gain``, ``control_birth_rate`` and the control's counts;
``wall_s``, ``sim_s_per_wall_s``. Across seeds (:func:`aggregate`): each arm's gain and the
per-seed difference with 95 % t-intervals, and ``evolution_beats_control``.

Resume: every ``checkpoint_every`` ticks the world is rebuilt from its own snapshot
(:meth:`ecosystem.Ecosystem.canonicalize`) and the snapshot is saved with
``log.save_checkpoint``; a resumed seed rebuilds the same world from the same numbers, so it
continues exactly like an uninterrupted run (the rebuild happens in every run, checkpointed or
not, which is why it is part of the trajectory).

Tuning of the bundled worlds. The small worlds (seed 0, 3000 ticks = 100 simulated s; the
defaults were found by trying: with a 4 m arena, 3 sources and a 1 m mating range the first
cohort died of age before it met; mixed initial ages, 4 wide (0.8 m) sources regrowing at
2.5 J/s, a 20 J mating threshold and a 1.5 m mating range keep the population alive). Fault
detection, measured on 2026-12-19 (seeds 0-2 each, 2-core VM):

- ``ecosystem.toml``: 12 repairs started, 10 on robots carrying an injected fault:
  ``repair_precision`` 0.83 (the detector before touch, range sensors and the free-space
  expectation: 2 of 11 on seed 0), ``repair_recall`` 0.48 (10 of 21 faults); the 2 false alarms
  were robots slow in free space with no stuck joint. 13-20 births a seed, population 1-8 at
  the end.
- ``ecosystem_faults.toml`` (0.05 faults per robot per s): precision 1.0 (25 of 25), recall
  0.45 (25 of 55): 19 of 28 locked joints detected, 2 of 27 detached leaf modules (a robot that
  loses a leaf module mostly keeps its speed, so there is little to detect), 5 faults on
  robots that died within 6 s; seeds 0 and 1 went extinct before tick 3000.
- ``ecosystem_scarce.toml``: starvation; extinct within the run.
- ``ecosystem_evolution.toml``: with 8 sources of 0.55 m, 0.4 J per J of actuation and
  mating at 50 J, seed 0 went extinct at 396 simulated s (29 of 37 deaths of hunger, most of
  the dead never fed; the control arm, with no death of hunger, died of age at 287 s after 2
  miscarried matings). With 12 sources of 0.45 m (12 % of the floor), 0.15 J per J and
  mating at 40 J with 30 % of each parent's energy the world holds 25-38 robots over the
  first 240 s (the organ bank's 40 heads bound it), energy deaths still the commonest.
  A pilot of 5 seeds x 300 simulated s (``--set ticks=9000``; not the hour the config asks
  for; ``benchmarks/results/ecosystem_evolution_pilot.json``): 64 births a seed with
  selection, 38 in the control (random matings at the evolution arm's rate, more of them
  miscarried); ``newborn_speed_gain`` 1.06 [0.43, 1.69] against the control's 1.00 [0.46,
  1.54], per-seed difference 0.06 [-0.83, 0.94]: no evidence either way at this length.
  Intake per robot is higher with selection (0.4-0.6 against 0.2-0.35 J/s), as it must be
  where the control has no death of hunger.
  Then (2026-12-24) the world was made cheaper per simulated second, because a simulated
  hour of it cost about 1.45 CPU s per simulated s (5 seeds x 2 arms: about 14 CPU hours).
  Seed 0, evolution arm, 300 simulated s, school in-process, tried side by side:
  40 heads and sources regrowing at 6 J/s (the config until then): 33-40 robots, 70
  births; 8 sources at 5 J/s and 32 heads: 3 robots left at 300 s (the founders die of
  age at 300 s and too few of their children fed); 32 heads and a 30 s mating cooldown:
  3 robots left; **32 heads and sources at 10 J/s (now the config)**: 22-31 robots, 50
  births, 341 CPU s (1.14 CPU s per simulated s, the founders' school included), and 30
  founders (``--set initial_population=30``) still fit the bank; the same with 10 solver
  iterations instead of 20 took 319 CPU s (7 % less), not enough to give up the physics
  the gaits were checked under.
  Why newborns do not get faster (2026-12-24, from the hour-long run's records and
  ``selection.png``; seeds 0-2 of the evolution arm, 170-632 completed lives each): a
  robot's children follow the energy it ate (r = 0.86-0.90), but what it ate does not follow
  its newborn speed (r = -0.12 to 0.10); it follows where it was first seen (r = -0.36 to
  -0.44 with the distance to the nearest source: all robots first seen within one feeding
  radius fed, 27-34 % of those two to four radii away). The selection differential on
  newborn speed is -0.16 to -0.02 sd, with a parent-offspring heritability of 0.03-0.47:
  the breeder's response is nil. Children are released near where their parents met, and
  parents meet where they ate, so a child inherits its parents' place. And the speed the
  school teaches does not last: a taught brain makes 0.23 m/s over the school's 0.8 s
  rollouts and 0.04 m/s over 15 s (``benchmarks/ecosystem_transfer.py``), the world's
  0.02-0.03 m/s. Pilots (seed 0, evolution arm, 600 simulated s, against the same 600 s
  of the run: 85 births, newborn speed 0.92x from the first to the last quarter, world
  speed 0.038 then 0.036 m/s): ``mating.birthplace = "anywhere"`` went extinct at 415 s
  (selection differential +0.25 sd over 42 lives); with 15 sources and ``energy_share =
  0.5`` as well it held 24-32 robots (100 births, 1.45x, world speed 0.029 then 0.050 m/s)
  but the birthplace still decided who ate (r = -0.47) and the differential was -0.08 sd;
  in-world learning (``inworld.enabled``, 10 s windows of displacement) held 20-32 robots
  with 114 births, 1.37x, and world speed 0.043 then 0.064 m/s, differential -0.08 sd.
  In-world learning with its control on seed 1 (600 s; the run's first 600 s of seed 1: 82
  births, 1.11x, world speed 0.035 m/s over 300-600 s, and its control 1.61x): 98 births,
  0.97x against the control's 0.93x (84 births), world speed 0.046 m/s with selection and
  0.035 m/s without, differential +0.04 sd. One seed of 600 s each: signs, not results.
  The newborn test measured a fall (2026-12-24, ``benchmarks/ecosystem_transfer.py``): a
  body is built in its rest pose and many topple, under gravity or in their gait's first
  second; over the 1.5 s test from the build pose that reads as 0.1-0.24 m/s and ranks 12
  founders by their speed from 5 to 15 s with Spearman 0.13. Since then the sandbox settles
  (``viability.settle``, ``school.settle``, default 1.5 s of gait before the measured
  window): Spearman 0.75. The hour-long run above used the config before this change
  (its ``config.toml`` in the run directory). School does not teach a lasting gait, settled
  or not, with 0.8 s or 3 s windows (taught brains cross ground at 0.037-0.046 m/s against
  0.034 m/s untaught), so the bundled config keeps two stages (``move``, ``source``; ``mate``
  taught 0.11 -> 0.13 m/s for a third of the cost). The new ``selection.json`` figures
  (``search_fed_corr``, ``fed_by_search_speed``, ``newborn_search_corr``) show that moving
  in the world does decide who eats among robots first seen beyond one feeding radius: on
  the hour-long run's seeds 0-3, both arms, the fastest third of searchers fed 0.59-0.80 of
  the time and the slowest third 0.13-0.27; but the old newborn test did not predict search
  speed (r = -0.16 to 0.17), so selection could not reach it. Pilots on seed 1, 1200 s each
  arm, against the run's first 1200 s of seed 1 (1.15x with selection, 1.18x in the
  control): settled test and the school, evolution arm alone, stopped at 720 s (0.91x at
  600 s, differential -0.27 sd); settled test and **no school** (``--set
  'school.stages=[]'``): **1.52x against the control's 1.22x** (231 and 157 births), world
  speed 0.023 then 0.038 m/s with selection and 0.023 then 0.026 m/s without, yet the
  differential on newborn speed still -0.12 sd and newborn speed predicts search speed only
  at r = 0.26 (the crowd, the walls and the range sensors' modulation are not in the
  sandbox). One seed: the next hour-long experiment, not a result.
"""

from experiments.kinds.ecosystem.plots import plot
from experiments.kinds.ecosystem.run import aggregate, run, speed_gain
from experiments.kinds.ecosystem.schema import EcosystemConfig, to_settings
from experiments.registry import Kind, register

__all__ = ["EcosystemConfig", "to_settings", "run", "aggregate", "speed_gain", "plot", "KIND"]

KIND = register(Kind(name="ecosystem", schema=EcosystemConfig, run=run, plot=plot,
                     description="online ecosystem of modular robots: birth, school, mating, "
                     "death, organ bank, self-repair", resumable=True, aggregate=aggregate))
