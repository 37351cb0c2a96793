"""Shared plot helpers (experiments/plotting.py) and the seed bands in the kinds' figures."""

from __future__ import annotations

import json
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


# -- the kinds' default figures draw bands over seeds ----------------------------------------

def _run(records, summary=None, config=None, label="r"):
    return SimpleNamespace(records=records, summary=summary, config=config or {}, label=label,
                           meta={}, path=None)


def _plot(kind_plot, runs, tmp_path):
    with capture() as figs:
        paths = kind_plot(runs, tmp_path)
    assert paths and all(p.exists() for p in paths)
    return figs


def test_bargain1d_bands_and_error_bars_over_seeds(tmp_path):
    from experiments.kinds.bargain1d import plot

    recs, per = [], {}
    for s in range(3):
        for k in range(4):
            recs.append({"seed": s, "round": k, "proposer": k % 2, "demand": 0.9 - 0.1 * k - 0.01 * s})
        per[str(s)] = {"shares": [0.6 + 0.01 * s, 0.4 - 0.01 * s], "spe_shares": [0.6, 0.4]}
    figs = _plot(plot, [_run(recs, {"per_seed": per}, {"seeds": [0, 1, 2]})], tmp_path)
    fig = figs["bargain1d.png"]
    assert _bands(fig) == 2 and _errorbars(fig) == 1
    # one seed: no band, no error bar
    one = [r for r in recs if r["seed"] == 0]
    figs = _plot(plot, [_run(one, per["0"], {"seeds": [0]})], tmp_path)
    assert _bands(figs["bargain1d.png"]) == 0 and _errorbars(figs["bargain1d.png"]) == 0


def test_pose_and_satellite_bands_over_seeds(tmp_path):
    from experiments.kinds.pose import plot as pose_plot
    from experiments.kinds.satellite import plot as sat_plot

    rng = np.random.default_rng(0)
    recs = []
    for s in range(3):
        for m in ("evopose", "cma"):
            for mo in ("cube", "sat"):
                recs += [{"seed": s, "part": "static", "method": m, "model": mo,
                          "success": bool(rng.random() < 0.7)} for _ in range(4)]
            recs += [{"seed": s, "part": "tracking", "method": m, "frame": f,
                      "rot_err_deg": float(rng.uniform(0.5, 5))} for f in range(6 + s)]
    figs = _plot(pose_plot, [_run(recs, label="p")], tmp_path)
    assert _errorbars(figs["p_static_success.png"]) == 2
    assert _bands(figs["p_tracking_error.png"]) == 2

    srecs = [{"seed": s, "method": m, "t": float(t), "phase": "reach" if t < 3 else "hold",
              "rot_err_deg": float(rng.uniform(1, 9)), "trans_err_rel": float(rng.uniform(0.01, 0.1)),
              "x": float(t), "y": 0.5 * t, "z": 0.0}
             for s in range(2) for m in ("evopose", "cma") for t in range(6)]
    figs = _plot(sat_plot, [_run(srecs, config={"seeds": [0, 1]}, label="s")], tmp_path)
    assert _bands(figs["s_pose_error.png"]) == 4
    assert "seed 0" in figs["s_trajectory.png"].axes[0].get_title()


def test_ecosystem_and_locomotion_bands_and_overlay(tmp_path):
    from experiments.kinds.ecosystem import plot as eco_plot
    from experiments.kinds.locomotion import plot as loco_plot

    def eco(off):
        return [{"seed": s, "tick": t, "population": 10 + t + s + off, "mean_energy": 5.0 + s,
                 "max_energy": 9.0 + s, "births": t, "deaths": t // 2 + s, "miscarriages": s,
                 "bank_modules": 20 - t, "world_modules": 30 + t, "diversity": 0.5 + 0.1 * s}
                for s in range(3) for t in range(0, 50, 10)]
    runs = [_run(eco(0), config={"seeds": [0, 1, 2]}, label="a"), _run(eco(5), label="b")]
    figs = _plot(eco_plot, runs, tmp_path)
    assert _bands(figs["population.png"]) == 6           # 2 runs x (population, mean, max energy)
    assert _bands(figs["diversity.png"]) == 2
    assert "seed 0" in figs["lineage.png"].axes[0].get_title()
    lines = figs["diversity.png"].axes[0].get_lines()
    assert lines[0].get_color() != lines[1].get_color()   # one colour per run

    gens = [{"seed": s, "method": m, "generation": g, "evaluations": 8 * (g + 1),
             "best_speed": 0.1 * g + 0.01 * s, "mean_speed": 0.05 * g}
            for s in range(2) for m in ("coevolution", "random") for g in range(4 + s)]
    figs = _plot(loco_plot, [_run(gens)], tmp_path)
    assert _bands(figs["fitness.png"]) == 4


def test_binpick_and_team_mission_bars_over_seeds(tmp_path):
    from experiments.kinds.binpick import STAGES, plot as bin_plot
    from experiments.kinds.team_mission.plots import _completion

    trials = [{"seed": s, "phase": "trial", "shape": sh, "pose_ok": (s + k) % 3 > 0,
               "success": (s + k) % 2 == 0, "motion_s": 2.0 + s,
               **{f"wall_{st}_s": 0.1 * (s + 1) for st in STAGES if st != "motion"}}
              for s in range(3) for sh in ("cube", "cyl") for k in range(3)]
    figs = _plot(bin_plot, [_run(trials, label="b")], tmp_path)
    assert _errorbars(figs["binpick_success_by_shape.png"]) == 2
    assert _errorbars(figs["binpick_time_per_stage.png"]) == 1

    per = {str(s): {"completion_s": {"negotiation": 100.0 + s, "auction": 130.0 + 2 * s}} for s in range(3)}
    runs = [_run([], {"per_seed": per}, label="x"), _run([], {"per_seed": per}, label="y")]
    plt = plotting.pyplot()
    with capture() as figs:
        assert _completion(plt, runs, tmp_path) is not None
    assert _errorbars(figs["completion.png"]) == 2


def test_mission_progress_bands_energy_bars_and_one_seed_map(tmp_path):
    from experiments.kinds.mission import plot

    recs, per = [], {}
    for s in range(3):
        recs.append({"seed": s, "type": "map", "width": 10, "height": 8, "drop_zone": [0, 0, 1, 1],
                     "obstacles": [], "objects": [], "victims": [[2.0, 3.0]]})
        for m in ("negotiation", "auction"):
            recs += [{"seed": s, "type": "sample", "method": m, "t": float(t), "victims_found": t // 2,
                      "pos": {"a": [t, 1.0], "b": [1.0, t]}} for t in range(5 + s)]
        per[str(s)] = {"energy_j_by_method": {m: {"a": 1000.0 + s, "b": 2000.0 - s}
                                              for m in ("negotiation", "auction")}}
    run_ = _run(recs, {"per_seed": per}, {"mission": "search_and_rescue", "seeds": [0, 1, 2]}, "m")
    figs = _plot(plot, [run_, _run(recs, {"per_seed": per}, run_.config, "n")], tmp_path)
    assert _bands(figs["m_progress.png"]) == 2
    assert _errorbars(figs["m_energy.png"]) == 2
    assert _bands(figs["progress.png"]) == 4              # two runs overlaid
    assert "seed 0" in figs["m_seed0_map.png"]._suptitle.get_text()


def _eco_run(arms=("evolution", "control"), seeds=(0, 1), positions=True):
    """A small handwritten ecosystem run in the record format of run.py/loop.py: per seed and
    arm an arena record, founders and children (genomes from random_genome; a child keeps a
    parent's body with a new brain or gets a new one), deaths, periodic and positions records."""
    from modules.operators import random_brain, random_genome

    recs = []
    for s in seeds:
        for arm in arms:
            rng = np.random.default_rng(10 * s + (arm == "control"))
            tag = {"seed": s} if arm == "evolution" and len(arms) == 1 else {"seed": s, "arm": arm}
            recs.append({**tag, "event": "arena", "size": 3.0, "sources": [[-0.8, 0.6], [0.9, -0.7]],
                         "source_radius": 0.5, "obstacles": [[0.5, 0.8, 0.3]], "obstacle_size": 0.3})
            genomes = {}
            for k in range(4):
                genomes[k] = g = random_genome(rng, 7, min_modules=2)
                recs.append({**tag, "event": "birth", "tick": 0, "sim_s": 0.0, "id": k, "parents": [],
                             "num_modules": g.num_modules, "genome": g.to_json()})
            nid = 4
            for t in range(0, 101, 10):
                if t and t % 20 == 0:        # a child of two living robots
                    p = [nid - 4, nid - 3]
                    if rng.random() < 0.6:
                        g = genomes[p[0]].copy()
                        g.brain = random_brain(rng)
                    else:
                        g = random_genome(rng, 7, min_modules=2)
                    genomes[nid] = g
                    speed = 0.05 + (0.002 * t if arm == "evolution" else 0.0) + 0.01 * s
                    recs.append({**tag, "event": "birth", "tick": t, "sim_s": t / 2, "id": nid,
                                 "parents": p, "num_modules": g.num_modules, "genome": g.to_json(),
                                 "newborn_speed": speed})
                    recs.append({**tag, "event": "death", "id": nid - 4, "tick": t, "cause": "age",
                                 "children": 1, "gathered": 3.0})
                    nid += 1
                alive = [i for i in genomes if i >= nid - 4]
                recs.append({**tag, "tick": t, "sim_s": t / 2, "population": len(alive), "births": nid - 4,
                             "deaths": nid - 4, "miscarriages": 0, "mean_energy": 5.0, "max_energy": 9.0,
                             "bank_modules": 10, "world_modules": 20, "diversity": 0.5, "mean_speed": 0.1,
                             "intake_rate": 0.5 + 0.01 * t + 0.1 * s, "mean_modules": 4.0})
                if positions:
                    for tt in range(t, min(t + 10, 101), 2):
                        recs.append({**tag, "event": "positions", "tick": tt, "sim_s": tt / 2,
                                     "robots": [[i, -1 + 0.3 * i + 0.01 * tt, 0.2 * i, 0.1 * tt]
                                                for i in alive], "stock": [80.0 - tt / 2, 40.0]})
    summary = {"per_seed": {str(s): {"newborn_speed_gain": 0.1 + 0.01 * s,
                                     "control_newborn_speed_gain": 0.0 if "control" in arms else None}
                            for s in seeds}}
    return _run(recs, summary, {"seeds": list(seeds)}, "eco")


def test_ecosystem_family_ignores_the_brain():
    from experiments.kinds.ecosystem.plots import family
    from modules import Genome, Node, quadruped, snake

    a, b = snake(3, rng=np.random.default_rng(0)), snake(3, rng=np.random.default_rng(1))
    assert a != b and family(a) == family(b) == family(a.to_json())
    assert family(snake(4)) != family(a) and family(quadruped()) != family(a)

    def body(brick_turn, joint_turn, face="left"):
        j = Node("joint", joint_turn, (0.5, 0.0, 0.0) * 2)
        return Genome(Node("head", children={face: Node("brick", brick_turn), "front": j}))
    assert family(body(0, 0)) == family(body(1, 0))      # a leaf brick's quarter turn changes nothing
    assert family(body(0, 0)) != family(body(0, 1))      # a joint's turn changes its axes
    assert family(body(0, 0)) != family(body(0, 0, "right"))


def test_ecosystem_pictures_evolution_vs_control_lineage_gallery_and_arena_gif(tmp_path):
    from PIL import Image

    from experiments.kinds.ecosystem import plot as eco_plot

    figs = _plot(eco_plot, [_eco_run()], tmp_path)
    for name in ("population.png", "births_deaths.png", "bank.png", "diversity.png", "evolution.png",
                 "lineage.png", "gallery.png", "arena.gif", "selection.png", "selection.json"):
        assert (tmp_path / name).exists(), name
    sel = json.loads((tmp_path / "selection.json").read_text())
    assert [(r["seed"], r["arm"]) for r in sel["per_seed"]] == [
        (0, "evolution"), (0, "control"), (1, "evolution"), (1, "control")]
    assert sel["mean"]["evolution"]["seeds"] == 2
    # the one completed life with a newborn speed per seed and arm (child 4, dead at tick 100)
    assert all(r["lives"] == 1 and r["differential"] is None for r in sel["per_seed"])
    assert all("search_fed_corr" in r and "fed_by_search_speed" in r for r in sel["per_seed"])
    assert len(figs["selection.png"].axes) == 4
    evo = figs["evolution.png"]
    assert len(evo.axes) == 3 and _bands(evo) == 6              # 3 panels x 2 arms, 2 seeds each
    for ax in evo.axes:
        labels = [ln.get_label() for ln in ax.get_lines()]
        assert any(l.startswith("evolution") for l in labels)
        assert any(l.startswith("control") for l in labels)
    speed = {ln.get_label().split(" ")[0]: ln.get_ydata() for ln in evo.axes[0].get_lines()}
    assert np.nanmean(speed["evolution"]) > np.nanmean(speed["control"])
    assert "control +0.000" in evo._suptitle.get_text()
    assert _bands(figs["population.png"]) == 5    # population and mean energy of both arms, max energy
    # the gallery: six 3-D renders (images, not patches) with their children in the title
    gal = figs["gallery.png"]
    assert len(gal.axes) == 6 and all(len(ax.images) == 1 for ax in gal.axes)
    assert all("children" in ax.get_title() and "family" in ax.get_title() for ax in gal.axes)
    img = gal.axes[0].images[0].get_array()
    assert img.shape == (120, 160, 3)
    # the lineage is coloured by family: the children that kept a parent's body share its colour
    lin = figs["lineage.png"]
    assert "family" in lin.axes[0].get_title() and "seed 0" in lin.axes[0].get_title()
    assert len({ln.get_color() for ln in lin.axes[0].get_lines() if ln.get_linewidth() == 2.0}) > 1
    with Image.open(tmp_path / "arena.gif") as gif:
        assert 1 < gif.n_frames <= 80 and gif.size[0] <= 320


def test_ecosystem_pictures_degrade_without_the_new_records(tmp_path):
    from experiments.kinds.ecosystem import plot as eco_plot

    figs = _plot(eco_plot, [_eco_run(arms=("evolution",), positions=False)], tmp_path)
    assert not (tmp_path / "arena.gif").exists()               # no positions records: no GIF
    evo = figs["evolution.png"]
    assert all(not any("control" in ln.get_label() for ln in ax.get_lines()) for ax in evo.axes)
    old = [{k: v for k, v in r.items() if k not in ("sim_s", "newborn_speed", "intake_rate",
                                                      "mean_modules", "num_modules")}
           for r in _eco_run(arms=("evolution",), positions=False).records if r.get("event") != "arena"]
    figs = _plot(eco_plot, [_run(old, config={"seeds": [0, 1]})], tmp_path / "old")
    assert "evolution.png" not in figs and "gallery.png" in figs


def test_ecosystem_evolution_figure_of_a_one_seed_run_reads_the_summarys_interval(tmp_path):
    # a one-seed run's summary has no per_seed: its gains are the kind's interval records
    from experiments.kinds.ecosystem import plot as eco_plot

    recs = [{"seed": 0, "event": "birth", "id": k, "parents": [] if k < 2 else [0, 1], "sim_s": float(t),
             "tick": 30 * t, "newborn_speed": 0.01 * t, "num_modules": 3}
            for k, t in enumerate(range(1, 40, 3))]
    recs += [{"seed": 0, "tick": 30 * t, "sim_s": float(t), "population": 5, "intake_rate": 0.1,
              "mean_energy": 5.0, "max_energy": 9.0, "births": 0, "deaths": 0, "miscarriages": 0,
              "bank_modules": 20, "world_modules": 30, "diversity": 0.5} for t in range(0, 40, 5)]
    summary = {"newborn_speed_gain": {"mean": 1.5, "ci95": None, "n": 1}, "control_newborn_speed_gain": None}
    figs = _plot(eco_plot, [_run(recs, summary, config={"seeds": [0]})], tmp_path)
    assert "evolution +1.500" in figs["evolution.png"]._suptitle.get_text()
