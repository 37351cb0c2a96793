"""Selection and inheritance figures of an ecosystem run (experiments/kinds/ecosystem/selection.py)
on hand-worked records."""

from __future__ import annotations

import numpy as np
import pytest

from experiments.kinds.ecosystem.selection import MIN_PAIRS, selection_figures, selection_summary

SPEEDS = [0.1, 0.2, 0.3, 0.4]          # founders' newborn speeds, m/s
CHILDREN = [0, 1, 1, 2]                # their lifetime children
GATHERED = [0.0, 5.0, 0.0, 10.0]       # J over their lives
FIRST_SEEN = [0.3, 0.8, 1.5, 3.0]      # m from the source at (0, 0); feeding radius 0.5 m


def _records() -> list[dict]:
    recs = [{"seed": 3, "event": "arena", "sources": [[0.0, 0.0]], "source_radius": 0.5}]
    for i, (v, w, g, d) in enumerate(zip(SPEEDS, CHILDREN, GATHERED, FIRST_SEEN)):
        recs.append({"seed": 3, "event": "birth", "id": i, "parents": [], "newborn_speed": v})
        recs.append({"seed": 3, "event": "death", "id": i, "children": w, "gathered": g})
    recs.append({"seed": 3, "event": "positions", "robots": [[i, d, 0.0, 0.0]
                                                             for i, d in enumerate(FIRST_SEEN)]})
    # later positions must not count: everyone next to the source
    recs.append({"seed": 3, "event": "positions", "robots": [[i, 0.0, 0.1, 0.0] for i in range(4)]})
    # six living children (no death record), speed = 0.5 x mid-parent + 0.05 exactly
    pairs = [(0, 1), (0, 2), (1, 3), (2, 3), (0, 3), (1, 2)]
    for k, (a, b) in enumerate(pairs):
        recs.append({"seed": 3, "event": "birth", "id": 4 + k, "parents": [a, b],
                     "newborn_speed": 0.5 * (SPEEDS[a] + SPEEDS[b]) / 2 + 0.05})
    # a control arm of the same seed: two lives with equal children, one pair only
    for i, v in ((0, 0.1), (1, 0.3)):
        recs.append({"seed": 3, "arm": "control", "event": "birth", "id": i, "parents": [],
                     "newborn_speed": v})
        recs.append({"seed": 3, "arm": "control", "event": "death", "id": i, "children": 1,
                     "gathered": 2.0})
    recs.append({"seed": 3, "arm": "control", "event": "birth", "id": 2, "parents": [0, 1],
                 "newborn_speed": 0.2})
    return recs


def test_selection_differential_heritability_and_birthplace_by_hand():
    evo, ctl = selection_figures(_records())
    assert (evo.seed, evo.arm, evo.lives) == (3, "evolution", 4)
    # S = mean((z - zbar)(w / wbar - 1)) with zbar = 0.25, wbar = 1: (0.15 + 0 + 0 + 0.15) / 4
    assert evo.differential == pytest.approx(0.075)
    z, w = np.array(SPEEDS), np.array(CHILDREN, float)
    assert evo.differential == pytest.approx(np.cov(z, w / w.mean(), bias=True)[0, 1])
    assert evo.standardized == pytest.approx(0.075 / np.sqrt(0.0125))
    assert evo.pairs == 6 and evo.heritability == pytest.approx(0.5)
    assert evo.response == pytest.approx(0.5 * 0.075)
    assert evo.fed_share == pytest.approx(0.5)
    assert evo.intake_fitness_corr == pytest.approx(np.corrcoef(GATHERED, CHILDREN)[0, 1])
    assert evo.speed_intake_corr == pytest.approx(np.corrcoef(SPEEDS, GATHERED)[0, 1])
    assert evo.birthplace_corr == pytest.approx(np.corrcoef(FIRST_SEEN, GATHERED)[0, 1])
    # bands of the feeding radius: [0, 0.5], (0.5, 1], (1, 2], (2, inf): one life each
    assert evo.band_counts == [1, 1, 1, 1] and evo.fed_by_distance == [0.0, 1.0, 0.0, 1.0]
    # the control: equal children select nothing, equal intake correlates with nothing, and
    # one parent-offspring pair is too few for a heritability
    assert ctl.arm == "control" and ctl.lives == 2
    assert ctl.differential == pytest.approx(0.0) and ctl.standardized == pytest.approx(0.0)
    assert ctl.intake_fitness_corr is None and ctl.pairs == 1 < MIN_PAIRS
    assert ctl.heritability is None and ctl.response is None
    assert ctl.birthplace_corr is None and ctl.band_counts == []      # no arena record


def test_selection_summary_means_over_seeds_per_arm():
    recs = _records()
    other = [{**r, "seed": 4} for r in recs if r.get("arm") is None]
    for r in other:                    # seed 4: children reversed, so S flips its sign
        if r["event"] == "death":
            r["children"] = CHILDREN[::-1][r["id"]]
    figs = selection_figures(recs + other)
    assert [(f.seed, f.arm) for f in figs] == [(3, "evolution"), (3, "control"), (4, "evolution")]
    out = selection_summary(figs)
    assert out["mean"]["evolution"]["seeds"] == 2
    assert out["mean"]["evolution"]["differential"] == pytest.approx(0.0)
    assert out["mean"]["control"]["heritability"] is None
    assert "parent_child" not in out["per_seed"][0]


def test_lives_without_children_select_nothing_and_no_lives_give_none():
    recs = [{"event": "birth", "id": i, "parents": [], "newborn_speed": 0.1 * i} for i in (1, 2)]
    recs += [{"event": "death", "id": i, "children": 0, "gathered": 0.0} for i in (1, 2)]
    (f,) = selection_figures(recs)
    assert f.lives == 2 and f.differential is None and f.fed_share == 0.0
    (g,) = selection_figures([{"event": "birth", "id": 0, "parents": [], "newborn_speed": 0.1}])
    assert g.lives == 0 and g.mean_speed is None and g.fed_share is None


def test_search_speed_of_lives_born_away_from_food_by_hand():
    # one source at (0, 0), feeding radius 0.5 m; head positions at 0, 10 and 20 s
    tracks = {0: [(0, 2.0, 0.0), (10, 2.0, 0.0), (20, 2.0, 0.0)],   # stands still: 0 m/s
              1: [(0, 2.0, 0.0), (10, 1.0, 0.0), (20, 0.2, 0.0),    # reaches food at 20 s,
                  (30, 2.0, 0.0)],                                  # then leaves it
              2: [(0, 0.0, 3.0), (10, 0.0, 2.0)],                   # 1 m in 10 s
              3: [(0, 0.1, 0.0), (10, 2.0, 0.0)],                   # born at the source
              4: [(0, 3.0, 0.0)],                                   # one position only
              5: [(0, 3.0, 3.0), (10, 3.0, 3.5)]}                   # 0.5 m in 10 s
    gathered = {0: 0.0, 1: 4.0, 2: 5.0, 3: 9.0, 4: 1.0, 5: 0.0}
    newborn = {0: 0.02, 1: 0.05, 2: 0.04, 3: 0.3, 4: 0.1, 5: 0.01}
    recs = [{"seed": 0, "event": "arena", "sources": [[0.0, 0.0]], "source_radius": 0.5}]
    for i in tracks:
        recs.append({"seed": 0, "event": "birth", "id": i, "parents": [],
                     "newborn_speed": newborn[i]})
        recs.append({"seed": 0, "event": "death", "id": i, "children": 1,
                     "gathered": gathered[i]})
    for t in (0, 10, 20, 30):
        recs.append({"seed": 0, "event": "positions", "sim_s": float(t),
                     "robots": [[i, x, y, 0.0] for i, tr in tracks.items()
                                for (tt, x, y) in tr if tt == t]})
    (f,) = selection_figures(recs)
    # search speeds: id 0: 0; id 1: (1 + 0.8) m / 20 s (stops where it first is in range);
    # id 2: 0.1; id 5: 0.05; ids 3 (born in range) and 4 (one position) are left out
    v = {0: 0.0, 1: 1.8 / 20.0, 2: 0.1, 5: 0.05}
    fed = {i: float(gathered[i] > 0) for i in v}
    assert f.search_lives == 4
    ids = sorted(v)
    assert f.search_fed_corr == pytest.approx(
        np.corrcoef([v[i] for i in ids], [fed[i] for i in ids])[0, 1])
    assert f.newborn_search_corr == pytest.approx(
        np.corrcoef([newborn[i] for i in ids], [v[i] for i in ids])[0, 1])
    # ordered by search speed: (0, 5), (1,), (2,): fed shares 0, 1, 1
    assert f.fed_by_search_speed == [0.0, 1.0, 1.0]
