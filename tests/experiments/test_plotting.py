"""Shared plot helpers (experiments/plotting.py) and the seed bands in the kinds' figures."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from scipy import stats

from experiments import plotting
from experiments.plotting import align, capture, seed_band, seed_bars, t_interval


def _bands(fig) -> int:
    from matplotlib.collections import PolyCollection

    return sum(isinstance(c, PolyCollection) for ax in fig.axes for c in ax.collections)


def _errorbars(fig) -> int:
    from matplotlib.container import ErrorbarContainer

    return sum(isinstance(c, ErrorbarContainer) for ax in fig.axes for c in ax.containers)


def test_t_interval_equals_an_independent_student_t_interval():
    ys = np.array([[1.0, 2.0, 10.0], [2.0, 2.5, 11.0], [4.0, 2.0, 9.0], [3.0, 3.5, 13.0]])
    mean, lo, hi = t_interval(ys)
    for j in range(ys.shape[1]):
        col = ys[:, j]
        want = stats.t.interval(0.95, len(col) - 1, loc=col.mean(), scale=stats.sem(col))
        assert mean[j] == pytest.approx(col.mean())
        assert (lo[j], hi[j]) == pytest.approx(want)
    # by hand for the first column: mean 2.5, s = sqrt(5/3), t(0.975, 3) = 3.182446
    half = 3.182446305284263 * np.sqrt(5 / 3) / 2
    assert (lo[0], hi[0]) == pytest.approx((2.5 - half, 2.5 + half))


def test_t_interval_one_value_and_nans():
    m, lo, hi = t_interval([[1.0, np.nan], [3.0, 5.0]])
    assert m[0] == 2.0 and lo[0] < 2.0 < hi[0]
    assert m[1] == lo[1] == hi[1] == 5.0          # one seed there: no width


def test_seed_band_draws_the_mean_and_the_t_band():
    plt = plotting.pyplot()
    fig, ax = plt.subplots()
    x = [0, 1, 2]
    ys = [[1.0, 2.0, 3.0], [3.0, 2.0, 5.0], [2.0, 5.0, 4.0]]
    line, poly = seed_band(ax, x, ys, "m", "tab:red")
    mean, lo, hi = t_interval(ys)
    assert np.allclose(line.get_ydata(), mean)
    path = poly.get_paths()[0].vertices
    assert path[:, 1].max() == pytest.approx(hi.max()) and path[:, 1].min() == pytest.approx(lo.min())
    assert "mean of 3" in line.get_label()
    _, none = seed_band(ax, x, ys[:1], "one")     # a single seed: no band
    assert none is None
    plt.close(fig)


def test_align_ragged_truncates_or_holds():
    xs = [[0, 1, 2, 3], [0, 2]]
    ys = [[0.0, 1.0, 2.0, 3.0], [0.0, 4.0]]
    grid, Y = align(xs, ys)                      # truncate: the range both cover, union grid
    assert list(grid) == [0, 1, 2]
    assert np.allclose(Y, [[0, 1, 2], [0, 2, 4]])  # seed 2 interpolated at x = 1
    grid, Y = align(xs, ys, ragged="hold")
    assert list(grid) == [0, 1, 2, 3]
    assert np.allclose(Y[1], [0, 2, 4, 4])       # last value carried forward
    # shared x, series of different lengths: truncated to the shortest
    grid, Y = align([0, 1, 2], [[1, 2, 3], [1, 2]])
    assert list(grid) == [0, 1] and Y.shape == (2, 2)
    with pytest.raises(ValueError):
        align(xs, ys, ragged="nope")


def test_seed_band_log_interval_is_on_log_values():
    plt = plotting.pyplot()
    fig, ax = plt.subplots()
    ys = [[1.0, 10.0], [100.0, 10.0], [10.0, 10.0]]
    line, poly = seed_band(ax, [0, 1], ys, log=True)
    assert np.allclose(line.get_ydata(), [10.0, 10.0])   # geometric mean
    assert poly.get_paths()[0].vertices[:, 1].min() > 0
    plt.close(fig)


def test_seed_bars_mean_error_bar_and_dots():
    plt = plotting.pyplot()
    fig, ax = plt.subplots()
    vals = [[1.0, 2.0, 3.0], [4.0, None, 6.0], []]
    bars = seed_bars(ax, [0, 1, 2], vals, 0.4, "x")
    assert [p.get_height() for p in bars.patches] == pytest.approx([2.0, 5.0, 0.0])
    assert _errorbars(fig) == 1
    from matplotlib.collections import PathCollection

    dots = np.vstack([c.get_offsets() for c in ax.collections if isinstance(c, PathCollection)])
    assert len(dots) == 5
    eb = ax.containers[-1]
    seg = eb.lines[2][0].get_segments()[0]
    want = stats.t.interval(0.95, 2, loc=2.0, scale=stats.sem([1.0, 2.0, 3.0]))
    assert (seg[0][1], seg[1][1]) == pytest.approx(want)
    plt.close(fig)


def test_capture_sees_saved_figures(tmp_path):
    fig, ax = plotting.figure()
    with capture() as got:
        plotting.save(fig, tmp_path / "a.png")
    assert "a.png" in got and (tmp_path / "a.png").exists()
