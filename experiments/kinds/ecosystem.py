"""Experiment kind ``ecosystem``: an online world of modular robots that live, learn, mate, die
and are recycled, hands-free (seed 000, part 3; :mod:`ecosystem`).

One seed runs :class:`ecosystem.Ecosystem` for ``ticks`` ticks (a tick is ``substeps`` physics
steps of 1/240 s). Records (``metrics.jsonl``):

- every ``record_every`` ticks, a periodic record: ``tick``, ``population``, ``births``,
  ``deaths``, ``miscarriages`` (cumulative counts since the start; ``births`` are children of
  matings, the initial robots are ``founders`` in the summary), ``matings``, ``faults``,
  ``repairs`` (completed; ``repairs_started`` counts detections), ``bank_modules`` (free modules in
  the organ bank), ``world_modules`` (modules in living robots), ``mean_energy``,
  ``max_energy`` (J), ``mean_speed`` (m/s), ``diversity`` (mean pairwise distance of body
  descriptors), ``source_stock`` (J), ``wall_s``;
- event records with ``event`` in ``birth`` (``id``, ``parents``, ``genome`` JSON), ``school``
  (what the newborn learned: each stage's fitness before/after), ``mating`` (``ids``,
  ``outcome``: birth, miscarriage, no_modules or capacity), ``miscarriage`` (``parents``,
  ``reason``), ``death`` (``id``, ``cause``: energy or age), ``fault`` (``id``, ``kind``:
  lock or detach), ``repair`` (``id``, ``fault``, ``speed_before``, ``speed_after_fault``,
  ``speed_after_repair`` in m/s), ``extinction``.

Summary: ``ticks``, ``births``, ``deaths``, ``miscarriages``, ``final_population``,
``repairs`` (completed repairs), ``faults``, ``matings``, ``max_population``, ``extinct``,
``school_gain`` (mean over school stages of fitness after minus before, m/s),
``repair_recovery`` (mean speed after repair minus after fault, m/s, over repairs of injected
faults), ``wall_s``.

Resume: every ``checkpoint_every`` ticks the world is rebuilt from its own snapshot
(:meth:`ecosystem.Ecosystem.canonicalize`) and the snapshot is saved with
``log.save_checkpoint``; a resumed seed rebuilds the same world from the same numbers, so it
continues exactly like an uninterrupted run (the rebuild happens in every run, checkpointed or
not, which is why it is part of the trajectory).

Tuning of the bundled worlds (seed 0, 3000 ticks = 100 simulated s, 20 to 40 CPU s on the
2-core VM). The defaults were found by trying: with a 4 m arena, 3 sources and a 1 m mating
range the first cohort died of age before it met (extinction by tick 1500); mixed initial ages,
4 wide (0.8 m) sources regrowing at 2.5 J/s, a 20 J mating threshold and a 1.5 m mating range
keep the population alive, bounded by the organ bank's 12 heads when energy is plentiful and by
starvation when it is not. Figures of the bundled configs:

- ``ecosystem.toml``: 11 births after the 8 initial robots, 14 deaths (9 of age, 5 of
  hunger), 10 miscarriages (7 self-collisions, 3 cannot move), 33 matings without modules in
  the bank; population between 2 and 12, 5 at the end; school (per stage, mean fitness before
  -> after, m/s): move 0.128 -> 0.177, reach a source -0.002 -> 0.095, reach a mate 0.093 ->
  0.113; 4 faults, 11 repairs: 2 of injected faults (world speed 0.044 m/s before, 0.016 after
  the fault, 0.042 after repair) and 9 false alarms (robots blocked by walls or each other).
- ``ecosystem_faults.toml``: 19 faults (10 locks, 9 detachments), 6 detected and re-learned
  (sandbox speed 0.154 -> 0.164 m/s; world speeds 0.015 before, 0.020 after the fault, 0.019
  after repair: at these speeds the world figures are dominated by collisions), 12 false
  alarms; 18 births, population 9 at the end.
- ``ecosystem_scarce.toml``: 7 births, 11 deaths of hunger; extinct at about tick 2400.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from ecosystem import Ecosystem, settings_from_dict
from experiments.plotting import colour, first_seed, pyplot, seed_band
from experiments.plotting import save as save_figure
from experiments.registry import ExperimentConfig, Kind, StrictModel, register
from experiments.runlog import timer


class ArenaCfg(StrictModel):
    size: float = Field(3.0, ge=1.0, le=20.0, description="side of the square arena, m")
    wall_height: float = Field(0.25, gt=0, le=2.0, description="wall height, m")
    obstacles: int = Field(2, ge=0, le=50, description="box obstacles")
    obstacle_size: float = Field(0.3, gt=0, le=2.0, description="side of an obstacle, m")
    rubble: int = Field(0, ge=0, le=400, description="rough terrain: flat static tiles")
    rubble_height: float = Field(0.02, gt=0, le=0.1, description="tallest rubble tile, m")
    friction: float = Field(1.0, gt=0, le=5.0, description="ground and module friction")


class SourcesCfg(StrictModel):
    count: int = Field(4, ge=0, le=50, description="energy sources (posts)")
    capacity: float = Field(80.0, gt=0, description="energy a source holds when full, J")
    regrow: float = Field(2.5, ge=0, description="regrowth of each source, J/s")
    feed_rate: float = Field(10.0, gt=0, description="what one robot eats at a source, J/s")
    radius: float = Field(0.8, gt=0, le=5.0, description="feeding range around a post, m")


class EnergyCfg(StrictModel):
    initial: float = Field(60.0, gt=0, description="energy of the initial robots, J")
    maximum: float = Field(100.0, gt=0, description="battery capacity, J")
    living_cost: float = Field(0.1, ge=0, description="cost of living per module, W")
    actuation_cost: float = Field(1.0, ge=0, description="J per J of mechanical work")


class MatingCfg(StrictModel):
    range: float = Field(1.5, gt=0, le=10.0, description="heads closer than this meet, m")
    min_energy: float = Field(20.0, ge=0, description="energy needed to be willing, J")
    min_age: float = Field(4.0, ge=0, description="age needed to be willing, s")
    cooldown: float = Field(5.0, ge=0, description="time between two matings of a robot, s")
    choosiness: float = Field(0.3, ge=0, le=10.0, description="a partner is accepted when its "
                              "speed is at least this times the chooser's")
    energy_share: float = Field(0.35, ge=0, le=1, description="share of each parent's energy "
                                "given to the child")
    inheritance: Literal["lamarckian", "darwinian"] = Field(
        "lamarckian", description="child brains inherit learned parameters or only genotypes")
    mutation: bool = Field(True, description="mutate the child after crossover")


class ViabilityCfg(StrictModel):
    seconds: float = Field(1.5, gt=0, le=30.0, description="sandbox test length, s")
    min_speed: float = Field(0.01, ge=0, description="slower than this cannot move, m/s")
    penetration: float = Field(0.03, ge=0, le=0.1,
                               description="module overlap that counts as self-collision, m")


class SchoolCfg(StrictModel):
    stages: list[Literal["move", "source", "mate"]] = Field(
        default_factory=lambda: ["move", "source", "mate"], description="school stages in order")
    generations: int = Field(2, ge=0, le=100, description="ES generations per stage")
    offspring: int = Field(3, ge=1, le=64, description="ES children per generation")
    seconds: float = Field(1.2, gt=0, le=30.0, description="one school rollout, s")
    sigma: float = Field(0.08, gt=0, le=1.0, description="ES step, fraction of each range")
    target_distance: float = Field(0.8, gt=0, le=5.0,
                                   description="distance of the source or mate in school, m")


class FaultsCfg(StrictModel):
    rate: float = Field(0.01, ge=0, le=10.0, description="faults per healthy robot per s")
    p_lock: float = Field(0.5, ge=0, le=1, description="share of faults that lock a joint "
                          "(the rest detach a leaf module)")
    window: float = Field(3.0, gt=0, le=60.0, description="fault detection window, s")
    speed_ratio: float = Field(0.4, ge=0, le=1, description="slower than this share of the "
                               "expected speed is a fault")
    track_error: float = Field(0.25, gt=0, description="joint tracking error scale, rad")
    generations: int = Field(3, ge=1, le=100, description="re-learning ES generations")


class BankCfg(StrictModel):
    head: int = Field(12, ge=0, le=1000, description="heads in the initial provision")
    joint: int = Field(40, ge=0, le=10000, description="joint modules in the provision")
    brick: int = Field(16, ge=0, le=10000, description="bricks in the provision")


class EcosystemConfig(ExperimentConfig):
    kind: Literal["ecosystem"] = "ecosystem"
    ticks: int = Field(3000, ge=1, le=10_000_000, description="run length, ticks")
    record_every: int = Field(60, ge=1, le=1_000_000, description="ticks between records")
    checkpoint_every: int = Field(600, ge=1, le=1_000_000,
                                  description="ticks between checkpoints (world rebuilds)")
    initial_population: int = Field(8, ge=0, le=1000, description="robots at the start")
    max_modules: int = Field(6, ge=1, le=16, description="module limit of a body")
    max_depth: int = Field(3, ge=0, le=16, description="tree depth limit of a body")
    max_age: float = Field(60.0, gt=0, description="age at which a robot dies, s")
    substeps: int = Field(8, ge=1, le=240, description="physics steps of 1/240 s per tick")
    arena: ArenaCfg = Field(default_factory=ArenaCfg)
    sources: SourcesCfg = Field(default_factory=SourcesCfg)
    energy: EnergyCfg = Field(default_factory=EnergyCfg)
    mating: MatingCfg = Field(default_factory=MatingCfg)
    viability: ViabilityCfg = Field(default_factory=ViabilityCfg)
    school: SchoolCfg = Field(default_factory=SchoolCfg)
    faults: FaultsCfg = Field(default_factory=FaultsCfg)
    bank: BankCfg = Field(default_factory=BankCfg)

    @model_validator(mode="after")
    def _consistent(self) -> "EcosystemConfig":
        if self.initial_population > self.bank.head:
            raise ValueError(f"initial_population ({self.initial_population}) needs as many "
                             f"heads in the bank (bank.head = {self.bank.head})")
        if self.energy.initial > self.energy.maximum:
            raise ValueError(f"energy.initial ({self.energy.initial}) must be <= "
                             f"energy.maximum ({self.energy.maximum})")
        if len(set(self.school.stages)) != len(self.school.stages):
            raise ValueError(f"school.stages must be distinct, got {self.school.stages}")
        return self


def to_settings(cfg: EcosystemConfig):
    """The :class:`ecosystem.Settings` of a config."""
    d = cfg.model_dump()
    for k in ("kind", "description", "seeds", "ticks", "record_every", "checkpoint_every"):
        d.pop(k, None)
    d["school"]["stages"] = tuple(d["school"]["stages"])
    return settings_from_dict(d)


def run(cfg: EcosystemConfig, seed: int, log) -> dict:
    t0 = timer()
    settings = to_settings(cfg)
    state = log.load_checkpoint()
    eco = Ecosystem(settings, seed, state=state)
    try:
        if state is None:
            for ev in eco.drain_events():
                log.record(ev)
            log.record(eco.stats(), wall_s=timer() - t0)
        with log.progress(cfg.ticks - eco.tick_count, "ecosystem") as bar:
            while eco.tick_count < cfg.ticks:
                eco.tick()
                for ev in eco.drain_events():
                    log.record(ev)
                t = eco.tick_count
                if t % cfg.record_every == 0 or t == cfg.ticks:
                    log.record(eco.stats(), wall_s=timer() - t0)
                if t % cfg.checkpoint_every == 0 and t < cfg.ticks:
                    log.save_checkpoint(eco.canonicalize())
                bar.update(1)
        return _summary(eco, log, timer() - t0)
    finally:
        eco.close()


def _summary(eco: Ecosystem, log, wall: float) -> dict:
    c = eco.counts
    st = eco.stats()
    return {"ticks": eco.tick_count, "births": c["births"], "founders": c["founders"],
            "deaths": c["deaths"],
            "miscarriages": c["miscarriages"], "final_population": eco.population,
            "repairs": c["repairs_done"], "faults": c["faults"], "matings": c["matings"],
            "max_population": c["max_population"], "extinct": bool(eco.extinct),
            "school_gain": c["school_gain_sum"] / max(1, c["school_stages"]),
            "repair_recovery": c["recovery_sum"] / max(1, c["recovery_n"]),
            "bank_modules": st["bank_modules"], "world_modules": st["world_modules"],
            "wall_s": wall}


# -- plots ----------------------------------------------------------------------------------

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


KIND = register(Kind(name="ecosystem", schema=EcosystemConfig, run=run, plot=plot,
                     description="online ecosystem of modular robots: birth, school, mating, "
                     "death, organ bank, self-repair", resumable=True))
