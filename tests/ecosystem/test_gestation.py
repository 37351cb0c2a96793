"""Gestation, school on workers and the control arm: the records do not depend on where the
school runs; selection removed means random pairs, no death of hunger and modules conserved."""

import numpy as np
import pytest

from ecosystem import Ecosystem, SchoolSettings
from ecosystem.school import school, school_job
from ecosystem.settings import PhysicsSettings
from modules.operators import random_genome
from tests.ecosystem.conftest import tiny


def _births(s, ticks):
    with Ecosystem(s, 0) as eco:
        out = []
        for _ in range(ticks):
            eco.tick()
            assert all(v == 0 for v in eco.conservation_error().values())
            out += [(e["id"], e["tick"], e["conceived"], e["genome"], e["newborn_speed"])
                    for e in eco.drain_events() if e["event"] == "birth"]
        return out, eco.stats()


def test_gestation_delays_birth_and_school_workers_change_nothing():
    fast = dict(mating={"min_age": 0.2, "min_energy": 5.0, "cooldown": 0.5, "range": 3.0,
                        "choosiness": 0.0})
    serial, st0 = _births(tiny(gestation=0.5, **fast), 120)
    pooled, st1 = _births(tiny(gestation=0.5, school_workers=1, **fast), 120)
    assert serial == pooled and st0 == st1
    children = [b for b in serial if b[2] > 0 or b[1] > 0]
    assert children, "the test world produced no child"
    assert all(tick - conceived == 15 for _, tick, conceived, _, _ in children)   # 0.5 s


def test_school_job_is_school_with_its_own_seed():
    g = random_genome(np.random.default_rng(3), max_modules=4, max_depth=2, min_modules=2)
    cfg = SchoolSettings(generations=1, offspring=2, seconds=0.3, stages=("move",))
    phys = PhysicsSettings()
    a, ra = school_job((g.to_json(None), cfg.model_dump(mode="json"), 7, 8,
                        phys.model_dump(mode="json")))
    b, rb = school(g, cfg, np.random.default_rng(7), substeps=8, physics=phys)
    assert a.to_json(None) == b.to_json(None) and ra == rb


def test_random_selection_ignores_energy_and_conserves_modules():
    s = tiny(selection={"mode": "random", "birth_rate": 3.0},
             energy={"living_cost": 50.0}, bank={"head": 4, "joint": 10, "brick": 6})
    with Ecosystem(s, 1) as eco:
        events = []
        for _ in range(150):
            eco.tick()
            assert all(v == 0 for v in eco.conservation_error().values())
            assert all(i.energy >= 0 for i in eco.living)
            events += eco.drain_events()
    deaths = [e for e in events if e["event"] == "death"]
    assert all(e["cause"] in ("age", "culled") for e in deaths)     # living_cost 50 W kills
    matings = [e for e in events if e["event"] == "mating"]
    assert matings and all(e["random"] for e in matings)
    assert any(e["event"] == "birth" and e["parents"] for e in events)


@pytest.mark.parametrize("mode", ["natural", "random"])
def test_extinction_stays_a_logged_outcome(mode):
    s = tiny(energy={"initial": 1.0, "living_cost": 5.0}, max_age=0.5,
             mating={"min_energy": 1000.0}, selection={"mode": mode, "birth_rate": 0.001})
    with Ecosystem(s, 0) as eco:
        for _ in range(40):
            eco.tick()
        assert eco.extinct and any(e["event"] == "extinction" for e in eco.drain_events())


@pytest.mark.parametrize("birthplace", ["parents", "anywhere"])
def test_birthplace_near_the_parents_or_anywhere(birthplace):
    fast = dict(mating={"min_age": 0.2, "min_energy": 5.0, "cooldown": 0.5, "range": 10.0,
                        "choosiness": 0.0, "birthplace": birthplace})
    s = tiny(gestation=0.5, arena={"size": 6.0}, **fast)
    with Ecosystem(s, 0) as eco:
        placed = []
        place = eco._place

        def spy(ind, near):
            place(ind, near)
            placed.append((ind.parents, near, ind.prev_xy.copy()))

        eco._place = spy
        for _ in range(120):
            eco.tick()
    children = [(near, xy) for parents, near, xy in placed if parents]
    assert children, "the test world produced no child"
    if birthplace == "parents":     # within 1 m of the meeting point along each axis
        assert all(near is not None and np.all(np.abs(xy - near) <= 1.0 + 1e-9)
                   for near, xy in children)
    else:
        assert all(near is None for near, _ in children)
