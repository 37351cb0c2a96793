"""Shared plotting for the kinds' default figures: headless matplotlib (Agg), seed bands.

**What a band is.** When a run has several seeds, a metric curve is drawn as the mean over
seeds with a shaded **95 % Student-t confidence interval of the mean**:
``mean ± t(0.975, n - 1) · s / √n`` at each x, with ``s`` the sample standard deviation
(``ddof=1``) over the ``n`` seeds that have a value there — the same interval
``summary.json``'s ``ci95`` gives. With one seed the curve is drawn alone (no band). For
metrics drawn on a log axis (pose errors), ``log=True`` computes the interval on ``log10``
values (a geometric mean with a multiplicative band), so the band never crosses zero.

**Ragged series.** Seeds rarely stop at the same x (a mission finishes sooner, a negotiation
agrees earlier). :func:`align` puts every seed on one common x grid — the sorted union of the
seeds' x values — by linear interpolation (no extrapolation), then:

- ``ragged="truncate"`` (the default) keeps only the x range every seed covers, i.e. the curve
  stops at the shortest seed, so each point averages all seeds;
- ``ragged="hold"`` carries each seed's last value forward to the longest seed's end — right
  for quantities that stay put once a seed ends (cumulative progress, a best-so-far, an agreed
  offer).

Bar charts (:func:`seed_bars`) draw the mean over seeds as the bar, the same Student-t
interval as an error bar, and every seed's value as a dot.

Figures that are inherently one-seed pictures (a map with trajectories, a partition, a body)
draw one seed and say ``seed S`` in their title.

Every figure is written through :func:`save`; tests can see the figures before they are
closed with :func:`capture`.
"""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path
from types import ModuleType
from typing import Any, Callable, Iterator, Sequence

import numpy as np

#: called with ``(fig, path)`` by :func:`save` before the figure is closed (see :func:`capture`)
_SAVE_HOOKS: list[Callable[[Any, Path], None]] = []


def pyplot() -> ModuleType:
    """``matplotlib.pyplot`` on the Agg backend, so figures render without a display."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def figure(nrows: int = 1, ncols: int = 1, **kw: Any):
    """``plt.subplots(nrows, ncols, **kw)`` on the Agg backend: ``(fig, axes)``."""
    return pyplot().subplots(nrows, ncols, **kw)


def save(fig, path: Path, dpi: int = 100, *, tight: bool = True) -> Path:
    """Lay out, write ``path`` as PNG, tell the :func:`capture` hooks, close; returns ``path``."""
    path = Path(path)
    if tight:
        fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    for hook in list(_SAVE_HOOKS):
        hook(fig, path)
    pyplot().close(fig)
    return path


@contextmanager
def capture() -> Iterator[dict[str, Any]]:
    """Collect the figures :func:`save` writes inside the block: ``{file name: figure}``.

    The figures are closed (pyplot forgets them) but their Artists stay inspectable."""
    got: dict[str, Any] = {}

    def hook(fig, path: Path) -> None:
        got[Path(path).name] = fig

    _SAVE_HOOKS.append(hook)
    try:
        yield got
    finally:
        _SAVE_HOOKS.remove(hook)


def colour(i: int) -> str:
    """The ``i``-th colour of matplotlib's default cycle (tab10), wrapping around."""
    cols = pyplot().rcParams["axes.prop_cycle"].by_key()["color"]
    return cols[i % len(cols)]


# -- statistics ------------------------------------------------------------------------------

def t_interval(ys, axis: int = 0, confidence: float = 0.95):
    """``(mean, lo, hi)`` of the Student-t ``confidence`` interval of the mean along ``axis``.

    NaNs are ignored (each position uses the seeds that have a value); where fewer than two
    values exist the interval collapses onto the mean."""
    from scipy.special import stdtrit

    y = np.asarray(ys, dtype=float)
    ok = np.isfinite(y)
    n = ok.sum(axis=axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.nansum(np.where(ok, y, 0.0), axis=axis) / np.where(n > 0, n, np.nan)
        dev = np.where(ok, y - np.expand_dims(mean, axis), 0.0)
        var = (dev ** 2).sum(axis=axis) / np.where(n > 1, n - 1, np.nan)
        q = stdtrit(np.maximum(n - 1, 1), 0.5 + confidence / 2.0)
        half = np.where(n > 1, q * np.sqrt(var) / np.sqrt(np.maximum(n, 1)), 0.0)
    return mean, mean - half, mean + half


def align(xs, ys, ragged: str = "truncate") -> tuple[np.ndarray, np.ndarray]:
    """Per-seed series on one x grid: ``(x, Y)`` with ``Y`` of shape ``(seeds, len(x))``.

    ``xs`` is one x sequence shared by every seed, or one per seed; ``ys`` one y sequence per
    seed. When every seed has the same x the values are stacked as they are. Otherwise the grid
    is the sorted union of the seeds' x values and each seed is linearly interpolated onto it;
    ``ragged="truncate"`` keeps the x range all seeds cover, ``ragged="hold"`` extends each
    seed with its last value to the end of the longest (module docstring)."""
    if ragged not in ("truncate", "hold"):
        raise ValueError(f"ragged must be 'truncate' or 'hold', got {ragged!r}")
    ys = [np.asarray(y, dtype=float) for y in ys]
    if not ys:
        return np.zeros(0), np.zeros((0, 0))
    if len(xs) and np.ndim(xs[0]) == 0:       # one shared x sequence
        xs = [np.asarray(xs, dtype=float)] * len(ys)
    xs = [np.asarray(x, dtype=float)[: len(y)] for x, y in zip(xs, ys)]
    ys = [y[: len(x)] for x, y in zip(xs, ys)]
    pairs = [(x, y) for x, y in zip(xs, ys) if len(x)]
    if not pairs:
        return np.zeros(0), np.zeros((len(ys), 0))
    x0 = pairs[0][0]
    if all(len(x) == len(x0) and np.array_equal(x, x0) for x, _ in pairs) and len(pairs) == len(ys):
        return x0, np.vstack([y for _, y in pairs])
    grid = np.unique(np.concatenate([x for x, _ in pairs]))
    if ragged == "truncate":
        lo = max(x.min() for x, _ in pairs)
        hi = min(x.max() for x, _ in pairs)
        grid = grid[(grid >= lo) & (grid <= hi)]
    rows = []
    for x, y in pairs:
        order = np.argsort(x, kind="stable")
        x, y = x[order], y[order]
        # np.interp holds the end values outside [x.min(), x.max()]: that is "hold" on the right;
        # before a seed's first x it has no value.
        row = np.interp(grid, x, y)
        row[grid < x[0]] = np.nan
        rows.append(row)
    return grid, np.vstack(rows)


# -- drawing ---------------------------------------------------------------------------------

def seed_band(ax, x, ys, label: str | None = None, colour: Any = None, *, ragged: str = "truncate",
              log: bool = False, alpha: float = 0.2, band: bool = True, **line_kw: Any):
    """Draw the mean over seeds of ``ys`` against ``x`` with its 95 % Student-t band.

    ``x`` is one x sequence for every seed or one per seed (ragged series: :func:`align`);
    ``ys`` has one y sequence per seed. With ``log=True`` the interval is computed on
    ``log10(y)`` (values ≤ 0 dropped). Returns ``(line, band)``; ``band`` is the
    ``fill_between`` PolyCollection, or ``None`` with a single seed (or ``band=False``)."""
    grid, Y = align(x, ys, ragged=ragged)
    if Y.size == 0:
        return None, None
    if log:
        with np.errstate(divide="ignore", invalid="ignore"):
            Y = np.where(Y > 0, np.log10(np.where(Y > 0, Y, 1.0)), np.nan)
    mean, lo, hi = t_interval(Y, axis=0)
    if log:
        mean, lo, hi = 10.0 ** mean, 10.0 ** lo, 10.0 ** hi
    n = Y.shape[0]
    if n > 1 and label is not None:
        label = f"{label} (mean of {n}, 95 % CI)"
    (line,) = ax.plot(grid, mean, color=colour, label=label, **line_kw)
    poly = None
    if band and n > 1:
        poly = ax.fill_between(grid, lo, hi, color=line.get_color(), alpha=alpha, lw=0)
    return line, poly


def seed_bars(ax, x, per_seed, width: float = 0.8, label: str | None = None, colour: Any = None,
              *, dots: bool = True, horizontal: bool = False, **bar_kw: Any):
    """Bars at ``x`` of the mean over seeds, with a 95 % Student-t error bar and seed dots.

    ``per_seed[i]`` is the list of seed values of bar ``i`` (``None``/NaN dropped; an empty
    list draws no bar). Returns the bar container."""
    vals = [np.asarray([v for v in (vs or []) if v is not None], dtype=float) for vs in per_seed]
    vals = [v[np.isfinite(v)] for v in vals]
    x = np.asarray(x, dtype=float)
    stats = [t_interval(v) if len(v) else (np.nan, np.nan, np.nan) for v in vals]
    mean = np.array([float(m) for m, _, _ in stats])
    err = np.array([[float(m - lo) for m, lo, _ in stats], [float(hi - m) for m, _, hi in stats]])
    n_max = max((len(v) for v in vals), default=0)
    if n_max > 1 and label is not None:
        label = f"{label} (mean ± 95 % CI, dots: seeds)"
    draw = ax.barh if horizontal else ax.bar
    bars = draw(x, np.nan_to_num(mean), width, label=label, color=colour, **bar_kw)
    if n_max > 1:
        kw = dict(fmt="none", ecolor="k", elinewidth=1, capsize=3, zorder=3)
        if horizontal:
            ax.errorbar(np.nan_to_num(mean), x, xerr=np.nan_to_num(err), **kw)
        else:
            ax.errorbar(x, np.nan_to_num(mean), yerr=np.nan_to_num(err), **kw)
    if dots and n_max > 1:
        for xi, v in zip(x, vals):
            if not len(v):
                continue
            jit = np.linspace(-0.18, 0.18, len(v)) * width if len(v) > 1 else np.zeros(1)
            px, py = (v, xi + jit) if horizontal else (xi + jit, v)
            ax.scatter(px, py, s=9, color="k", zorder=4, alpha=0.8)
    return bars


# -- records ---------------------------------------------------------------------------------

def seeds_in(records: Sequence[dict]) -> list:
    """The seeds of ``records`` in the order they first appear."""
    return list(dict.fromkeys(r.get("seed", 0) for r in records))


def by_seed(records: Sequence[dict], keep: Callable[[dict], bool] | None = None) -> dict:
    """``{seed: [records of that seed]}`` (in record order) of the records ``keep`` accepts."""
    out: dict = {}
    for r in records:
        if keep is None or keep(r):
            out.setdefault(r.get("seed", 0), []).append(r)
    return out


def per_seed_summaries(summary: dict | None) -> dict:
    """``{seed: figures}`` of a summary: its ``per_seed`` when there are several seeds, else
    the summary itself as its one seed's figures (keyed ``None``)."""
    summ = summary or {}
    if isinstance(summ.get("per_seed"), dict) and summ["per_seed"]:
        return dict(summ["per_seed"])
    return {None: summ} if summ else {}


def first_seed(run_) -> Any:
    """The seed one-seed pictures show: the run's first configured seed that has records (else
    its first record's seed; 0 for a run without records)."""
    recs = getattr(run_, "records", None) or []
    have = seeds_in(recs)
    seeds = (getattr(run_, "config", None) or {}).get("seeds")
    for s in seeds if isinstance(seeds, list) else []:
        if s in have:
            return s
    return have[0] if have else (seeds[0] if isinstance(seeds, list) and seeds else 0)


def trajectories(ax, samples: list[dict], names: list[str], colour: dict) -> None:
    """Each robot's path from ``sample`` records (``pos``: name -> [x, y], m), a dot at its start."""
    import numpy as np

    for n in names:
        tr = np.array([s["pos"][n] for s in samples if n in s["pos"]])
        if len(tr):
            ax.plot(tr[:, 0], tr[:, 1], color=colour[n], lw=1.2, label=n)
            ax.scatter(tr[:1, 0], tr[:1, 1], color=colour[n], marker="o", s=25)


# ------------------------------------------------------------------ pose errors (pose, satellite)
def pose_error_bands(ax, records: Sequence[dict], x: str, y: str, *, floor: float, threshold: float,
                     ylabel: str, labels: bool = True, **kw: Any) -> list[str]:
    """One band per ``method`` of ``records`` (sorted, coloured by :func:`colour`): the error
    ``y`` against ``x``, floored at ``floor`` (a zero error has no logarithm), as the geometric
    mean over seeds with its 95 % band (:func:`seed_band` with ``log=True``) on a log axis,
    a dashed line at the success ``threshold`` and ``ylabel``; ``labels=False`` leaves the
    bands out of the legend; ``kw`` goes to :func:`seed_band`. Returns the methods drawn."""
    methods = sorted({r["method"] for r in records})
    for i, method in enumerate(methods):
        per = by_seed(records, lambda r, m=method: r["method"] == m)
        seed_band(ax, [[r[x] for r in rr] for rr in per.values()],
                  [[max(r[y], floor) for r in rr] for rr in per.values()],
                  method if labels else None, colour(i), log=True, **kw)
    ax.set_yscale("log")
    ax.axhline(threshold, color="k", lw=0.5, ls="--")
    ax.set_ylabel(ylabel)
    return methods
