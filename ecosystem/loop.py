"""The hands-free ecosystem: one pybullet world, a living population and the tick loop.

One :meth:`Ecosystem.tick` (``substeps`` physics steps of 1/240 s) does, in order:

1. *act*: sense all heads and range sensors (one ray batch), step all brains as one
   :class:`modules.BrainBatch` (one batched computation), drive all motors, step physics;
2. *measure*: head speed and joint tracking error (EMAs), actuation power from the motors'
   torques and speeds;
3. *energy*: pay living (W per module) and actuation costs, feed at sources, regrow sources;
   then, with ``inworld.enabled``, end the in-world learning windows that are due and set
   the next brains (:mod:`ecosystem.inworld`);
4. *faults and self-repair*: draw faults, run each robot's detector at the end of its window,
   re-learn in the sandbox when it fires, and log before/after/repair speeds
   (:mod:`ecosystem.repair`);
5. *mating and conception*: pairs that meet and are willing (:mod:`ecosystem.mating`) make a
   child genome; a conception needs the child's modules in the organ bank (taken at once) and
   a viability test in the sandbox (else a miscarriage); the test's speed is the child's
   *newborn speed* (its inherited body and brain, before school);
6. *release*: ``gestation`` s after conception the schooled child is built where its parents met
   (or anywhere, ``mating.birthplace``), with the energy they gave it. The school
   (:mod:`ecosystem.school`) starts at conception with its own seed drawn from the world's
   generator, on ``school_workers`` worker processes (:meth:`evolution.Evaluator.submit`) while
   the world goes on, or in this process at release when there are none; the result, and so
   every record, is the same either way (tested);
7. *death*: energy <= 0 or age >= ``max_age``: the body is removed and its modules go back to
   the bank.

**The control** (``selection.mode = "random"``, :class:`ecosystem.settings.SelectionSettings`):
step 5 is replaced by random pairs of living robots at ``selection.birth_rate`` births per
simulated second, hunger does not kill (energy is kept at >= 0) and, when the bank cannot
supply a child, uniformly drawn robots other than its parents are recycled (cause
``culled``). Births, school, inheritance and mutation are those of the natural world, so what
differs is selection alone.

The initial population is drawn at random (each genome must pass the viability test and find
its modules in the bank) with ages uniform in [0, max_age / 2], so that the first generation
does not die of age all at once. Nothing bounds the population but the world: births need energy (parents above
``min_energy``) and modules (the bank), deaths follow from energy and age. When everyone is
dead the run goes on (sources regrow, nothing happens) and :attr:`Ecosystem.extinct` is true.

Events (:attr:`Ecosystem.events`, drained by the caller) are dicts with ``event`` in
``birth`` (with ``newborn_speed`` m/s and the ``conceived`` tick), ``death``, ``mating``,
``miscarriage``, ``fault``, ``repair``, ``school``, ``extinction``, the tick and the ids
involved. Children in gestation are in :attr:`Ecosystem.pending` (their modules count as in
use for the organ bank's conservation, and are part of a snapshot).

Checkpoints and exact resume: :meth:`snapshot` returns JSON values and numpy arrays (the rng
state, the organ bank, the lineage, every individual's genomes, energy, counters and EMAs, and
the physics state of every body: base pose and velocity, joint angles and velocities).
pybullet's internal state (contact caches, solver warm starts) is not part of it, so a rebuilt
world would not continue bit for bit like the old one. Therefore :meth:`canonicalize` rebuilds
the world *from its own snapshot* (reset, arena, bodies in id order, states set) and the caller
does so at every checkpoint tick, in every run: an uninterrupted run and a run resumed from that
checkpoint then go through the same rebuild from the same numbers and continue identically
(tested through the experiment runner).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pybullet as pb

from ecosystem import inworld
from ecosystem.control import dof_keys, drive, pad_robots, read_joints, sense
from ecosystem.individual import EMA_TAU, Individual
from ecosystem.lineage import Lineage, LineageEntry
from ecosystem.mating import child_genome, heritable, mating_pairs
from ecosystem.organ_bank import OrganBank, conservation_error, module_counts
from ecosystem.repair import (Verdict, Window, assess, detach, draw_fault, learn, learn_up,
                              relearn, repair_figures, senses)
from ecosystem.school import school, school_job
from ecosystem.settings import Settings
from ecosystem.viability import viability_test
from ecosystem.world import Arena, feed
from modules.brain import BrainBatch
from modules.genome import Genome, layout
from modules.operators import param_bounds, param_vector, random_genome, with_params
from modules.phenotype import World, build, head_poses, remove
from modules.terrain import RoughTerrain, height_at

__all__ = ["Ecosystem", "descriptor", "diversity"]

INITIAL_TRIES = 60


def descriptor(genome: Genome) -> np.ndarray:
    """Body descriptor: modules, joints, bricks, lattice extent in x, y, z (cells), tree
    depth."""
    placed = layout(genome)
    cells = np.array([p.cell for p in placed], dtype=float)
    c = module_counts(genome)
    ext = cells.max(axis=0) - cells.min(axis=0) + 1
    return np.array([len(placed), c.get("joint", 0), c.get("brick", 0), *ext,
                     max(p.depth for p in placed)], dtype=float)


def diversity(genomes: list[Genome]) -> float:
    """Morphology diversity: the mean pairwise Euclidean distance between body descriptors
    (:func:`descriptor`); 0 for fewer than two bodies."""
    if len(genomes) < 2:
        return 0.0
    x = np.array([descriptor(g) for g in genomes])
    d = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=2)
    n = len(genomes)
    return float(d.sum() / (n * (n - 1)))


class Ecosystem:
    """A living world. ``Ecosystem(settings, seed)`` starts fresh (initial population drawn,
    tested and schooled); ``Ecosystem(settings, seed, state=snapshot)`` continues a snapshot."""

    def __init__(self, settings: Settings, seed: int, *, state: dict | None = None) -> None:
        if not isinstance(settings, Settings):
            raise TypeError(f"settings must be ecosystem.Settings, got {type(settings).__name__}")
        self.s = settings
        self.dt = settings.tick_dt
        self.alpha = float(1.0 - np.exp(-self.dt / EMA_TAU))
        self.window = settings.to_ticks(settings.faults.window)
        self.max_age = settings.to_ticks(settings.max_age)
        self.gestation = settings.to_ticks(settings.gestation) if settings.gestation > 0 else 0
        self.provision = dict(settings.bank)
        self.events: list[dict] = []
        self.living: list[Individual] = []
        self.pending: list[dict] = []          # conceived, in gestation (school running)
        self._futures: dict[int, object] = {}  # pending id -> future of its school
        self._pool = None
        self.brains: BrainBatch | None = None
        self._batch_ids: list[int] = []
        self._batch_dofs: list[int] = []
        self.world: World | None = None
        if state is None:
            self.rng = np.random.default_rng(seed)
            self.arena = Arena(settings.arena, settings.sources, self.rng)
            self._make_world()
            self.bank = OrganBank(self.provision)
            self.lineage = Lineage()
            self.tick_count = 0
            self.next_id = 0
            self.next_pending = 0
            self.counts = {k: 0 for k in ("births", "founders", "deaths", "miscarriages", "matings",
                                          "faults", "repairs", "repairs_done", "no_modules",
                                          "max_population", "school_stages", "recovery_n",
                                          "culled")}
            self.counts.update(school_gain_sum=0.0, recovery_sum=0.0, window_intake=0.0,
                               window_robot_s=0.0)
            self.extinct = False
            self.arena.build(self.world)
            founders = [g for g in (self._draw_founder() for _ in
                                    range(settings.initial_population)) if g is not None]
            for g, speed in founders:
                self._conceive(g, (), settings.energy.initial, None, speed, at_once=True,
                               defer=True)
            self._releases()
            for ind in self.living:   # mixed ages, so the first cohort does not die at once
                ind.birth_tick -= int(self.rng.integers(0, self.max_age // 2 + 1))
                self.lineage.entries[ind.id].birth_tick = ind.birth_tick
            self._rebuild_batch()
        else:
            self._restore(state)

    def _make_world(self) -> None:
        """The pybullet world with the settings' physics, on the arena's ground (a flat plane,
        or the heightfield of ``arena.rough_rms``)."""
        if self.world is not None:
            self.world.close()
        self.terrain = None
        if self.s.arena.rough_rms > 0:
            self.terrain = RoughTerrain(size_m=self.s.arena.size + 0.6, cell_m=0.05,
                                        rms_m=self.s.arena.rough_rms, correlation_m=0.1,
                                        seed=int(self.arena.terrain_seed), pad_radius_m=0.0)
        self.world = World(friction=self.s.arena.friction, terrain=self.terrain,
                           time_step=self.s.physics.time_step,
                           solver_iterations=self.s.physics.solver_iterations)

    # -- population ---------------------------------------------------------------------
    @property
    def population(self) -> int:
        return len(self.living)

    def _heads_xy(self) -> np.ndarray:
        if not self.living:
            return np.zeros((0, 2))
        return head_poses([i.robot for i in self.living])[0][:, :2]

    def _place(self, ind: Individual, near: np.ndarray | None) -> None:
        x, y = self.arena.free_spot(self.rng, self._heads_xy(), near)
        yaw = float(self.rng.uniform(-np.pi, np.pi))
        ind.robot = build(ind.body, self.world, (x, y), yaw)
        self._lift(ind)
        ind.prev_xy = np.array([x, y])

    def _lift(self, ind: Individual) -> None:
        """Raise a body just built above rubble or the heightfield under it."""
        dz = 0.0
        if self.s.arena.rubble:
            dz = self.s.arena.rubble_height
        if self.terrain is not None:
            pos, _ = pb.getBasePositionAndOrientation(ind.robot.body,
                                                      physicsClientId=self.world.client)
            r = 0.25      # the highest ground under a body of a few modules
            xs = pos[0] + np.array([0.0, r, -r, 0.0, 0.0])
            ys = pos[1] + np.array([0.0, 0.0, 0.0, r, -r])
            dz = float(np.max(height_at(self.terrain, xs, ys, self.world._heights))) + 0.01
        if dz:
            pos, orn = pb.getBasePositionAndOrientation(ind.robot.body,
                                                        physicsClientId=self.world.client)
            pb.resetBasePositionAndOrientation(ind.robot.body, [pos[0], pos[1], pos[2] + dz],
                                               orn, physicsClientId=self.world.client)

    def _school_args(self, genotype: Genome, seed: int) -> tuple:
        s = self.s
        return (genotype.to_json(None), s.school.model_dump(mode="json"), seed, s.substeps,
                s.physics.model_dump(mode="json"))

    def _conceive(self, genotype: Genome, parents: tuple[int, ...], energy: float,
                  near: np.ndarray | None, newborn_speed: float, *, at_once: bool = False,
                  defer: bool = False) -> None:
        """A viable child (its modules already taken from the bank): school it (with its own
        seed, drawn now) and release it now (``at_once`` or no gestation) or ``gestation``
        ticks from now; see the module docstring. ``defer``: leave a release due now to the
        next :meth:`_releases` (the founders, schooled side by side)."""
        seed = int(self.rng.integers(2 ** 63))
        p = {"pid": self.next_pending, "genotype": genotype.to_json(None), "parents": list(parents),
             "energy": float(energy), "near": None if near is None else [float(v) for v in near],
             "newborn_speed": float(newborn_speed), "seed": seed,
             "conceived": self.tick_count, "release": self.tick_count + (0 if at_once else
                                                                         self.gestation)}
        self.next_pending += 1
        self.pending.append(p)
        self._submit(p)
        if p["release"] <= self.tick_count and not defer:
            self._releases()

    def _submit(self, p: dict) -> None:
        """Start ``p``'s school on the workers (in this process when there are none: then it
        runs at release)."""
        if self.s.school_workers <= 0:
            return
        if self._pool is None:
            from evolution.evaluators import make_evaluator
            self._pool = make_evaluator("local", max(2, self.s.school_workers))
        self._futures[p["pid"]] = self._pool.submit(
            school_job, self._school_args(Genome.from_json(p["genotype"]), p["seed"]))

    def _releases(self) -> bool:
        """Release every pending child whose gestation is over (in conception order)."""
        due = [p for p in self.pending if p["release"] <= self.tick_count]
        for p in due:
            fut = self._futures.pop(p["pid"], None)
            if fut is not None:
                body, reports = fut.result()
            else:
                body, reports = school_job(self._school_args(Genome.from_json(p["genotype"]),
                                                             p["seed"]))
            self.pending.remove(p)
            self._release(p, body, reports)
        return bool(due)

    def _release(self, p: dict, body: Genome, reports: list) -> Individual:
        """Build the schooled child ``p`` in the world and log its birth."""
        genotype = Genome.from_json(p["genotype"])
        parents = tuple(p["parents"])
        ind = Individual(id=self.next_id, genotype=genotype, body=body, parents=parents,
                         birth_tick=self.tick_count, energy=float(p["energy"]))
        self.next_id += 1
        ind.calibrate_at = self.tick_count + self.window
        ind.next_check = ind.calibrate_at + self.window
        near = p["near"] if self.s.mating.birthplace == "parents" else None
        self._place(ind, None if near is None else np.asarray(near))
        self.living.append(ind)
        self.lineage.born(LineageEntry(ind.id, list(parents), self.tick_count,
                                       genotype.num_modules, genotype.hash()))
        self.counts["births" if parents else "founders"] += 1   # births: children of matings
        self.events.append({"event": "birth", "tick": self.tick_count,
                            "sim_s": self.tick_count * self.dt, "id": ind.id,
                            "parents": list(parents), "num_modules": genotype.num_modules,
                            "energy": ind.energy, "newborn_speed": p["newborn_speed"],
                            "conceived": p["conceived"], "genome": genotype.to_json(None)})
        self.counts["school_stages"] += len(reports)
        self.counts["school_gain_sum"] += float(sum(r.after - r.before for r in reports))
        self.events.append({"event": "school", "tick": self.tick_count, "id": ind.id,
                            "stages": [r.to_dict() for r in reports],
                            "rollouts": sum(r.rollouts for r in reports)})
        return ind

    def _draw_founder(self) -> tuple[Genome, float] | None:
        """A random viable genome whose modules the bank has (taken from it), with its
        viability-test speed; None after :data:`INITIAL_TRIES` tries."""
        s = self.s
        for _ in range(INITIAL_TRIES):
            g = random_genome(self.rng, max_modules=s.max_modules, max_depth=s.max_depth,
                              min_modules=2)
            need = module_counts(g)
            if not self.bank.can_supply(need):
                continue
            v = viability_test(g, s.viability, substeps=s.substeps, max_modules=s.max_modules,
                               physics=s.physics)
            if not v.viable:
                continue
            self.bank.take(need)
            return g, v.speed
        return None

    def _rebuild_batch(self) -> None:
        """Rebuild the brain batch and padded arrays after the population changed."""
        if self.brains is not None and self._batch_ids:
            phi = self.brains.phi.numpy()
            by_id = {i.id: i for i in self.living}
            for row, iid in enumerate(self._batch_ids):
                ind = by_id.get(iid)
                if ind is not None and not ind.fresh_brain:
                    ind.phase = phi[row, :self._batch_dofs[row]].copy()
        for ind in self.living:
            if ind.fresh_brain:
                ind.phase = None
                ind.fresh_brain = False
        self._batch_ids = [i.id for i in self.living]
        if not self.living:
            self.brains, self._pad, self._q = None, None, None
            self._batch_dofs = []
            return
        self.brains = BrainBatch([i.body for i in self.living], self.dt)
        self._batch_dofs = list(self.brains.dofs)
        phi = self.brains.phi.clone()
        for row, ind in enumerate(self.living):
            if ind.phase is not None:
                k = len(ind.phase)
                phi[row, :k] = _tensor(ind.phase)
        self.brains.phi = phi
        robots = [i.robot for i in self.living]
        self._keys = [dof_keys(i.body) for i in self.living]
        self._pad = pad_robots(robots, self.brains.d, [i.locked for i in self.living], self._keys)
        self._q = read_joints(robots, self.brains.d)[0]

    # -- the tick -------------------------------------------------------------------------
    def tick(self, actions: dict[int, np.ndarray] | None = None) -> None:
        """Advance the world one tick (see the module docstring). ``actions`` maps an
        individual's id to joint targets (rad, one per DOF) that replace its brain's."""
        s = self.s
        changed = False
        if self.living:
            robots = [i.robot for i in self.living]
            _, _, inputs = sense(robots, shared_world=True)
            targets = self.brains.step(inputs)
            if actions:
                for row, ind in enumerate(self.living):
                    a = actions.get(ind.id)
                    if a is not None:
                        k = ind.robot.num_dof
                        targets[row, :k] = np.asarray(a, dtype=float)[:k]
            drive(robots, targets, self._q, self._pad)
            self.world.step(s.substeps)
            pos, rot = head_poses(robots)
            self._poses = (pos, rot)         # the fault detector's senses reuse them
            q, qd, tau = read_joints(robots, self.brains.d)
            self._q = q
            mask = self._pad.mask
            xy = pos[:, :2]
            prev = np.array([i.prev_xy for i in self.living])
            vel = (xy - prev) / self.dt
            tgt = np.clip(targets, -self._pad.limits, self._pad.limits)
            self._targets = tgt              # the fault detector's joint figures
            ndof = np.maximum(mask.sum(axis=1), 1)
            track = (np.abs(tgt - q) * mask).sum(axis=1) / ndof
            power = (np.abs(tau * qd) * mask).sum(axis=1)
            nmod = np.array([i.num_modules for i in self.living], dtype=float)
            cost = (s.energy.living_cost * nmod + s.energy.actuation_cost * power) * self.dt
            energy = np.array([i.energy for i in self.living]) - cost
            room = np.maximum(s.energy.maximum - energy, 0.0)
            gain, self.arena.stock = feed(self.arena.stock, self.arena.sources, xy, room,
                                          s.sources, self.dt)
            energy = energy + gain
            if s.selection.mode == "random":
                energy = np.maximum(energy, 0.0)     # the control: hunger does not kill
            self.counts["window_intake"] += float(gain.sum())
            self.counts["window_robot_s"] += len(self.living) * self.dt
            for row, ind in enumerate(self.living):
                ind.prev_xy = xy[row].copy()
                ind.velocity = ind.velocity + self.alpha * (vel[row] - ind.velocity)
                ind.track += self.alpha * (float(track[row]) - ind.track)
                ind.energy = float(energy[row])
                ind.gathered += float(gain[row])
            if s.inworld.enabled:
                changed |= self._learn_in_world(xy)
            changed |= self._faults_and_repair()
            changed |= (self._mating() if s.selection.mode == "natural"
                        else self._random_mating())
        else:
            _, self.arena.stock = feed(self.arena.stock, self.arena.sources, np.zeros((0, 2)),
                                       np.zeros(0), s.sources, self.dt)
        changed |= self._releases()
        changed |= self._deaths()
        if changed:
            self._rebuild_batch()
        self.tick_count += 1
        self.counts["max_population"] = max(self.counts["max_population"], len(self.living))
        if not self.living and not self.extinct:
            self.extinct = True
            self.events.append({"event": "extinction", "tick": self.tick_count})

    def _learn_in_world(self, xy: np.ndarray) -> bool:
        """End the in-world learning windows that are due and set the next brains
        (:mod:`ecosystem.inworld`); True when a brain changed."""
        cfg = self.s.inworld
        w = self.s.to_ticks(cfg.window)
        t = self.tick_count
        changed = False
        for row, ind in enumerate(self.living):
            lr = ind.learner
            if lr is None:
                ind.learner = inworld.start(param_vector(ind.body), t, xy[row], ind.gathered)
                continue
            if t - lr.start_tick < w:
                continue
            p = param_vector(ind.body)
            if len(p) != len(lr.running) or not np.array_equal(p, lr.running):
                ind.learner = inworld.start(p, t, xy[row], ind.gathered)   # changed elsewhere
                continue
            f = inworld.window_fitness(lr, cfg.fitness, xy[row], ind.gathered, w * self.dt)
            nxt = inworld.advance(lr, f, self.rng, param_bounds(ind.body), cfg.sigma, t,
                                  xy[row], ind.gathered)
            self.counts["inworld_windows"] = self.counts.get("inworld_windows", 0) + 1
            if lr.trial and nxt.incumbent == lr.running:
                self.counts["inworld_accepted"] = self.counts.get("inworld_accepted", 0) + 1
            if nxt.running != lr.running:
                ind.body = with_params(ind.body, np.asarray(nxt.running))
                # the brain as built (clipped to its bounds) is what the window runs
                nxt = replace(nxt, running=tuple(float(v) for v in param_vector(ind.body)))
                changed = True
            ind.learner = nxt
        return changed

    def _faults_and_repair(self) -> bool:
        """Draw faults; add this tick's senses to every robot's detection window and judge
        the windows that end now (:mod:`ecosystem.repair`)."""
        s, t = self.s, self.tick_count
        fs = s.faults
        changed = False
        draws = self.rng.random(len(self.living))
        robots = [i.robot for i in self.living]
        blocked, up = senses(robots, self.world.client, fs.clearance, self._poses)
        ndof = self._pad.mask.sum(axis=1)
        for row, ind in enumerate(list(self.living)):
            if (ind.fault is None and t >= ind.calibrate_at and fs.rate > 0
                    and draws[row] < fs.rate * self.dt):
                changed |= self._inject(ind)
            if t < ind.calibrate_at:         # still settling after its release
                continue
            k = int(ndof[row])
            ind.window.add(self._keys[row], self._q[row, :k], self._targets[row, :k],
                           bool(blocked[row]), ind.speed, ind.track, up[row])
            if t >= ind.next_check:
                ind.next_check = t + self.window
                changed |= self._check_window(ind)
        return changed

    def _check_window(self, ind: Individual) -> bool:
        """The end of ``ind``'s detection window: finish a repair in progress, judge the
        window, learn the free-space expectation from a healthy free one, repair after
        ``confirm`` abnormal ones in a row."""
        fs = self.s.faults
        win, ind.window = ind.window, Window()
        if ind.fault is not None and ind.fault.get("repaired_at") is not None:
            self._finish_repair(ind)
        if win.ticks < max(1, self.window // 2):     # too little of it to judge
            return False
        v = assess(win, ind.expected_speed, ind.expected_track, ind.expected_up,
                   ind.learnt_windows, ind.known_locked, fs)
        changed = False
        if v.state == "healthy":
            ind.suspicion = 0
            ind.expected_speed = learn(ind.expected_speed, win.speed, fs.learn_rate)
            ind.expected_track = learn(ind.expected_track, win.track, fs.learn_rate)
            ind.expected_up = learn_up(ind.expected_up, win.up, fs.learn_rate)
            ind.learnt_windows += 1
        elif v.state == "abnormal":
            ind.suspicion += 1
            if ind.suspicion >= fs.confirm:
                ind.suspicion = 0
                changed = self._repair(ind, v)
        ind.suspect = ind.suspicion > 0
        return changed

    def _inject(self, ind: Individual) -> bool:
        f = draw_fault(ind.body, ind.locked, self.rng, self.s.faults)
        if f is None:
            return False
        self.counts["faults"] += 1
        f.update(tick=self.tick_count, speed_before=ind.speed, repaired_at=None)
        ind.fault = f
        ev = {"event": "fault", "tick": self.tick_count, "id": ind.id, "kind": f["kind"],
              "speed_before": ind.speed}
        if f["kind"] == "lock":
            ind.locked.add((f["dof"][0], int(f["dof"][1])))
            ev["dof"] = f["dof"]
        else:
            new, mtype = detach(ind.body, f["path"])
            ind.locked = {k for k in ind.locked if k[0] != f["path"]}
            ind.known_locked = {k for k in ind.known_locked if k[0] != f["path"]}
            self._rebuild_body(ind, new)
            self.bank.give({mtype: 1})
            ev["path"], ev["module"] = f["path"], mtype
        self.events.append(ev)
        return True

    def _rebuild_body(self, ind: Individual, body: Genome) -> None:
        """Replace ``ind``'s body in the world by ``body`` where the head stands."""
        pos, orn = pb.getBasePositionAndOrientation(ind.robot.body,
                                                    physicsClientId=self.world.client)
        yaw = pb.getEulerFromQuaternion(orn)[2]
        remove(ind.robot)
        ind.body = body
        ind.robot = build(body, self.world, (pos[0], pos[1]), yaw)
        self._lift(ind)
        ind.fresh_brain = True

    def _repair(self, ind: Individual, verdict: Verdict | None = None) -> bool:
        """The detector fired: count it (a detection when ``ind`` carries an injected fault,
        else a false alarm) and re-learn; the free-space expectation is learnt afresh."""
        s = self.s
        new, rep = relearn(ind.body, ind.locked, s.school, s.faults, self.rng,
                           substeps=s.substeps, physics=s.physics)
        self.counts["repairs"] += 1
        hit = "faults_detected" if ind.fault is not None else "false_alarms"
        self.counts[hit] = self.counts.get(hit, 0) + 1
        f = ind.fault if ind.fault is not None else {"kind": "none", "tick": None,
                                                     "speed_before": ind.expected_speed}
        f.update(repaired_at=self.tick_count, speed_after_fault=ind.speed,
                 sandbox_before=rep.before, sandbox_after=rep.after, rollouts=rep.rollouts)
        if verdict is not None:
            f["signs"] = {"slow": verdict.slow, "free": verdict.free, "tipped": verdict.tipped,
                          "stuck": [list(k) for k in verdict.stuck]}
        ind.fault = f
        ind.known_locked = set(ind.locked)   # re-learning with them was the diagnosis
        ind.expected_speed = ind.expected_track = ind.expected_up = None
        ind.learnt_windows = 0
        if rep.after > rep.before:
            ind.body = new
            ind.fresh_brain = True
            return True
        return False

    def _finish_repair(self, ind: Individual) -> None:
        f = ind.fault
        self.events.append({"event": "repair", "tick": self.tick_count, "id": ind.id,
                            "fault": f["kind"], "fault_tick": f["tick"],
                            "repair_tick": f["repaired_at"],
                            "speed_before": f["speed_before"],
                            "speed_after_fault": f["speed_after_fault"],
                            "speed_after_repair": ind.speed,
                            "sandbox_before": f["sandbox_before"],
                            "sandbox_after": f["sandbox_after"], "rollouts": f["rollouts"],
                            "signs": f.get("signs")})
        self.counts["repairs_done"] += 1
        if f["kind"] != "none":
            self.counts["recovery_n"] += 1
            self.counts["recovery_sum"] += float(ind.speed - f["speed_after_fault"])
        ind.fault = None

    def repair_figures(self) -> dict:
        """The fault detector's precision and recall so far (:func:`ecosystem.repair.
        repair_figures`): ``repair_precision``, ``repair_recall``, ``false_alarms``,
        ``faults_injected``, ``faults_detected`` (and ``repairs_started``); a ratio is None
        while its denominator is 0."""
        return repair_figures(self.counts)

    def _mating(self) -> bool:
        s, t = self.s, self.tick_count
        inds = self.living
        xy = np.array([i.prev_xy for i in inds])
        pairs = mating_pairs(inds, xy, t, s.mating, self.dt)
        changed = False
        for i, j in pairs:
            a, b = inds[i], inds[j]
            a.last_mating = b.last_mating = t
            self.counts["matings"] += 1
            ev = {"event": "mating", "tick": t, "ids": [a.id, b.id]}
            self.events.append(ev)
            if (s.max_individuals is not None
                    and self.next_id + len(self.pending) >= s.max_individuals):
                ev["outcome"] = "capacity"
                continue
            if self._breed(a, b, ev):
                changed = True
        return changed

    def _breed(self, a: Individual, b: Individual, ev: dict) -> bool:
        """The child of ``a`` and ``b``: genome, modules from the bank, viability test, energy
        from the parents, conception (``ev``, the mating event, gets the outcome). Returns
        whether the population changed (a child born now, or robots recycled to make room)."""
        s, t = self.s, self.tick_count
        g = child_genome(heritable(a, s.mating), heritable(b, s.mating), self.rng,
                         mutation=s.mating.mutation)
        need = module_counts(g)
        changed = False
        if s.selection.mode == "random":
            changed = self._make_room(need, (a.id, b.id))
        if not self.bank.can_supply(need):
            ev["outcome"] = "no_modules"
            self.counts["no_modules"] += 1
            return changed
        v = viability_test(g, s.viability, substeps=s.substeps, max_modules=s.max_modules,
                           physics=s.physics)
        if not v.viable:
            ev["outcome"] = "miscarriage"
            self.counts["miscarriages"] += 1
            self.events.append({"event": "miscarriage", "tick": t, "parents": [a.id, b.id],
                                "reason": v.reason, "speed": v.speed,
                                "num_modules": g.num_modules})
            return changed
        self.bank.take(need)
        share = s.mating.energy_share
        e = share * a.energy + share * b.energy
        a.energy *= 1 - share
        b.energy *= 1 - share
        a.children += 1
        b.children += 1
        n0 = len(self.living)
        self._conceive(g, (a.id, b.id), min(e, s.energy.maximum),
                       (a.prev_xy + b.prev_xy) / 2, v.speed)
        ev["outcome"] = "birth" if len(self.living) > n0 else "conceived"
        if len(self.living) > n0:
            ev["child"] = self.living[-1].id
        return changed or len(self.living) > n0

    def _random_mating(self) -> bool:
        """The control's reproduction (``selection.mode = "random"``): with probability
        ``birth_rate * dt`` this tick, two living robots drawn uniformly mate, whatever their
        energy, position or speed."""
        s, t = self.s, self.tick_count
        if len(self.living) < 2 or self.rng.random() >= s.selection.birth_rate * self.dt:
            return False
        if s.max_individuals is not None and self.next_id + len(self.pending) >= s.max_individuals:
            return False
        i, j = self.rng.choice(len(self.living), size=2, replace=False)
        a, b = self.living[int(i)], self.living[int(j)]
        a.last_mating = b.last_mating = t
        self.counts["matings"] += 1
        ev = {"event": "mating", "tick": t, "ids": [a.id, b.id], "random": True}
        self.events.append(ev)
        return self._breed(a, b, ev)

    def _make_room(self, need: dict[str, int], keep: tuple[int, ...]) -> bool:
        """The control's recycling: while the bank cannot supply ``need``, a uniformly drawn
        living robot other than ``keep`` dies (cause ``culled``) and its modules return."""
        changed = False
        while not self.bank.can_supply(need):
            others = [k for k, ind in enumerate(self.living) if ind.id not in keep]
            if not others:
                break
            self._die(self.living[others[int(self.rng.integers(len(others)))]], "culled")
            self.counts["culled"] += 1
            changed = True
        return changed

    def _deaths(self) -> bool:
        t = self.tick_count
        hunger = self.s.selection.mode == "natural"
        dead = [(ind, "energy" if hunger and ind.energy <= 0 else "age")
                for ind in self.living
                if (hunger and ind.energy <= 0) or ind.age(t) >= self.max_age]
        for ind, cause in dead:
            self._die(ind, cause)
        return bool(dead)

    def _die(self, ind: Individual, cause: str) -> None:
        """Remove ``ind`` from the world; its modules go back to the bank."""
        t = self.tick_count
        remove(ind.robot)
        ind.robot = None
        self.bank.give(ind.modules)
        self.counts["deaths"] += 1
        self.lineage.died(ind.id, t, cause, ind.gathered)
        self.events.append({"event": "death", "tick": t, "id": ind.id, "cause": cause,
                            "age": ind.age(t) * self.dt, "children": ind.children,
                            "gathered": ind.gathered, "num_modules": ind.body.num_modules})
        self.living = [i for i in self.living if i is not ind]

    # -- figures ----------------------------------------------------------------------------
    def world_modules(self) -> int:
        return sum(i.num_modules for i in self.living)

    def conservation_error(self) -> dict[str, int]:
        """By type, bank + living - provision (zeros when modules are conserved)."""
        return conservation_error(self.bank, [i.modules for i in self.living]
                                  + [module_counts(Genome.from_json(p["genotype"]))
                                     for p in self.pending], self.provision)

    def stats(self) -> dict:
        """The periodic figures (see the experiment kind's records). ``intake_rate`` is the
        energy eaten per living robot per second since the previous call (J/s), so calling
        this starts a new window."""
        e = [i.energy for i in self.living]
        v = [i.speed for i in self.living]
        c = self.counts
        intake = c["window_intake"] / c["window_robot_s"] if c.get("window_robot_s") else 0.0
        c["window_intake"], c["window_robot_s"] = 0.0, 0.0
        out = {"tick": self.tick_count, "sim_s": self.tick_count * self.dt,
               "population": self.population, "pending": len(self.pending),
               "intake_rate": float(intake),
               "mean_modules": float(np.mean([i.body.num_modules for i in self.living]))
               if self.living else 0.0,
               "births": self.counts["births"], "deaths": self.counts["deaths"],
               "miscarriages": self.counts["miscarriages"], "matings": self.counts["matings"],
               "faults": self.counts["faults"], "repairs": self.counts["repairs_done"],
               "repairs_started": self.counts["repairs"],
               "bank_modules": self.bank.total, "world_modules": self.world_modules(),
               "mean_energy": float(np.mean(e)) if e else 0.0,
               "max_energy": float(np.max(e)) if e else 0.0,
               "mean_speed": float(np.mean(v)) if v else 0.0,
               "diversity": diversity([i.body for i in self.living]),
               "source_stock": float(self.arena.stock.sum())}
        if self.s.inworld.enabled:         # in-world learning windows scored, trials kept
            out["inworld_windows"] = self.counts.get("inworld_windows", 0)
            out["inworld_accepted"] = self.counts.get("inworld_accepted", 0)
        return out

    def positions(self) -> dict:
        """Every living robot's ``[id, x, y, yaw]`` (m, rad) and the sources' stock (J)."""
        rows = []
        if self.living:
            pos, rot = head_poses([i.robot for i in self.living])
            yaw = np.arctan2(rot[:, 1, 0], rot[:, 0, 0])
            rows = [[i.id, round(float(p[0]), 3), round(float(p[1]), 3), round(float(y), 3)]
                    for i, p, y in zip(self.living, pos, yaw)]
        return {"tick": self.tick_count, "sim_s": self.tick_count * self.dt, "robots": rows,
                "stock": [round(float(x), 2) for x in self.arena.stock]}

    def arena_record(self) -> dict:
        """The arena as plain values (m): size, sources, feeding radius, obstacles and the
        share of the floor within feeding range."""
        from ecosystem.settings import feeding_fraction
        a = self.s.arena
        return {"size": a.size, "sources": self.arena.sources.round(3).tolist(),
                "source_radius": self.s.sources.radius,
                "obstacles": self.arena.obstacles.round(3).tolist(),
                "obstacle_size": a.obstacle_size, "rough_rms": a.rough_rms,
                "feeding_fraction": feeding_fraction(a.size, len(self.arena.sources),
                                                     self.s.sources.radius,
                                                     self.arena.sources)}

    def drain_events(self) -> list[dict]:
        out, self.events = self.events, []
        return out

    # -- checkpoint -------------------------------------------------------------------------
    def snapshot(self) -> dict:
        """The whole state as JSON values and numpy arrays (see the module docstring)."""
        self._rebuild_batch()            # phases into the individuals
        c = self.world.client
        base = np.zeros((len(self.living), 13))
        jq, jqd = [], []
        for row, ind in enumerate(self.living):
            b = ind.robot.body
            p, o = pb.getBasePositionAndOrientation(b, physicsClientId=c)
            lv, av = pb.getBaseVelocity(b, physicsClientId=c)
            base[row] = [*p, *o, *lv, *av]
            for j in range(pb.getNumJoints(b, physicsClientId=c)):
                if pb.getJointInfo(b, j, physicsClientId=c)[2] == pb.JOINT_REVOLUTE:
                    st = pb.getJointState(b, j, physicsClientId=c)
                    jq.append(st[0])
                    jqd.append(st[1])
        lay = self.arena.layout()
        return {"tick": self.tick_count, "next_id": self.next_id, "counts": dict(self.counts),
                "extinct": self.extinct, "rng": self.rng.bit_generator.state,
                "bank": dict(self.bank.stock), "lineage": self.lineage.to_state(),
                "individuals": [i.to_state() for i in self.living],
                "arena_obstacles": lay["obstacles"], "arena_rubble": lay["rubble"],
                "arena_sources": lay["sources"], "arena_stock": lay["stock"],
                "arena_terrain_seed": lay["terrain_seed"],
                "pending": [dict(p) for p in self.pending], "next_pending": self.next_pending,
                "phys_base": base, "phys_q": np.asarray(jq, dtype=float),
                "phys_qd": np.asarray(jqd, dtype=float)}

    def _restore(self, st: dict) -> None:
        self.rng = np.random.default_rng()
        self.rng.bit_generator.state = st["rng"]
        self.arena = Arena(self.s.arena, self.s.sources, layout={
            "obstacles": st["arena_obstacles"], "rubble": st["arena_rubble"],
            "sources": st["arena_sources"], "stock": st["arena_stock"],
            "terrain_seed": st.get("arena_terrain_seed", 0)})
        if self.world is None:
            self._make_world()
        self.pending = [dict(p) for p in st.get("pending", [])]
        self.next_pending = int(st.get("next_pending", 0))
        for p in self.pending:             # futures of this very world survive a rebuild
            if p["pid"] not in self._futures:
                self._submit(p)
        self.bank = OrganBank({k: int(v) for k, v in st["bank"].items()})
        self.lineage = Lineage.from_state(st["lineage"])
        self.tick_count = int(st["tick"])
        self.next_id = int(st["next_id"])
        self.counts = dict(st["counts"])
        for k in ("culled", "window_intake", "window_robot_s"):
            self.counts.setdefault(k, 0)
        self.extinct = bool(st["extinct"])
        for ind in self.living:
            if ind.robot is not None:
                remove(ind.robot)
        self.world.reset()
        self.arena.build(self.world)
        self.living = [Individual.from_state(d) for d in st["individuals"]]
        c = self.world.client
        base = np.asarray(st["phys_base"], dtype=float).reshape(-1, 13)
        jq, jqd = np.asarray(st["phys_q"], dtype=float), np.asarray(st["phys_qd"], dtype=float)
        k = 0
        for row, ind in enumerate(self.living):
            ind.robot = build(ind.body, self.world, (float(base[row, 0]), float(base[row, 1])))
            b = ind.robot.body
            pb.resetBasePositionAndOrientation(b, base[row, 0:3].tolist(),
                                               base[row, 3:7].tolist(), physicsClientId=c)
            pb.resetBaseVelocity(b, base[row, 7:10].tolist(), base[row, 10:13].tolist(),
                                 physicsClientId=c)
            for j in range(pb.getNumJoints(b, physicsClientId=c)):
                if pb.getJointInfo(b, j, physicsClientId=c)[2] == pb.JOINT_REVOLUTE:
                    pb.resetJointState(b, j, float(jq[k]), float(jqd[k]), physicsClientId=c)
                    k += 1
        self.brains = None
        self._batch_ids = []
        self._rebuild_batch()

    def canonicalize(self) -> dict:
        """Rebuild the world from its own snapshot (see the module docstring); returns the
        snapshot, ready to be saved as a checkpoint."""
        st = self.snapshot()
        self._restore(st)
        return st

    def close(self) -> None:
        for ind in self.living:
            if ind.robot is not None:
                remove(ind.robot)
                ind.robot = None
        self.world.close()
        if self._pool is not None:
            self._pool.close()
            self._pool = None

    def __enter__(self) -> "Ecosystem":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _tensor(x: np.ndarray):
    import torch

    return torch.as_tensor(np.asarray(x, dtype=float), dtype=torch.float64)
