"""Random negotiation instances: deterministic, public, in range, and buildable."""

import numpy as np
import pytest
from shapely.geometry import Polygon

from negotiation import make_task
from negotiation.instances import RANDOM_TASK_TYPES, capped_items, random_instance

DATA = {"area": "polygon", "foraging": "objects", "target_points": "points", "perimeter": "curve"}
VALUE_KW = {"area": "value_per_m2", "perimeter": "value_per_m", "target_points": "value_per_point"}


def build(task: dict):
    kw = {DATA[task["type"]]: task[DATA[task["type"]]]}
    if "value" in task:
        kw[VALUE_KW[task["type"]]] = task["value"]
    return make_task(task["type"], **kw)


@pytest.mark.parametrize("task_type", RANDOM_TASK_TYPES)
def test_same_seed_same_instance_other_seed_another(task_type):
    assert random_instance(task_type, 7) == random_instance(task_type, 7)
    assert random_instance(task_type, 7) != random_instance(task_type, 8)


def test_task_types_draw_independent_instances_for_one_seed():
    a, _ = random_instance("area", 3)
    p, _ = random_instance("perimeter", 3)
    assert a["polygon"] != p["curve"]


@pytest.mark.parametrize("task_type", ["area", "perimeter"])
def test_polygons_and_curves_are_simple_and_some_concave(task_type):
    concave = 0
    for seed in range(40):
        task, _ = random_instance(task_type, seed)
        poly = Polygon(task[DATA[task_type]])
        assert poly.is_valid and poly.exterior.is_simple and poly.area > 0
        concave += poly.area < poly.convex_hull.area * (1 - 1e-6)
    assert concave >= 5


def test_team_size_speeds_and_widths_stay_in_their_ranges():
    sizes = set()
    for seed in range(60):
        for t in RANDOM_TASK_TYPES:
            _, team = random_instance(t, seed, robots=(3, 5), speed=(0.7, 1.3), sensor_width=(1.0, 2.0))
            sizes.add(len(team))
            assert all(0.7 <= r["speed"] <= 1.3 and 1.0 <= r["sensor_width"] <= 2.0 for r in team)
            assert [r["name"] for r in team] == [f"r{i}" for i in range(len(team))]
    assert sizes == {3, 4, 5}


def test_starts_are_inside_and_outside_the_extent_and_some_far():
    inside = far = 0
    for seed in range(40):
        task, team = random_instance("area", seed)
        t = build(task)
        radius = np.max(np.hypot(*np.asarray(task["polygon"]).T))
        for r in team:
            d = t.distance_to(r["position"])
            inside += d == 0
            far += d > 1.5 * radius
    assert inside > 0 and far > 0


@pytest.mark.parametrize("task_type", ["foraging", "target_points"])
def test_discrete_instances_keep_r_to_the_m_within_the_exact_search(task_type):
    for seed in range(40):
        task, team = random_instance(task_type, seed, items=(3, 12), max_assignments=5_000)
        M = len(task[DATA[task_type]])
        assert len(team) ** M <= 5_000 and M >= 1


def test_capped_items():
    assert capped_items(6, 8, 50_000) == 6 and capped_items(2, 8, 50_000) == 8
    assert capped_items(10, 3, 5) == 1


def test_foraging_masses_only_when_asked():
    plain, _ = random_instance("foraging", 1)
    heavy, _ = random_instance("foraging", 1, mass=(2.0, 3.0))
    assert all(len(o) == 3 for o in plain["objects"])
    assert all(len(o) == 4 and 2.0 <= o[3] <= 3.0 for o in heavy["objects"])


@pytest.mark.parametrize("task_type", RANDOM_TASK_TYPES)
def test_every_draw_builds_and_has_no_deadline(task_type):
    for seed in range(10):
        task, _ = random_instance(task_type, seed)
        assert "deadline" not in task
        assert build(task).deadline_s is None


@pytest.mark.parametrize("kw", [{"task_type": "volcano"}, {"robots": (1, 3)}, {"robots": (4, 3)},
                                {"far_fraction": 1.5}])
def test_bad_arguments_rejected(kw):
    args = {"task_type": "area", **kw}
    with pytest.raises(ValueError):
        random_instance(args.pop("task_type"), 0, **args)
