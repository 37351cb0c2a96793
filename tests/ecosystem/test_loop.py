"""The hands-free loop: conservation at every tick, death and recycling, extinction, batching,
determinism and exact continuation from a snapshot."""

import json

import numpy as np
import pybullet as pb
import pytest

from ecosystem import Ecosystem, descriptor, diversity
from tests.ecosystem.conftest import tick_events, tiny


def _bodies(eco):
    return pb.getNumBodies(physicsClientId=eco.world.client)


def test_modules_are_conserved_at_every_tick_through_births_deaths_and_faults():
    s = tiny(max_age=6.0, faults={"rate": 2.0, "p_lock": 0.3},
             mating={"min_age": 0.5, "min_energy": 10.0, "cooldown": 0.5, "range": 2.5,
                     "choosiness": 0.0})
    eco = Ecosystem(s, 1)
    statics = 1 + len(eco.arena.bodies)          # ground plane + arena
    seen, kinds = set(), set()
    try:
        for _ in range(260):
            eco.tick()
            for e in eco.drain_events():
                seen.add(e["event"])
                if e["event"] == "fault":
                    kinds.add(e["kind"])
            assert all(v == 0 for v in eco.conservation_error().values())
            assert eco.bank.total + eco.world_modules() == sum(s.bank.values())
            assert _bodies(eco) == statics + eco.population      # no leaked bodies
    finally:
        eco.close()
    # the run exercised what conservation must survive
    assert {"death", "fault"} <= seen and "detach" in kinds
    assert "birth" in seen and eco.counts["deaths"] >= 3


def test_death_by_age_returns_the_body_modules_and_is_logged():
    s = tiny(max_age=1.0, initial_population=2, mating={"min_energy": 1000.0})
    eco = Ecosystem(s, 0)
    try:
        for _ in range(s.to_ticks(1.0) + 1):
            eco.tick()
        ev = eco.drain_events()
        deaths = [e for e in ev if e["event"] == "death"]
        assert len(deaths) == 2 and all(e["cause"] == "age" for e in deaths)
        assert eco.population == 0 and eco.extinct
        assert [e["event"] for e in ev].count("extinction") == 1
        assert eco.bank.stock == s.bank
        assert all(eco.lineage.entries[e["id"]].death_tick is not None for e in deaths)
        # the world goes on without robots: extinction is an outcome, not a crash
        eco.tick()
        assert eco.tick_count == s.to_ticks(1.0) + 2
    finally:
        eco.close()


def test_energy_death_when_living_costs_exceed_the_battery():
    s = tiny(energy={"initial": 1.0, "living_cost": 5.0}, mating={"min_energy": 1000.0},
             sources={"count": 1, "feed_rate": 1e-6, "regrow": 0.0})
    with Ecosystem(s, 0) as eco:
        for _ in range(20):
            eco.tick()
        deaths = [e for e in eco.drain_events() if e["event"] == "death"]
        assert deaths and all(e["cause"] == "energy" for e in deaths)
        assert eco.population == 0


def test_one_brain_batch_steps_every_living_robot():
    with Ecosystem(tiny(), 2) as eco:
        eco.tick()
        assert eco.population >= 3
        assert eco.brains.n == eco.population
        assert eco.brains.d == max(i.robot.num_dof for i in eco.living)
        assert eco._batch_ids == [i.id for i in eco.living]


def test_same_seed_same_trajectory():
    def go():
        with Ecosystem(tiny(faults={"rate": 1.0}), 4) as eco:
            out = []
            for _ in range(60):
                eco.tick()
                out.append(json.dumps(eco.stats()))
                out += [json.dumps(e) for e in eco.drain_events()]
            return out
    assert go() == go()


def test_snapshot_restore_continues_exactly_like_the_canonicalized_run():
    s = tiny(faults={"rate": 1.0})

    def go(split):
        eco = Ecosystem(s, 7)
        out = []
        for _ in range(80):
            eco.tick()
            out.append(eco.stats())
            out += eco.drain_events()
            if eco.tick_count == 40:
                st = eco.canonicalize()
                if split:
                    plain = json.loads(json.dumps(
                        {k: v for k, v in st.items() if not isinstance(v, np.ndarray)}))
                    plain.update({k: v.copy() for k, v in st.items()
                                  if isinstance(v, np.ndarray)})
                    eco.close()
                    eco = Ecosystem(s, 999, state=plain)     # the seed no longer matters
        eco.close()
        return out

    assert go(False) == go(True)


def test_diversity_is_the_mean_pairwise_descriptor_distance():
    from modules import random_genome
    rng = np.random.default_rng(0)
    gs = [random_genome(rng, max_modules=6) for _ in range(4)]
    d = [descriptor(g) for g in gs]
    total = sum(np.linalg.norm(d[i] - d[j]) for i in range(4) for j in range(4) if i != j)
    assert diversity(gs) == pytest.approx(total / 12)
    assert diversity(gs[:1]) == 0.0


def test_a_birth_needs_the_child_modules_in_the_bank():
    # every head is in a robot: matings happen but no child can be built
    s = tiny(bank={"head": 3, "joint": 12, "brick": 6},
             mating={"min_age": 0.0, "min_energy": 1.0, "cooldown": 0.2, "range": 3.0,
                     "choosiness": 0.0})
    with Ecosystem(s, 0) as eco:
        events = tick_events(eco, 30)
        matings = [e for e in events if e["event"] == "mating"]
        assert matings and all(e["outcome"] == "no_modules" for e in matings)
        assert eco.counts["founders"] == 3 and eco.counts["births"] == 0
        assert eco.bank.stock["head"] == 0
