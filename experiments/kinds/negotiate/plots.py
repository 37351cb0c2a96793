"""Plots of ``negotiate``: dims and utilities over the rounds, and each run's final partition."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from experiments.kinds.negotiate.schema import NegotiateConfig
from experiments.plotting import by_seed, colour, figure, first_seed, pyplot, save, seed_band

def _seed_records(run_, seed=None) -> tuple[list[dict], dict | None]:
    seed = first_seed(run_) if seed is None else seed
    recs = [r for r in run_.records if r.get("seed") == seed]
    rounds = [r for r in recs if not r.get("final")]
    final = next((r for r in recs if r.get("final")), None)
    return rounds, final


def plot(runs, out_dir: Path) -> list[Path]:
    """Per robot: claimed dims and utilities over the rounds (mean over seeds with a 95 % band;
    a seed that agreed earlier holds its agreed offer); runs overlaid, one colour per run and
    robot. Per run: the final partition of its first seed (a one-seed picture)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    fig, (ax1, ax2) = figure(1, 2, figsize=(11, 4))
    k = 0
    for run_ in runs:
        per = by_seed(run_.records, lambda r: not r.get("final") and "dims" in r)
        if not per:
            continue
        names = list(dict.fromkeys(n for rs in per.values() for r in rs for n in r["dims"]))
        pre = f"{run_.label}: " if len(runs) > 1 else ""
        for n in names:
            have = [rs for rs in per.values() if n in rs[0]["dims"]]
            xs = [[r["round"] for r in rs] for rs in have]
            c = colour(k)
            k += 1
            seed_band(ax1, xs, [[r["dims"][n] for r in rs] for rs in have], f"{pre}{n}", c,
                      marker=".", ragged="hold")
            seed_band(ax2, xs, [[r["utilities"][n] for r in rs] for rs in have], f"{pre}{n}", c,
                      marker=".", ragged="hold")
    ax1.set(xlabel="round (offer)", ylabel="dim of the robot's part in the offer", title="offer dimensions")
    ax2.set(xlabel="round (offer)", ylabel="utility of the robot's part", title="utilities")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    paths.append(save(fig, out_dir / "negotiate_rounds.png", dpi=100))
    for run_ in runs:
        cfg = NegotiateConfig.model_validate(run_.config)
        seed = first_seed(run_) if run_.records else cfg.seeds[0]
        _, final = _seed_records(run_, seed)
        p = out_dir / f"negotiate_partition_{run_.label}.png"
        _draw_partition(cfg, None if final is None else final.get("offer"), p, title=run_.label, seed=seed)
        paths.append(p)
    return paths


def _draw_partition(cfg: NegotiateConfig, offer, path: Path, title: str = "", seed: int = 0) -> None:
    plt = pyplot()

    task_spec, robot_specs = cfg.instance(seed)
    task = task_spec.build()
    robots = [r.build() for r in robot_specs]
    R = len(robots)
    colours = plt.get_cmap("tab10")
    fig, ax = plt.subplots(figsize=(6, 5))
    x = None if offer is None else np.asarray(offer, dtype=float)
    if task.type == "area":
        ext = np.asarray(task.polygon.exterior.coords)
        ax.plot(ext[:, 0], ext[:, 1], "k-", lw=1)
        if x is not None:
            for i, part in enumerate(task.split(x, R)):
                geoms = getattr(part, "geoms", [part])
                for g in geoms:
                    if g.is_empty or g.geom_type != "Polygon":
                        continue
                    c = np.asarray(g.exterior.coords)
                    ax.fill(c[:, 0], c[:, 1], color=colours(i % 10), alpha=0.45)
    elif task.type == "perimeter":
        ring = np.vstack([task.vertices, task.vertices[:1]])
        ax.plot(ring[:, 0], ring[:, 1], "k:", lw=1)
        if x is not None:
            for i, (a, b) in enumerate(task.arcs(x, R)):
                if b > a:
                    pts = task.point_at(np.linspace(a, b, 100))
                    ax.plot(pts[:, 0], pts[:, 1], color=colours(i % 10), lw=4)
    else:
        items = {"foraging": lambda: task.objects[:, :2], "target_points": lambda: task.points,
                 "comm_range": lambda: task.relays[:, :2]}[task.type]()
        own = task.owners(x, R)[0] if x is not None else np.full(len(items), -1)
        for m, (px, py) in enumerate(items):
            c = colours(own[m] % 10) if own[m] >= 0 else "grey"
            ax.scatter([px], [py], color=c, s=60, marker="o", edgecolor="k")
    for i, r in enumerate(robots):
        ax.scatter([r.position[0]], [r.position[1]], color=colours(i % 10), marker="^", s=120,
                   edgecolor="k", label=r.name, zorder=5)
    ax.set_aspect("equal")
    ax.set(xlabel="x (m)", ylabel="y (m)",
           title=f"{title} {task.type} (seed {seed}): "
           + ("agreed partition" if x is not None else "no agreement"))
    ax.legend(fontsize=8)
    save(fig, path, dpi=100)
