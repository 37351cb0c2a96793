"""Plots of ``mission``: the map with areas and trajectories, progress per method, energy per robot."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from experiments.plotting import by_seed, first_seed, per_seed_summaries, pyplot, save, seed_band, seed_bars, trajectories
from experiments.plotting import colour as cycle_colour

def _colours():
    from envs.task_world.render import ROBOT_COLOURS

    return [tuple(c / 255 for c in col) for col in ROBOT_COLOURS]


def _progress_band(ax, samples, method, key, label, c, **kw) -> None:
    """``key`` over mission time for ``method``: mean over seeds with a 95 % band (a seed that
    finished holds its final value)."""
    per = by_seed(samples, lambda r: r["method"] == method)
    if per:
        seed_band(ax, [[s["t"] for s in ss] for ss in per.values()],
                  [[s[key] for s in ss] for ss in per.values()], label, c, ragged="hold", **kw)


def plot(runs, out_dir: Path) -> list[Path]:
    """Per run: the map with each robot's area and trajectory for every method (the run's first
    seed, a one-seed picture); progress over time per method (mean over seeds with a 95 %
    band); energy per robot per method (mean bar, 95 % error bar, seed dots). With several runs,
    ``progress.png`` overlays every run's progress bands (one colour per run and method)."""
    plt = pyplot()
    from matplotlib.patches import Polygon as MplPolygon, Rectangle

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    cols = _colours()
    overlay: list[tuple] = []
    for run_ in runs:
        if not run_.records:
            continue
        seed = first_seed(run_)
        recs = [r for r in run_.records if r.get("seed") == seed]
        all_samples = [r for r in run_.records if r.get("type") == "sample"]
        cfg = run_.config or {}
        mission = cfg.get("mission", "mission")
        maps = [r for r in recs if r.get("type") == "map"]
        methods = list(dict.fromkeys(r["method"] for r in recs if r.get("type") == "sample"))
        if not maps or not methods:
            continue
        mp = maps[0]
        names = list(dict.fromkeys(n for r in recs if r.get("type") == "sample" for n in r["pos"]))
        colour = {n: cols[i % len(cols)] for i, n in enumerate(names)}
        tag = f"{run_.label}_seed{seed}".replace("/", "_")
        run_tag = f"{run_.label}".replace("/", "_")
        # 1. map, areas, trajectories
        fig, axes = plt.subplots(1, len(methods), figsize=(4.2 * len(methods), 4.4), squeeze=False)
        for ax, m in zip(axes[0], methods):
            ax.add_patch(Rectangle((0, 0), mp["width"], mp["height"], fill=False, lw=1))
            x0, y0, x1, y1 = mp["drop_zone"]
            if mission == "cooperative_transport":
                ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, color="gold", alpha=0.5))
            for o in mp["obstacles"]:
                ax.add_patch(MplPolygon(o, color="0.45"))
            ev = [r for r in recs if r.get("type") == "event" and r["method"] == m]
            for e in ev:
                if e["event"] not in ("allocation", "renegotiation"):
                    continue
                for n, part in e["split"].items():
                    if isinstance(part, dict):
                        for ring in part["rings"]:
                            ax.add_patch(MplPolygon(ring, facecolor=colour.get(n, "k"), alpha=0.18,
                                                    edgecolor=colour.get(n, "k"),
                                                    hatch="//" if e["event"] == "renegotiation" else None))
                    else:
                        for k in part:
                            ox, oy, mass = mp["objects"][k]
                            ax.scatter([ox], [oy], marker="s", s=30 + 4 * mass, color=colour.get(n, "k"),
                                       edgecolor="k", zorder=4)
            samples = [r for r in recs if r.get("type") == "sample" and r["method"] == m]
            trajectories(ax, samples, names, colour)
            for e in ev:
                if e["event"] == "failure" and samples:
                    last = [s["pos"][e["robot"]] for s in samples if e["robot"] in s["pos"]]
                    if last:
                        ax.scatter([last[-1][0]], [last[-1][1]], marker="x", s=80, color="k", zorder=5)
            if mp["victims"]:
                v = np.array(mp["victims"])
                ax.scatter(v[:, 0], v[:, 1], marker="+", color="red", s=50, zorder=5)
            ax.set_xlim(0, mp["width"])
            ax.set_ylim(0, mp["height"])
            ax.set_aspect("equal")
            ax.set_title(m)
        axes[0][0].legend(fontsize=7, loc="upper right")
        fig.suptitle(f"{mission} (seed {seed}): areas / objects and trajectories (x = failure)")
        paths.append(save(fig, out_dir / f"{tag}_map.png", dpi=90))
        # 2. progress over time
        key, ylabel = {"search_and_rescue": ("victims_found", "victims found"),
                       "cooperative_mapping": ("coverage", "coverage (share of coverable cells)"),
                       "cooperative_transport": ("delivered", "objects delivered")}.get(mission, ("coverage", "coverage"))
        fig, ax = plt.subplots(figsize=(6, 4))
        for j, m in enumerate(methods):
            _progress_band(ax, all_samples, m, key, m, cycle_colour(j), lw=2.2 if m == "negotiation" else 1.4)
            overlay.append((run_, mission, key, ylabel, m, all_samples))
        ax.set_xlabel("mission time, s")
        ax.set_ylabel(ylabel)
        ax.set_title(f"{mission}: progress per method")
        ax.legend(fontsize=8)
        paths.append(save(fig, out_dir / f"{run_tag}_progress.png", dpi=90))
        # 3. energy per robot: each seed's figure, mean bar + interval + seed dots
        per = [f.get("energy_j_by_method") or {} for f in per_seed_summaries(run_.summary).values()]
        per = [e for e in per if e]
        if per:
            fig, ax = plt.subplots(figsize=(6, 4))
            ms = list(dict.fromkeys(m for e in per for m in e))
            width = 0.8 / max(len(ms), 1)
            for j, m in enumerate(ms):
                vals = [[e[m][n] / 1000 for e in per if m in e and n in e[m]] for n in names]
                seed_bars(ax, np.arange(len(names)) + j * width, vals, width, m, cycle_colour(j))
            ax.set_xticks(np.arange(len(names)) + 0.4 - width / 2)
            ax.set_xticklabels(names)
            ax.set_ylabel("energy, kJ")
            ax.set_title(f"{mission}: energy per robot")
            ax.legend(fontsize=8)
            paths.append(save(fig, out_dir / f"{run_tag}_energy.png", dpi=90))
    if len(runs) > 1 and overlay:
        fig, ax = plt.subplots(figsize=(7, 4.5))
        for k, (run_, mission, key, _, m, samples) in enumerate(overlay):
            _progress_band(ax, samples, m, key, f"{run_.label} ({mission}): {m}", cycle_colour(k))
        ax.set_xlabel("mission time, s")
        ax.set_ylabel(" / ".join(dict.fromkeys(o[3] for o in overlay)))
        ax.set_title("progress per run and method")
        ax.legend(fontsize=7)
        paths.append(save(fig, out_dir / "progress.png", dpi=90))
    return paths
