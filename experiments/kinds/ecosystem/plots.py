"""Default plots of the ``ecosystem`` kind.

Curves over seeds (mean with a 95 % Student-t band, :func:`experiments.plotting.seed_band`;
one colour per run):

- ``population.png`` — population and mean energy (dotted: max energy);
- ``births_deaths.png`` — cumulative births, deaths, miscarriages;
- ``bank.png`` — organ-bank stock and modules in robots (dotted: their constant total);
- ``diversity.png`` — morphology diversity;
- ``evolution.png`` — **evolution against control**: per time window of the run
  (:data:`WINDOWS` equal windows of simulated time, or of ticks for records without
  ``sim_s``), the mean newborn speed (m/s, the ``newborn_speed`` of the birth records of
  children of matings), the energy intake rate (J/s per living robot, the periodic records'
  ``intake_rate``) and the newborn body size (modules of those children); solid lines for the
  evolution arm, dashed for the control arm, each the mean over seeds of the per-seed window
  means with its 95 % band (a window in which a seed had no newborn is left out of that
  window's mean for that seed). The title quotes the summaries' ``newborn_speed_gain`` and
  ``control_newborn_speed_gain`` (mean over seeds) when they are there. Not drawn for runs
  whose records have neither ``newborn_speed`` nor ``intake_rate`` (older runs).
- ``selection.png`` and ``selection.json`` — **why** newborn speed changes or not
  (:mod:`experiments.kinds.ecosystem.selection`): per seed and arm the standardized selection
  differential on newborn speed (S / sd, points, and the correlation of energy gathered with
  children, crosses), the parent-offspring regression of newborn speed (pooled seeds, slope =
  heritability in the legend) and the share of lives that fed against the distance from the
  first logged position to the nearest source (pooled seeds), and, for the lives born beyond
  one feeding radius, the fed share by third of their search speed in the world (mean over
  seeds; the legend gives the correlation of newborn speed with it). The JSON holds every figure per
  seed and arm and their means over seeds. Only the first run's; not drawn for runs without
  birth and death records.

When a run has a control arm (records with ``arm = "control"``), population and diversity
draw it dashed; births, bank and every one-seed picture show the evolution arm (records
without ``arm`` are the evolution arm).

One-seed pictures (the first run's first seed, evolution arm; the title names the seed):

- ``lineage.png`` — each individual's lifetime as a line at its birth order, coloured by its
  **body family**, with links to its parents; founders start with a square;
- ``gallery.png`` — the six bodies with the most children, rendered in 3-D by pybullet's
  TinyRenderer (:func:`modules.render_body`, each settled on the ground), titled with id,
  children, modules and family; falls back to a flat drawing of the lattice cells when a body
  cannot be rendered;
- ``arena.gif`` — the arena seen from above over time, from the ``arena`` record and the
  ``positions`` records (at most :data:`GIF_FRAMES` frames, evenly spread): walls, obstacles
  (brown squares), sources as discs of the feeding radius whose green deepens with their stock
  (relative to the largest stock seen), robots as dots coloured by body family with a heading
  tick. Not drawn when the run logged no positions (``positions_every = 0``, older runs).

**Body family.** Two bodies are of one family when their bodies are built alike: the same
module type in the same lattice cell, attached to the module in the same cell, and every joint
module turned the same way (its orientation matrix, which sets its two axes), ignoring every
brain parameter (the CPG parameters of each module and the global brain). Genome details that
change nothing in the built body (the quarter-turn of a leaf brick, the order faces are listed
in) do not split a family. The family is 8 hex digits of the SHA-256 of that description's
canonical JSON (:func:`family`). Offspring that inherit a parent's body with a re-learned or
mutated brain stay in its family; a body mutation or a crossover that changes the body starts
a new one. In a seed's pictures the families are
ranked by how many individuals were born into them (founders included); the
:data:`NAMED_FAMILIES` largest get their own colour and a name ``F1``, ``F2``, ... (largest
first), the others are drawn grey. Bodies whose genome is missing from their birth record are
grey too.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from experiments.kinds.ecosystem.selection import (DISTANCE_BANDS, Selection, selection_figures,
                                                   selection_summary)
from experiments.plotting import colour, first_seed, per_seed_summaries, pyplot, seed_band
from experiments.plotting import save as save_figure

__all__ = ["plot", "family", "WINDOWS", "GIF_FRAMES", "NAMED_FAMILIES"]

#: time windows of evolution.png
WINDOWS = 8
#: most frames in arena.gif
GIF_FRAMES = 80
#: families with their own colour in the one-seed pictures
NAMED_FAMILIES = 9
#: colour of the other families (and of bodies without a genome)
OTHER = "#b0b0b0"
EVOLUTION, CONTROL = "evolution", "control"


# -- families --------------------------------------------------------------------------------

def _morphology(g) -> list[str]:
    """The built body without its brain: per module its lattice cell, its parent's cell, its
    type and, for a joint module, its orientation (which sets its two axes); sorted."""
    from modules import MODULE_TYPES, layout

    placed = layout(g)
    cell = {p.path: list(p.cell) for p in placed}
    return sorted(json.dumps([cell[p.path], cell[p.parent] if p.parent else None, p.node.type,
                              p.rot.tolist() if MODULE_TYPES[p.node.type].dof else None])
                  for p in placed)


def family(genome) -> str:
    """The body family of ``genome`` (a :class:`modules.Genome`, its JSON text or dict): 8 hex
    digits of the SHA-256 of its morphology without brain parameters (module docstring)."""
    canon = json.dumps(_morphology(_genome(genome)), separators=(",", ":"))
    return hashlib.sha256(canon.encode()).hexdigest()[:8]


def _genome(g):
    from modules import Genome

    if isinstance(g, Genome):
        return g
    if isinstance(g, dict):
        return Genome.from_dict(g)
    return Genome.from_json(g)


class _Families:
    """Families of one seed's births: ``of[id]`` the family (None without a genome), ``name``
    and ``colour`` per family (named families ranked by size, the rest grey)."""

    def __init__(self, births: list[dict]) -> None:
        self.of: dict = {}
        self.genome: dict = {}
        for b in births:
            fam = None
            if b.get("genome") is not None:
                try:
                    g = _genome(b["genome"])
                    self.genome[b["id"]] = g
                    fam = family(g)
                except ValueError:
                    fam = None
            self.of[b["id"]] = fam
        count: dict = {}
        for fam in self.of.values():
            if fam is not None:
                count[fam] = count.get(fam, 0) + 1
        ranked = sorted(count, key=lambda f: -count[f])        # stable: first born first on ties
        self.count = count
        self.ranked = ranked
        palette = [colour(k) for k in range(10) if k != 7]     # tab10 without its grey
        self.colours = {f: palette[k] for k, f in enumerate(ranked[:min(NAMED_FAMILIES,
                                                                         len(palette))])}
        self.names = {f: f"F{k + 1}" for k, f in enumerate(self.colours)}

    def colour(self, rid) -> str:
        return self.colours.get(self.of.get(rid), OTHER)

    def name(self, rid) -> str:
        fam = self.of.get(rid)
        if fam is None:
            return "?"
        return self.names.get(fam, fam[:4])


# -- records ---------------------------------------------------------------------------------

def _arm(r: dict) -> str:
    return r.get("arm", EVOLUTION)


def _arms(run_) -> list[str]:
    have = {_arm(r) for r in run_.records}
    return [a for a in (EVOLUTION, CONTROL) if a in have]


def _periodic(run_, arm: str = EVOLUTION) -> dict:
    out: dict = {}
    for r in run_.records:
        if "event" not in r and "population" in r and _arm(r) == arm:
            out.setdefault(r.get("seed", 0), []).append(r)
    return out


def _events(run_, name: str, seed=None, arm: str = EVOLUTION) -> list[dict]:
    return [r for r in run_.records if r.get("event") == name and _arm(r) == arm
            and (seed is None or r.get("seed", 0) == seed)]


def _modules(b: dict) -> float:
    if b.get("num_modules") is not None:
        return float(b["num_modules"])
    try:
        return float(_genome(b["genome"]).num_modules)
    except (KeyError, TypeError, ValueError):
        return float("nan")


# -- the figures -----------------------------------------------------------------------------

def plot(runs, out_dir: Path) -> list[Path]:
    """Write the figures of the module docstring into ``out_dir``; returns their paths."""
    plt = pyplot()

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []

    def save(fig, name):
        paths.append(save_figure(fig, out_dir / name, dpi=90))

    def band(ax, run_, key, label, c, arm=EVOLUTION, **kw):
        per = _periodic(run_, arm)
        if per:
            xs = [[r["tick"] for r in rs] for rs in per.values()]
            ys = [[key(r) for r in rs] for rs in per.values()]
            seed_band(ax, xs, ys, label, c, **kw)

    def both_arms(ax, run_, key, label, c, **kw):
        """The evolution arm, and the control arm dashed when the run has one."""
        ctl = CONTROL in _arms(run_)
        band(ax, run_, key, f"{label}: evolution" if ctl and label else label, c, **kw)
        if ctl:
            kw = {**kw, "ls": "--"}
            band(ax, run_, key, f"{label}: control" if label else None, c, CONTROL, **kw)

    def finish(fig, ax, ylabel, title, name):
        """Label a one-panel figure over ticks, add its legend and save it as ``name``."""
        ax.set_xlabel("tick")
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=7)
        ax.set_title(title)
        save(fig, name)

    multi = len(runs) > 1
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    for i, run_ in enumerate(runs):
        c = colour(i)
        both_arms(ax1, run_, lambda r: r["population"], run_.label, c)
        both_arms(ax2, run_, lambda r: r["mean_energy"], run_.label, c)
        band(ax2, run_, lambda r: r["max_energy"], None, c, ls=":", lw=0.8, alpha=0.1)
    ax1.set_ylabel("population")
    ax2.set_ylabel("energy, J (mean; dotted: max)")
    ax2.set_xlabel("tick")
    ax1.legend(fontsize=7)
    ax1.set_title("ecosystem: population and energy")
    save(fig, "population.png")

    fig, ax = plt.subplots(figsize=(7, 4))
    counts = (("births", {}), ("deaths", {"ls": "--"}), ("miscarriages", {"ls": ":"}))
    for i, run_ in enumerate(runs):
        pre = f"{run_.label}: " if multi else ""
        for k, (key, kw) in enumerate(counts):
            band(ax, run_, lambda r, key=key: r[key], f"{pre}{key}", colour(3 * i + k), **kw)
    finish(fig, ax, "cumulative count", "births, deaths and miscarriages", "births_deaths.png")

    fig, ax = plt.subplots(figsize=(7, 4))
    for i, run_ in enumerate(runs):
        pre = f"{run_.label}: " if multi else ""
        band(ax, run_, lambda r: r["bank_modules"], f"{pre}organ bank", colour(2 * i))
        band(ax, run_, lambda r: r["world_modules"], f"{pre}in robots", colour(2 * i + 1), ls="--")
        band(ax, run_, lambda r: r["bank_modules"] + r["world_modules"], None, "k", ls=":", lw=0.8,
             band=False)
    finish(fig, ax, "modules (dotted: total, constant)", "closed ecosystem: organ-bank stock", "bank.png")

    fig, ax = plt.subplots(figsize=(7, 3.5))
    for i, run_ in enumerate(runs):
        both_arms(ax, run_, lambda r: r["diversity"], run_.label, colour(i))
    finish(fig, ax, "morphology diversity", "morphology diversity", "diversity.png")

    fig = _evolution(plt, runs)
    if fig is not None:
        save(fig, "evolution.png")
    sel = selection_figures(runs[0].records)
    if any(f.lives for f in sel):
        save(_selection(plt, sel), "selection.png")
        path = out_dir / "selection.json"
        path.write_text(json.dumps(selection_summary(sel), indent=1) + "\n")
        paths.append(path)

    # one-seed pictures: the first run's first seed, evolution arm
    run0 = runs[0]
    seeds = list(_periodic(run0))
    seed = first_seed(run0) if first_seed(run0) in seeds else (seeds[0] if seeds else None)
    births = _events(run0, "birth", seed)
    fams = _Families(births)
    save(_lineage(plt, run0, seed, births, fams), "lineage.png")
    save(_gallery(plt, seed, births, fams), "gallery.png")
    gif = _arena_gif(run0, seed, fams, out_dir / "arena.gif")
    if gif is not None:
        paths.append(gif)
    return paths


def _gain(v) -> float | None:
    """A seed's speed gain: a number, or the ``mean`` of the kind's interval record (what a
    one-seed run's summary holds, having no ``per_seed``); None when absent."""
    if isinstance(v, dict):
        v = v.get("mean")
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    return float(v)


def _evolution(plt, runs):
    """evolution.png: newborn speed, intake rate, newborn modules per time window, per arm."""
    if not any("newborn_speed" in r or "intake_rate" in r for run_ in runs for r in run_.records):
        return None
    panels = [("newborn speed, m/s", "speed"), ("intake rate, J/s per robot", "intake"),
              ("newborn body size, modules", "modules")]
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.8))
    unit = "s"
    for run_ in runs:
        if any(("tick" in r) and ("sim_s" not in r) for r in run_.records
               if r.get("event") == "birth" or ("event" not in r and "population" in r)):
            unit = "tick"
    key = "sim_s" if unit == "s" else "tick"
    end = max([float(r[key]) for run_ in runs for r in run_.records if key in r], default=0.0)
    end = end if end > 0 else 1.0
    edges = np.linspace(0.0, end, WINDOWS + 1)
    centres = (edges[:-1] + edges[1:]) / 2

    def window(t: float) -> int:
        return min(int(float(t) / end * WINDOWS), WINDOWS - 1)

    gains = []
    for i, run_ in enumerate(runs):
        arms = _arms(run_)
        for arm in arms:
            seeds = list(dict.fromkeys(r.get("seed", 0) for r in run_.records if _arm(r) == arm))
            rows = {name: [] for _, name in panels}
            periodic = _periodic(run_, arm)
            for s in seeds:
                acc = {name: [[] for _ in range(WINDOWS)] for _, name in panels}
                for b in _events(run_, "birth", s, arm):
                    if not b.get("parents") or key not in b:
                        continue                          # founders are not newborns
                    w = window(b[key])
                    if b.get("newborn_speed") is not None:
                        acc["speed"][w].append(float(b["newborn_speed"]))
                    acc["modules"][w].append(_modules(b))
                for r in periodic.get(s, []):
                    if r.get("intake_rate") is not None and key in r:
                        acc["intake"][window(r[key])].append(float(r["intake_rate"]))
                for name in rows:
                    rows[name].append([np.nanmean(v) if len(v) and np.isfinite(v).any()
                                       else np.nan for v in acc[name]])
            c = colour(2 * i + (arm == CONTROL))
            label = f"{run_.label}: {arm}" if len(runs) > 1 else arm
            for ax, (_, name) in zip(axes, panels):
                if rows[name] and np.isfinite(np.asarray(rows[name], dtype=float)).any():
                    seed_band(ax, centres, rows[name], label, c, marker="o", ms=3,
                              ls="-" if arm == EVOLUTION else "--")
        per = per_seed_summaries(run_.summary)
        ev = [g for v in per.values() if isinstance(v, dict)
              if (g := _gain(v.get("newborn_speed_gain"))) is not None]
        ct = [g for v in per.values() if isinstance(v, dict)
              if (g := _gain(v.get("control_newborn_speed_gain"))) is not None]
        if ev:
            txt = f"evolution {np.mean(ev):+.3f}"
            if ct:
                txt += f", control {np.mean(ct):+.3f}"
            gains.append((f"{run_.label}: " if len(runs) > 1 else "") + txt)
    for ax, (ylabel, _) in zip(axes, panels):
        ax.set_xlabel(("simulated time, s" if unit == "s" else "tick") + " (window centres)")
        ax.set_ylabel(ylabel)
        if ax.get_lines():
            ax.legend(fontsize=7)
        else:
            ax.text(0.5, 0.5, "no records", ha="center", va="center", transform=ax.transAxes,
                    color="grey")
    title = f"evolution vs control, {WINDOWS} time windows (solid: evolution, dashed: control)"
    if gains:
        title += ("\nnewborn speed gain, last over first quarter (mean over seeds): "
                  + "; ".join(gains))
    fig.suptitle(title, fontsize=9)
    return fig


def _selection(plt, sel: list[Selection]):
    """selection.png: selection on newborn speed, its heritability and the birthplace effect."""
    fig, axes = plt.subplots(1, 4, figsize=(15.5, 3.8))
    arms = list(dict.fromkeys(f.arm for f in sel))
    ax = axes[0]
    for k, arm in enumerate(arms):
        rows = [f for f in sel if f.arm == arm]
        c = colour(k)
        xs = k + np.linspace(-0.15, 0.15, len(rows)) if len(rows) > 1 else [k]
        ax.plot(xs, [np.nan if f.standardized is None else f.standardized for f in rows], "o",
                color=c, label=f"{arm}: S / sd (newborn speed)")
        ax.plot(xs, [np.nan if f.intake_fitness_corr is None else f.intake_fitness_corr
                     for f in rows], "x", color=c, label=f"{arm}: corr(energy gathered, children)")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xticks(range(len(arms)), arms)
    ax.set_ylabel("per seed")
    ax.set_title("selection on newborn speed", fontsize=9)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=6)
    ax = axes[1]
    for k, arm in enumerate(arms):
        pc = np.array([p for f in sel if f.arm == arm for p in f.parent_child], dtype=float)
        if len(pc) == 0:
            continue
        h2 = [f.heritability for f in sel if f.arm == arm and f.heritability is not None]
        lab = f"{arm}: slope {np.mean(h2):.2f} (mean over seeds)" if h2 else arm
        ax.plot(pc[:, 0], pc[:, 1], ".", color=colour(k), ms=2, alpha=0.4, label=lab)
        if len(pc) > 1 and np.ptp(pc[:, 0]) > 0:
            a, b = np.polyfit(pc[:, 0], pc[:, 1], 1)
            x = np.linspace(pc[:, 0].min(), pc[:, 0].max(), 2)
            ax.plot(x, a * x + b, color=colour(k), lw=1.5)
    ax.set_xlabel("mid-parent newborn speed, m/s")
    ax.set_ylabel("child newborn speed, m/s")
    ax.set_title("inheritance (parent-offspring regression)", fontsize=9)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=6)
    ax = axes[2]
    names = ["<= 1 r", "1-2 r", "2-4 r", "> 4 r"][:len(DISTANCE_BANDS) + 1]
    width = 0.8 / max(1, len(arms))
    for k, arm in enumerate(arms):
        rows = [f for f in sel if f.arm == arm and f.band_counts]
        if not rows:
            continue
        n = np.sum([f.band_counts for f in rows], axis=0)
        fed = np.sum([[0.0 if v is None else v * c for v, c in zip(f.fed_by_distance,
                                                                   f.band_counts)]
                      for f in rows], axis=0)
        share = np.where(n > 0, fed / np.maximum(n, 1), np.nan)
        x = np.arange(len(n)) + (k - (len(arms) - 1) / 2) * width
        ax.bar(x, share, width, color=colour(k), label=arm)
        for xi, si, ni in zip(x, share, n):
            if ni:
                ax.text(xi, (0 if np.isnan(si) else si) + 0.02, str(int(ni)), ha="center",
                        fontsize=6)
    ax.set_xticks(range(len(names)), names)
    ax.set_xlabel("first seen at, distance to the nearest source\n(r: feeding radius)",
                  fontsize=8)
    ax.set_ylabel("share of lives that fed (n above)")
    ax.set_ylim(0, 1.1)
    ax.set_title("birthplace and intake", fontsize=9)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=6)
    ax = axes[3]
    for k, arm in enumerate(arms):
        rows = [f for f in sel if f.arm == arm and len(f.fed_by_search_speed) == 3
                and None not in f.fed_by_search_speed]
        if not rows:
            continue
        share = np.mean([f.fed_by_search_speed for f in rows], axis=0)
        x = np.arange(3) + (k - (len(arms) - 1) / 2) * width
        nb = [f.newborn_search_corr for f in rows if f.newborn_search_corr is not None]
        lab = f"{arm}: corr(newborn, search) {np.mean(nb):.2f}" if nb else arm
        ax.bar(x, share, width, color=colour(k), label=lab)
    ax.set_xticks(range(3), ["slowest third", "middle", "fastest third"])
    ax.set_xlabel("search speed in the world (born beyond 1 r)", fontsize=8)
    ax.set_ylabel("share of lives that fed (mean over seeds)")
    ax.set_ylim(0, 1.1)
    ax.set_title("does moving in the world decide who eats?", fontsize=9)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=6)
    fig.suptitle("why newborn speed changes or not: completed lives, "
                 f"{len({f.seed for f in sel})} seed(s)", fontsize=9)
    return fig


def _lineage(plt, run0, seed, births, fams: _Families):
    deaths = {r["id"]: r for r in _events(run0, "death", seed)}
    last = max([r["tick"] for r in run0.records if "tick" in r and r.get("seed") == seed
                and _arm(r) == EVOLUTION], default=0)
    fig, ax = plt.subplots(figsize=(8.8, 5))
    ypos = {b["id"]: k for k, b in enumerate(births)}
    for b in births:
        y = ypos[b["id"]]
        for p in b.get("parents") or []:
            if p in ypos:
                ax.plot([b["tick"], b["tick"]], [ypos[p], y], c="0.55", lw=0.5, alpha=0.6,
                        zorder=1)
    for b in births:
        y = ypos[b["id"]]
        end = deaths[b["id"]]["tick"] if b["id"] in deaths else last
        c = fams.colour(b["id"])
        ax.plot([b["tick"], end], [y, y], c=c, lw=2.0, solid_capstyle="butt", zorder=2)
        if not b.get("parents"):
            ax.plot([b["tick"]], [y], "s", c=c, ms=4, mec="k", mew=0.5, zorder=3)
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], c=fams.colours[f], lw=2,
                      label=f"{fams.names[f]} ({fams.count[f]})") for f in fams.colours]
    if len(fams.ranked) > len(fams.colours) or any(v is None for v in fams.of.values()):
        handles.append(Line2D([], [], c=OTHER, lw=2, label="other families"))
    if handles:
        ax.legend(handles=handles, fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0),
                  title="body family\n(individuals)", title_fontsize=6)
    ax.set_xlabel("tick")
    ax.set_ylabel("individual (birth order)")
    ax.set_title(f"lineage (seed {seed}): lifetimes coloured by body family, squares: founders, "
                 f"grey: parent links; {len(fams.ranked)} families", fontsize=9)
    return fig


def _gallery(plt, seed, births, fams: _Families, size=(160, 120)):
    kids: dict = {}
    for b in births:
        for p in b.get("parents") or []:
            kids[p] = kids.get(p, 0) + 1
    ranked = [b for b in sorted(births, key=lambda b: (-kids.get(b["id"], 0), b["id"]))
              if b["id"] in fams.genome][:6]
    n = max(1, len(ranked))
    fig, axes = plt.subplots(1, n, figsize=(2.3 * n, 2.3))
    axes = np.atleast_1d(axes)
    world = None
    try:
        from modules import World, render_body

        world = World() if ranked else None
        for ax, b in zip(axes, ranked):
            g = fams.genome[b["id"]]
            try:
                ax.imshow(render_body(g, size=size, world=world))
            except Exception:        # a body pybullet cannot build or draw: the flat picture
                _flat_body(plt, ax, g)
            ax.set_xticks([])
            ax.set_yticks([])
            c = fams.colour(b["id"])
            for sp in ax.spines.values():
                sp.set_edgecolor(c)
                sp.set_linewidth(3)
            ax.set_title(f"#{b['id']}: {kids.get(b['id'], 0)} children, {g.num_modules} modules\n"
                         f"family {fams.name(b['id'])}", fontsize=7, color="k")
    finally:
        if world is not None:
            world.close()
    if not ranked:
        axes[0].set_axis_off()
    fig.suptitle(f"most successful bodies, seed {seed} (by children; pybullet TinyRenderer; "
                 "gold head, blue joint, red brick; frame: family colour)", fontsize=8)
    return fig


def _flat_body(plt, ax, g) -> None:
    """Oblique top view of the lattice cells (the fallback of the gallery)."""
    from modules import layout

    colors = {"head": "gold", "joint": "tab:blue", "brick": "tab:red"}
    for p in sorted(layout(g), key=lambda p: (p.cell[2], -p.cell[1], p.cell[0])):
        x, y, z = p.cell
        ax.add_patch(plt.Rectangle((x + 0.35 * z - 0.45, y + 0.35 * z - 0.45), 0.9, 0.9,
                                   facecolor=colors.get(p.node.type, "grey"),
                                   edgecolor="k", lw=0.6, alpha=0.9))
    ax.set_xlim(-3.5, 3.5)
    ax.set_ylim(-3.5, 3.5)
    ax.set_aspect("equal")


def _rgb(c) -> tuple[int, int, int]:
    from matplotlib.colors import to_rgb

    return tuple(int(round(255 * v)) for v in to_rgb(c))


def _arena_gif(run0, seed, fams: _Families, path: Path, px: int = 240) -> Path | None:
    """arena.gif of one seed (evolution arm); None when there are no positions to draw."""
    arena = _events(run0, "arena", seed)
    frames = [r for r in _events(run0, "positions", seed) if r.get("robots") is not None]
    if not arena or not frames:
        return None
    from PIL import Image, ImageDraw

    a = arena[0]
    size = float(a["size"])
    sources = np.asarray(a.get("sources") or [], dtype=float).reshape(-1, 2)
    obstacles = np.asarray(a.get("obstacles") or [], dtype=float).reshape(-1, 3)
    src_r = float(a.get("source_radius", 0.0))
    obs_half = float(a.get("obstacle_size", 0.0)) / 2
    pick = np.unique(np.linspace(0, len(frames) - 1, min(GIF_FRAMES, len(frames))).round()
                     .astype(int))
    frames = [frames[k] for k in pick]
    top = max([max(r.get("stock") or [0.0]) for r in frames], default=0.0) or 1.0
    margin, caption = 8, 16
    scale = (px - 2 * margin) / size

    def P(x, y):                     # metres (arena centred at 0) -> pixels, y up
        return (margin + (x + size / 2) * scale, caption + margin + (size / 2 - y) * scale)

    floor, empty, full = (236, 233, 222), (222, 236, 214), (70, 160, 70)
    rob_r = max(3.0, 0.08 * scale)
    images = []
    for r in frames:
        img = Image.new("RGB", (px, px + caption), (255, 255, 255))
        d = ImageDraw.Draw(img)
        d.rectangle([*P(-size / 2, size / 2), *P(size / 2, -size / 2)], fill=floor,
                    outline=(60, 60, 70), width=3)
        stock = list(r.get("stock") or [])
        for k, (x, y) in enumerate(sources):
            f = float(np.clip(stock[k] / top, 0.0, 1.0)) if k < len(stock) else 1.0
            col = tuple(int(round(e + f * (u - e))) for e, u in zip(empty, full))
            (x0, y0), (x1, y1) = P(x - src_r, y + src_r), P(x + src_r, y - src_r)
            d.ellipse([x0, y0, x1, y1], fill=col, outline=(40, 110, 40))
            cx, cy = P(x, y)
            d.ellipse([cx - 2, cy - 2, cx + 2, cy + 2], fill=(30, 70, 30))
        for x, y, yaw in obstacles:
            cs, sn = np.cos(yaw), np.sin(yaw)
            corners = [P(x + cs * u - sn * v, y + sn * u + cs * v)
                       for u, v in ((-obs_half, -obs_half), (obs_half, -obs_half),
                                    (obs_half, obs_half), (-obs_half, obs_half))]
            d.polygon(corners, fill=(140, 110, 80), outline=(80, 60, 40))
        robots = r.get("robots") or []
        for rob in robots:                                   # [id, x, y, yaw]
            rid, x, y = rob[0], float(rob[1]), float(rob[2])
            cx, cy = P(x, y)
            d.ellipse([cx - rob_r, cy - rob_r, cx + rob_r, cy + rob_r],
                      fill=_rgb(fams.colour(rid)), outline=(0, 0, 0))
            if len(rob) > 3:
                yaw, reach = float(rob[3]), 1.8 * rob_r / scale
                tx, ty = P(x + np.cos(yaw) * reach, y + np.sin(yaw) * reach)
                d.line([cx, cy, tx, ty], fill=(0, 0, 0), width=1)
        t = f"t = {float(r['sim_s']):.0f} s" if "sim_s" in r else f"tick {r.get('tick', 0)}"
        d.text((4, 2), f"seed {seed}  {t}  {len(robots)} robots", fill=(0, 0, 0))
        images.append(np.asarray(img, dtype=np.uint8))
    from envs.task_world import save_gif

    return save_gif(images, path, fps=8.0)
