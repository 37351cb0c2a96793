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

Tuning of the bundled worlds (seed 0, 3000 ticks = 100 simulated s, 20 to 40 CPU s on the
2-core VM). The defaults were found by trying: with a 4 m arena, 3 sources and a 1 m mating
range the first cohort died of age before it met (extinction by tick 1500); mixed initial ages,
4 wide (0.8 m) sources regrowing at 2.5 J/s, a 20 J mating threshold and a 1.5 m mating range
keep the population alive, bounded by the organ bank's 12 heads when energy is plentiful and by
starvation when it is not. Figures of the bundled configs:

- ``ecosystem.toml``: 11 births after the 8 initial robots, 14 deaths (9 of age, 5 of
  hunger), 10 miscarriages (7 self-collisions, 3 cannot move), 33 matings without modules in
  the bank; population between 2 and 12, 5 at the end; school (per stage, mean fitness before
  -> after, m/s): move 0.128 -> 0.177, reach a source -0.002 -> 0.095, reach a mate 0.093 ->
  0.113; 4 faults, 11 repairs: 2 of injected faults (world speed 0.044 m/s before, 0.016 after
  the fault, 0.042 after repair) and 9 false alarms (robots blocked by walls or each other).
- ``ecosystem_faults.toml``: 19 faults (10 locks, 9 detachments), 6 detected and re-learned
  (sandbox speed 0.154 -> 0.164 m/s; world speeds 0.015 before, 0.020 after the fault, 0.019
  after repair: at these speeds the world figures are dominated by collisions), 12 false
  alarms; 18 births, population 9 at the end.
- ``ecosystem_scarce.toml``: 7 births, 11 deaths of hunger; extinct at about tick 2400.
"""

from experiments.kinds.ecosystem.plots import plot
from experiments.kinds.ecosystem.run import aggregate, run, speed_gain
from experiments.kinds.ecosystem.schema import EcosystemConfig, to_settings
from experiments.registry import Kind, register

__all__ = ["EcosystemConfig", "to_settings", "run", "aggregate", "speed_gain", "plot", "KIND"]

KIND = register(Kind(name="ecosystem", schema=EcosystemConfig, run=run, plot=plot,
                     description="online ecosystem of modular robots: birth, school, mating, "
                     "death, organ bank, self-repair", resumable=True, aggregate=aggregate))
