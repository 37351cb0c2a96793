"""The hands-free ecosystem: one pybullet world, a living population and the tick loop.

One :meth:`Ecosystem.tick` (``substeps`` physics steps of 1/240 s) does, in order:

1. *act*: sense all heads and range sensors (one ray batch), step all brains as one
   :class:`modules.BrainBatch` (one batched computation), drive all motors, step physics;
2. *measure*: head speed and joint tracking error (EMAs), actuation power from the motors'
   torques and speeds;
3. *energy*: pay living (W per module) and actuation costs, feed at sources, regrow sources;
4. *faults and self-repair*: draw faults, run each robot's detector at the end of its window,
   re-learn in the sandbox when it fires, and log before/after/repair speeds
   (:mod:`ecosystem.repair`);
5. *mating and birth*: pairs that meet and are willing (:mod:`ecosystem.mating`) make a child
   genome; a birth needs the child's modules in the organ bank, a viability test in the sandbox
   (else a miscarriage) and the robot school; the child is built next to its parents with the
   energy its parents give it;
6. *death*: energy <= 0 or age >= ``max_age``: the body is removed and its modules go back to
   the bank.

The initial population is drawn at random (each genome must pass the viability test and find
its modules in the bank) with ages uniform in [0, max_age / 2], so that the first generation
does not die of age all at once. Nothing bounds the population but the world: births need energy (parents above
``min_energy``) and modules (the bank), deaths follow from energy and age. When everyone is
dead the run goes on (sources regrow, nothing happens) and :attr:`Ecosystem.extinct` is true.

Events (:attr:`Ecosystem.events`, drained by the caller) are dicts with ``event`` in
``birth``, ``death``, ``mating``, ``miscarriage``, ``fault``, ``repair``, ``school``,
``extinction``, the tick and the ids involved.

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

import numpy as np
import pybullet as pb

from ecosystem.control import dof_keys, drive, pad_robots, read_joints, sense
from ecosystem.individual import EMA_TAU, Individual
from ecosystem.lineage import Lineage, LineageEntry
from ecosystem.mating import child_genome, heritable, mating_pairs
from ecosystem.organ_bank import OrganBank, conservation_error, module_counts
from ecosystem.repair import (Verdict, Window, assess, detach, draw_fault, learn, learn_up,
                              relearn, repair_figures, senses)
from ecosystem.school import school
from ecosystem.settings import Settings
from ecosystem.viability import viability_test
from ecosystem.world import Arena, feed
from modules.brain import BrainBatch
from modules.genome import Genome, layout
from modules.operators import random_genome
from modules.phenotype import World, build, head_poses, remove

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
        self.world = World(friction=settings.arena.friction)
        self.provision = dict(settings.bank)
        self.events: list[dict] = []
        self.living: list[Individual] = []
        self.brains: BrainBatch | None = None
        self._batch_ids: list[int] = []
        self._batch_dofs: list[int] = []
        if state is None:
            self.rng = np.random.default_rng(seed)
            self.arena = Arena(settings.arena, settings.sources, self.rng)
            self.bank = OrganBank(self.provision)
            self.lineage = Lineage()
            self.tick_count = 0
            self.next_id = 0
            self.counts = {k: 0 for k in ("births", "founders", "deaths", "miscarriages", "matings",
                                          "faults", "repairs", "repairs_done", "no_modules",
                                          "max_population", "school_stages", "recovery_n")}
            self.counts.update(school_gain_sum=0.0, recovery_sum=0.0)
            self.extinct = False
            self.arena.build(self.world)
            for _ in range(settings.initial_population):
                self._spawn_initial()
            self._rebuild_batch()
        else:
            self._restore(state)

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
        if self.s.arena.rubble:
            pos, orn = pb.getBasePositionAndOrientation(ind.robot.body,
                                                        physicsClientId=self.world.client)
            pb.resetBasePositionAndOrientation(
                ind.robot.body, [pos[0], pos[1], pos[2] + self.s.arena.rubble_height], orn,
                physicsClientId=self.world.client)

    def _new_individual(self, genotype: Genome, parents: tuple[int, ...], energy: float,
                        near: np.ndarray | None) -> Individual:
        """School ``genotype`` (its modules already taken from the bank), build and release."""
        body, reports = school(genotype, self.s.school, self.rng, substeps=self.s.substeps)
        ind = Individual(id=self.next_id, genotype=genotype, body=body, parents=parents,
                         birth_tick=self.tick_count, energy=float(energy))
        self.next_id += 1
        ind.calibrate_at = self.tick_count + self.window
        ind.next_check = ind.calibrate_at + self.window
        self._place(ind, near)
        self.living.append(ind)
        self.lineage.born(LineageEntry(ind.id, list(parents), self.tick_count,
                                       genotype.num_modules, genotype.hash()))
        self.counts["births" if parents else "founders"] += 1   # births: children of matings
        self.events.append({"event": "birth", "tick": self.tick_count, "id": ind.id,
                            "parents": list(parents), "num_modules": genotype.num_modules,
                            "energy": ind.energy, "genome": genotype.to_json(None)})
        self.counts["school_stages"] += len(reports)
        self.counts["school_gain_sum"] += float(sum(r.after - r.before for r in reports))
        self.events.append({"event": "school", "tick": self.tick_count, "id": ind.id,
                            "stages": [r.to_dict() for r in reports],
                            "rollouts": sum(r.rollouts for r in reports)})
        return ind

    def _spawn_initial(self) -> None:
        s = self.s
        for _ in range(INITIAL_TRIES):
            g = random_genome(self.rng, max_modules=s.max_modules, max_depth=s.max_depth,
                              min_modules=2)
            need = module_counts(g)
            if not self.bank.can_supply(need):
                continue
            v = viability_test(g, s.viability, substeps=s.substeps, max_modules=s.max_modules)
            if not v.viable:
                continue
            self.bank.take(need)
            ind = self._new_individual(g, (), s.energy.initial, None)
            # mixed ages, so that the first generation does not die of age all at once
            ind.birth_tick -= int(self.rng.integers(0, self.max_age // 2 + 1))
            self.lineage.entries[ind.id].birth_tick = ind.birth_tick
            return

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
            pos, _ = head_poses(robots)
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
            nmod = np.array([i.body.num_modules for i in self.living], dtype=float)
            cost = (s.energy.living_cost * nmod + s.energy.actuation_cost * power) * self.dt
            energy = np.array([i.energy for i in self.living]) - cost
            room = np.maximum(s.energy.maximum - energy, 0.0)
            gain, self.arena.stock = feed(self.arena.stock, self.arena.sources, xy, room,
                                          s.sources, self.dt)
            energy = energy + gain
            for row, ind in enumerate(self.living):
                ind.prev_xy = xy[row].copy()
                ind.velocity = ind.velocity + self.alpha * (vel[row] - ind.velocity)
                ind.track += self.alpha * (float(track[row]) - ind.track)
                ind.energy = float(energy[row])
                ind.gathered += float(gain[row])
            changed |= self._faults_and_repair()
            changed |= self._mating()
        else:
            _, self.arena.stock = feed(self.arena.stock, self.arena.sources, np.zeros((0, 2)),
                                       np.zeros(0), s.sources, self.dt)
        changed |= self._deaths()
        if changed:
            self._rebuild_batch()
        self.tick_count += 1
        self.counts["max_population"] = max(self.counts["max_population"], len(self.living))
        if not self.living and not self.extinct:
            self.extinct = True
            self.events.append({"event": "extinction", "tick": self.tick_count})

    def _faults_and_repair(self) -> bool:
        """Draw faults; add this tick's senses to every robot's detection window and judge
        the windows that end now (:mod:`ecosystem.repair`)."""
        s, t = self.s, self.tick_count
        fs = s.faults
        changed = False
        draws = self.rng.random(len(self.living))
        robots = [i.robot for i in self.living]
        blocked, up = senses(robots, self.world.client, fs.clearance)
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
                           substeps=s.substeps)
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
            if s.max_individuals is not None and self.next_id >= s.max_individuals:
                ev["outcome"] = "capacity"
                continue
            g = child_genome(heritable(a, s.mating), heritable(b, s.mating), self.rng,
                             mutation=s.mating.mutation)
            need = module_counts(g)
            if not self.bank.can_supply(need):
                ev["outcome"] = "no_modules"
                self.counts["no_modules"] += 1
                continue
            v = viability_test(g, s.viability, substeps=s.substeps, max_modules=s.max_modules)
            if not v.viable:
                ev["outcome"] = "miscarriage"
                self.counts["miscarriages"] += 1
                self.events.append({"event": "miscarriage", "tick": t, "parents": [a.id, b.id],
                                    "reason": v.reason, "speed": v.speed,
                                    "num_modules": g.num_modules})
                continue
            self.bank.take(need)
            share = s.mating.energy_share
            e = share * a.energy + share * b.energy
            a.energy *= 1 - share
            b.energy *= 1 - share
            a.children += 1
            b.children += 1
            child = self._new_individual(g, (a.id, b.id), min(e, s.energy.maximum),
                                         (a.prev_xy + b.prev_xy) / 2)
            ev["outcome"] = "birth"
            ev["child"] = child.id
            changed = True
        return changed

    def _deaths(self) -> bool:
        t = self.tick_count
        keep, changed = [], False
        for ind in self.living:
            cause = ("energy" if ind.energy <= 0 else
                     "age" if ind.age(t) >= self.max_age else None)
            if cause is None:
                keep.append(ind)
                continue
            remove(ind.robot)
            ind.robot = None
            self.bank.give(ind.modules)
            self.counts["deaths"] += 1
            self.lineage.died(ind.id, t, cause, ind.gathered)
            self.events.append({"event": "death", "tick": t, "id": ind.id, "cause": cause,
                                "age": ind.age(t) * self.dt, "children": ind.children,
                                "gathered": ind.gathered, "num_modules": ind.body.num_modules})
            changed = True
        self.living = keep
        return changed

    # -- figures ----------------------------------------------------------------------------
    def world_modules(self) -> int:
        return sum(i.body.num_modules for i in self.living)

    def conservation_error(self) -> dict[str, int]:
        """By type, bank + living - provision (zeros when modules are conserved)."""
        return conservation_error(self.bank, [i.modules for i in self.living], self.provision)

    def stats(self) -> dict:
        """The periodic figures (see the experiment kind's records)."""
        e = [i.energy for i in self.living]
        v = [i.speed for i in self.living]
        return {"tick": self.tick_count, "population": self.population,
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
                "phys_base": base, "phys_q": np.asarray(jq, dtype=float),
                "phys_qd": np.asarray(jqd, dtype=float)}

    def _restore(self, st: dict) -> None:
        self.rng = np.random.default_rng()
        self.rng.bit_generator.state = st["rng"]
        self.arena = Arena(self.s.arena, self.s.sources, layout={
            "obstacles": st["arena_obstacles"], "rubble": st["arena_rubble"],
            "sources": st["arena_sources"], "stock": st["arena_stock"]})
        self.bank = OrganBank({k: int(v) for k, v in st["bank"].items()})
        self.lineage = Lineage.from_state(st["lineage"])
        self.tick_count = int(st["tick"])
        self.next_id = int(st["next_id"])
        self.counts = dict(st["counts"])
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

    def __enter__(self) -> "Ecosystem":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _tensor(x: np.ndarray):
    import torch

    return torch.as_tensor(np.asarray(x, dtype=float), dtype=torch.float64)
