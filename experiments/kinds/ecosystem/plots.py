"""Default plots of the ``ecosystem`` kind."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from experiments.plotting import colour, first_seed, pyplot, seed_band
from experiments.plotting import save as save_figure

__all__ = ["plot"]


def _periodic(run_) -> dict[int, list[dict]]:
    out: dict[int, list[dict]] = {}
    for r in run_.records:
        if "event" not in r and "population" in r:
            out.setdefault(r["seed"], []).append(r)
    return out


def _events(run_, name: str, seed: int | None = None) -> list[dict]:
    return [r for r in run_.records if r.get("event") == name
            and (seed is None or r["seed"] == seed)]


def plot(runs, out_dir: Path) -> list[Path]:
    """population.png (population and mean energy), births_deaths.png (cumulative births,
    deaths, miscarriages), bank.png (organ-bank stock and modules in robots), diversity.png,
    lineage.png (who descends from whom, by birth tick), gallery.png (the bodies with the most
    children, top view of their modules). Curves are the mean over seeds with a 95 % band, one
    colour per run; lineage and gallery are one-seed pictures (the first run's first seed)."""
    plt = pyplot()

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []

    def save(fig, name):
        paths.append(save_figure(fig, out_dir / name, dpi=90))

    def band(ax, run_, key, label, c, **kw):
        per = _periodic(run_)
        if per:
            xs = [[r["tick"] for r in rs] for rs in per.values()]
            ys = [[key(r) for r in rs] for rs in per.values()]
            seed_band(ax, xs, ys, label, c, **kw)

    multi = len(runs) > 1
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    for i, run_ in enumerate(runs):
        c = colour(i)
        band(ax1, run_, lambda r: r["population"], run_.label, c)
        band(ax2, run_, lambda r: r["mean_energy"], run_.label, c)
        band(ax2, run_, lambda r: r["max_energy"], None, c, ls=":", lw=0.8, alpha=0.1)
    ax1.set_ylabel("population")
    ax2.set_ylabel("energy, J (mean; dotted: max)")
    ax2.set_xlabel("tick")
    ax1.legend(fontsize=7)
    ax1.set_title("ecosystem: population and energy")
    save(fig, "population.png")

    fig, ax = plt.subplots(figsize=(7, 4))
    for i, run_ in enumerate(runs):
        pre = f"{run_.label}: " if multi else ""
        c = [colour(3 * i), colour(3 * i + 1), colour(3 * i + 2)]
        band(ax, run_, lambda r: r["births"], f"{pre}births", c[0])
        band(ax, run_, lambda r: r["deaths"], f"{pre}deaths", c[1], ls="--")
        band(ax, run_, lambda r: r["miscarriages"], f"{pre}miscarriages", c[2], ls=":")
    ax.set_xlabel("tick")
    ax.set_ylabel("cumulative count")
    ax.legend(fontsize=7)
    ax.set_title("births, deaths and miscarriages")
    save(fig, "births_deaths.png")

    fig, ax = plt.subplots(figsize=(7, 4))
    for i, run_ in enumerate(runs):
        pre = f"{run_.label}: " if multi else ""
        band(ax, run_, lambda r: r["bank_modules"], f"{pre}organ bank", colour(2 * i))
        band(ax, run_, lambda r: r["world_modules"], f"{pre}in robots", colour(2 * i + 1), ls="--")
        band(ax, run_, lambda r: r["bank_modules"] + r["world_modules"], None, "k", ls=":", lw=0.8,
             band=False)
    ax.set_xlabel("tick")
    ax.set_ylabel("modules (dotted: total, constant)")
    ax.legend(fontsize=7)
    ax.set_title("closed ecosystem: organ-bank stock")
    save(fig, "bank.png")

    fig, ax = plt.subplots(figsize=(7, 3.5))
    for i, run_ in enumerate(runs):
        band(ax, run_, lambda r: r["diversity"], run_.label, colour(i))
    ax.set_xlabel("tick")
    ax.set_ylabel("morphology diversity")
    ax.set_title("morphology diversity")
    ax.legend(fontsize=7)
    save(fig, "diversity.png")

    # one-seed pictures: the lineage and the gallery of the first run's first seed
    run0 = runs[0]
    seeds = list(_periodic(run0))
    seed = first_seed(run0) if first_seed(run0) in seeds else (seeds[0] if seeds else None)
    births = _events(run0, "birth", seed)
    deaths = {r["id"]: r for r in _events(run0, "death", seed)}
    last = max([r["tick"] for r in run0.records if "tick" in r and r.get("seed") == seed],
               default=0)
    fig, ax = plt.subplots(figsize=(8, 5))
    ypos = {b["id"]: k for k, b in enumerate(births)}
    for b in births:
        y = ypos[b["id"]]
        end = deaths[b["id"]]["tick"] if b["id"] in deaths else last
        ax.plot([b["tick"], end], [y, y], c="tab:blue" if b["parents"] else "tab:gray", lw=1.5)
        for p in b["parents"]:
            if p in ypos:
                ax.plot([b["tick"], b["tick"]], [ypos[p], y], c="tab:orange", lw=0.6, alpha=0.7)
    ax.set_xlabel("tick")
    ax.set_ylabel("individual (birth order)")
    ax.set_title(f"lineage (seed {seed}): lifetimes (blue: born of parents, grey: initial) and "
                 "parent links", fontsize=9)
    save(fig, "lineage.png")

    kids: dict[int, int] = {}
    for b in births:
        for p in b["parents"]:
            kids[p] = kids.get(p, 0) + 1
    ranked = sorted(births, key=lambda b: (-kids.get(b["id"], 0), b["id"]))[:6]
    fig, axes = plt.subplots(1, max(1, len(ranked)), figsize=(2.2 * max(1, len(ranked)), 2.6))
    axes = np.atleast_1d(axes)
    from modules import Genome, layout
    colors = {"head": "gold", "joint": "tab:blue", "brick": "tab:red"}
    for ax, b in zip(axes, ranked):
        g = Genome.from_json(b["genome"])
        # oblique view: a module one cell up is drawn a third of a cell up and right
        for p in sorted(layout(g), key=lambda p: (p.cell[2], -p.cell[1], p.cell[0])):
            x, y, z = p.cell
            ax.add_patch(plt.Rectangle((x + 0.35 * z - 0.45, y + 0.35 * z - 0.45), 0.9, 0.9,
                                       facecolor=colors.get(p.node.type, "grey"),
                                       edgecolor="k", lw=0.6, alpha=0.9))
        ax.set_xlim(-3.5, 3.5)
        ax.set_ylim(-3.5, 3.5)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(f"#{b['id']}: {kids.get(b['id'], 0)} children, {g.num_modules} modules",
                     fontsize=7)
    if not ranked:
        axes[0].set_axis_off()
    fig.suptitle(f"most successful bodies, seed {seed} (oblique top view; gold head, blue joint, "
                 "red brick)",
                 fontsize=9)
    save(fig, "gallery.png")
    return paths


