"""Area tasks over free space: polygons with holes and several components keep exact dims."""

import itertools

import numpy as np
import pytest
import shapely
from shapely.geometry import MultiPolygon, Point, Polygon, box

from negotiation import AreaTask, make_task

OUTER = [[0, 0], [40, 0], [40, 30], [0, 30]]
HOLE_A = [[5, 5], [12, 5], [12, 11], [5, 11]]
HOLE_B = [[20, 15], [30, 18], [26, 26], [18, 24]]          # not axis-aligned
CONCAVE = [[0, 0], [30, -5], [50, 20], [25, 10], [5, 30]]
CONCAVE_HOLE = [[8, 4], [14, 3], [12, 9]]


def random_offers(task, R, n, seed=0):
    rng = np.random.default_rng(seed)
    b = task.search_bounds(R)
    return task.canonical(b[:, 0] + rng.random((n, len(b))) * (b[:, 1] - b[:, 0]), R)


def tasks():
    return {
        "one_hole": AreaTask(OUTER, holes=[HOLE_A]),
        "two_holes": AreaTask(OUTER, holes=[HOLE_A, HOLE_B]),
        "concave_hole": AreaTask(CONCAVE, holes=[CONCAVE_HOLE]),
        "multi": AreaTask(MultiPolygon([Polygon(OUTER, [HOLE_A]), box(45, 0, 55, 12)])),
    }


@pytest.mark.parametrize("name", ["one_hole", "two_holes", "concave_hole", "multi"])
def test_total_is_the_free_area(name):
    t = tasks()[name]
    expect = {"one_hole": 1200 - 42, "two_holes": 1200 - 42 - Polygon(HOLE_B).area,
              "concave_hole": Polygon(CONCAVE).area - Polygon(CONCAVE_HOLE).area,
              "multi": 1200 - 42 + 120}[name]
    assert t.total() == pytest.approx(expect, rel=1e-12)
    assert t.element_weights.sum() == pytest.approx(expect, rel=1e-12)


@pytest.mark.parametrize("name", ["one_hole", "two_holes", "concave_hole", "multi"])
@pytest.mark.parametrize("R", [2, 3, 5])
def test_split_parts_have_exactly_the_offered_free_area(name, R):
    t = tasks()[name]
    X = random_offers(t, R, 40, seed=R)
    X[0, 0] = 0.0                                    # axis-aligned cuts (equal vertex projections)
    X[1, 0] = np.pi / 2
    dims = t.dims(X, R)
    np.testing.assert_allclose(dims, X[:, 1:1 + R] * t.total(), rtol=1e-12)
    for x, d in zip(X, dims):
        parts = t.split(x, R)
        got = np.array([p.area for p in parts])
        np.testing.assert_allclose(got, d, atol=1e-9 * t.total())
        assert shapely.union_all(parts).area == pytest.approx(t.total(), rel=1e-9)
        assert shapely.union_all(parts).symmetric_difference(t.polygon).area < 1e-9 * t.total()
        for a, b in itertools.combinations(parts, 2):
            assert a.intersection(b).area < 1e-9 * t.total()


def _bisect_cut(poly, u, target):
    """Offset s with area(poly ∩ {p·u <= s}) = target, by bisection on shapely areas."""
    n = np.array([-u[1], u[0]])
    big = 1e3

    def below(s):
        c = s * u
        hp = Polygon([c + big * n, c - big * n, c - big * n - big * u, c + big * n - big * u])
        return poly.intersection(hp).area

    proj = shapely.get_coordinates(poly) @ u
    lo, hi = proj.min(), proj.max()
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if below(mid) < target else (lo, mid)
    return 0.5 * (lo + hi)


@pytest.mark.parametrize("name", ["two_holes", "concave_hole", "multi"])
def test_cut_offsets_match_an_independent_bisection(name):
    t = tasks()[name]
    R = 3
    X = random_offers(t, R, 8, seed=11)
    cuts = t.cut_offsets(X, R)
    c = t.cumulative(X, R)[:, 1:-1]
    for x, cut, frac in zip(X, cuts, c):
        u = np.array([np.cos(x[0]), np.sin(x[0])])
        for s, f in zip(cut, frac):
            if 1e-9 < f < 1 - 1e-9:
                if name == "multi":     # a cut in a gap between components is not unique: compare areas
                    from negotiation.area import area_below
                    a = area_below(t._ea, t._eb, u[None], np.array([s]))[0]
                    assert a == pytest.approx(f * t.total(), abs=1e-9 * t.total())
                else:
                    assert s == pytest.approx(_bisect_cut(t.polygon, u, f * t.total()), abs=1e-7)


def test_elements_lie_in_the_free_space_only():
    t = tasks()["two_holes"]
    assert not any(Polygon(h).contains(Point(p)) for p in t.points for h in (HOLE_A, HOLE_B))
    assert shapely.contains_xy(t.polygon, t.points[:, 0], t.points[:, 1]).all()


def test_distance_is_to_the_free_space():
    t = tasks()["one_hole"]
    assert t.distance_to((8.5, 8.0)) == pytest.approx(3.0)      # centre of hole A, 3 m to its edge
    assert t.distance_to((20.0, 20.0)) == 0.0
    assert t.distance_to((-4.0, 10.0)) == pytest.approx(4.0)


def test_travel_skips_the_hole():
    # theta = 0, seat 0 takes the left strip; a robot inside the hole is not "in" its strip
    t = AreaTask(OUTER, holes=[HOLE_A], n_samples=4000)
    x = np.array([0.0, 0.5, 0.5, 0.0, 1.0])
    st = t.part_stats(x[None], 2, 0, (8.5, 8.0))
    assert st.travel_m[0] == pytest.approx(3.0, abs=t.spacing)
    assert st.sweep_m2[0] == pytest.approx(t.total() / 2)


def test_json_round_trip_keeps_holes_and_components():
    for t in tasks().values():
        d = t.to_json()
        kw = {k: d[k] for k in ("polygon", "holes", "value_per_m2")}
        t2 = make_task("area", **kw)
        assert t2.total() == pytest.approx(t.total(), rel=1e-12)
        assert t2.polygon.symmetric_difference(t.polygon).area < 1e-9
    assert len(tasks()["two_holes"].to_json()["holes"]) == 2


def test_shapely_polygon_with_holes_equals_ring_form():
    a = AreaTask(OUTER, holes=[HOLE_A, HOLE_B])
    b = AreaTask(Polygon(OUTER, [HOLE_A, HOLE_B]))
    x = random_offers(a, 3, 1, seed=3)[0]
    np.testing.assert_allclose(a.cut_offsets(x[None], 3), b.cut_offsets(x[None], 3), atol=1e-9)


@pytest.mark.parametrize("holes, msg", [
    ([[[35, 5], [45, 5], [45, 10], [35, 10]]], "hole 0 is not strictly inside"),
    ([HOLE_A, [[10, 8], [15, 8], [15, 12], [10, 12]]], "must not overlap"),
    ([[[1, 1], [2, 2]]], "hole 0 must be >= 3"),
    ([[[1, 1], [3, 3], [3, 1], [1, 3]]], "hole 0 must be simple"),
    ([[[1, 1], [np.nan, 2], [2, 1]]], "hole 0 vertices must be finite"),
    ([HOLE_A, [[50, 50], [60, 50], [60, 60]]], "hole 1 is not strictly inside"),
    ([OUTER], "hole 0 shares an edge"),
    ([[[0, 5], [5, 5], [5, 10], [0, 10]]], "hole 0 shares an edge"),
])
def test_bad_holes_rejected_with_what_is_wrong_and_allowed(holes, msg):
    with pytest.raises(ValueError, match=msg):
        AreaTask(OUTER, holes=holes)


def test_bad_region_types_rejected():
    with pytest.raises(ValueError, match="not both"):
        AreaTask(Polygon(OUTER), holes=[HOLE_A])
    with pytest.raises(ValueError, match="Polygon or MultiPolygon"):
        AreaTask(shapely.geometry.LineString([(0, 0), (1, 1)]))
    with pytest.raises(ValueError, match="single ring"):
        AreaTask(OUTER, holes=np.asarray(HOLE_A, float))
    with pytest.raises(ValueError, match="valid"):
        AreaTask(MultiPolygon([box(0, 0, 2, 2), box(1, 1, 3, 3)]))


def test_lane_extent_is_the_strip_extent_across_its_lanes():
    t = AreaTask([[0, 0], [40, 0], [40, 20], [0, 20]], n_samples=4000)
    # theta = 0: cut at x = 10 (quarter); seat 0 gets x in [0, 10] (10 wide, 20 long) -> 10 m;
    # seat 1 gets x in [10, 40] (30 wide, 20 long) -> lanes along x, stacked over 20 m
    x = np.array([0.0, 0.25, 0.75, 0.0, 1.0])
    X = np.vstack([x, x])
    X[1, 0] = np.pi / 2                       # cuts along y: seat 0 gets y in [0, 5] -> 5 m
    e0 = t.lane_extent(X, 2, 0)
    e1 = t.lane_extent(X, 2, 1)
    np.testing.assert_allclose(e0, [10.0, 5.0], atol=1e-9)
    np.testing.assert_allclose(e1, [20.0, 15.0], atol=t.spacing)
    empty = t.canonical(np.array([[0.0, 0.0, 1.0, 0.2, 0.8]]), 2)
    assert t.lane_extent(empty, 2, 0)[0] == 0.0


def test_lane_extent_matches_geometry_of_random_parts():
    t = tasks()["two_holes"]
    X = random_offers(t, 3, 10, seed=2)
    for i in range(3):
        ext = t.lane_extent(X, 3, i)
        for x, e in zip(X, ext):
            part = t.split(x, 3)[i]
            u = np.array([np.cos(x[0]), np.sin(x[0])])
            v = np.array([-u[1], u[0]])
            xy = shapely.get_coordinates(part)
            ref = min(np.ptp(xy @ u), np.ptp(xy @ v))
            assert e == pytest.approx(ref, abs=1.5 * t.spacing)


def test_travel_metric_prices_the_detour_and_falls_back_to_straight_lines():
    t0 = AreaTask(OUTER, holes=[HOLE_A], n_samples=2000)
    calls = []

    def detour(p, pts):                    # a public metric: everything 5 m farther, one point unreachable
        calls.append(tuple(p))
        d = np.hypot(*(pts - p).T) + 5.0
        d[0] = np.inf
        return d

    t = AreaTask(OUTER, holes=[HOLE_A], n_samples=2000, travel_metric=detour)
    x = np.array([0.0, 0.5, 0.5, 1.0, 0.0])           # seat 1 first: the left strip
    pos = (-10.0, 15.0)
    a = t0.part_stats(x[None], 2, 1, pos).travel_m[0]
    b = t.part_stats(x[None], 2, 1, pos).travel_m[0]
    assert b == pytest.approx(a + 5.0, abs=t.spacing)
    t.part_stats(x[None], 2, 0, pos)
    assert calls == [pos]                              # cached per position
    assert t.element_distances(pos)[0] == pytest.approx(np.hypot(*(t.points[0] - pos)))
    assert t.distance_to(pos) == pytest.approx(t0.distance_to(pos) + 5.0, abs=t.spacing)
    assert t.distance_to((20.0, 20.0)) == 0.0
    with pytest.raises(ValueError, match="travel_metric"):
        AreaTask(OUTER, travel_metric=3.0)
