"""Experiment kind ``bargain1d``: Rubinstein's two-player bargain over one divisible good.

The quick-start experiment. ``mode = "equilibrium"`` plays subgame-perfect strategies,
``"concession"`` the shrinking-demand rule (see :mod:`negotiation.bargain1d`). The summary
carries ``agreed``, ``rounds``, ``shares`` (first and second mover), ``utilities``
(discounted) and ``spe_shares`` (the theoretical subgame-perfect partition for the same
factors and deadline). The kind is deterministic: the seed does not change the outcome.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator

from experiments.plotting import by_seed, colour, figure, per_seed_summaries, save, seed_band, seed_bars
from experiments.registry import ExperimentConfig, Kind, register
from negotiation.bargain1d import concession_bargain, equilibrium_bargain, equilibrium_shares


class Bargain1DConfig(ExperimentConfig):
    kind: Literal["bargain1d"] = "bargain1d"
    mode: Literal["equilibrium", "concession"] = Field(
        "concession", description="subgame-perfect play or the shrinking-demand rule")
    deltas: list[float] = Field(
        default_factory=lambda: [0.9, 0.8],
        description="discount factors [first mover, second mover], each in (0, 1)")
    horizon: int = Field(0, ge=0, le=100_000,
                         description="deadline in rounds; 0 = no deadline")

    @field_validator("deltas")
    @classmethod
    def _two_factors(cls, v: list[float]) -> list[float]:
        if len(v) != 2:
            raise ValueError(f"deltas must hold exactly 2 factors [first, second], got {len(v)}")
        for i, d in enumerate(v):
            if not 0.0 < d < 1.0:
                raise ValueError(f"deltas[{i}] must be in (0, 1), got {d}")
        return v


def run(cfg: Bargain1DConfig, seed: int, log) -> dict:
    d1, d2 = cfg.deltas
    play = equilibrium_bargain if cfg.mode == "equilibrium" else concession_bargain
    out = play(d1, d2, cfg.horizon)
    for step in out.history:
        log.record(step)
    return {
        "agreed": out.agreed,
        "rounds": out.rounds,
        "shares": list(out.shares),
        "utilities": list(out.utilities),
        "spe_shares": list(equilibrium_shares(d1, d2, cfg.horizon)),
    }


def plot(runs, out_dir: Path) -> list[Path]:
    """Each mover's demand over the rounds (mean over seeds with a 95 % band), and final shares
    against the SPE shares (mean bar, 95 % error bar, seed dots); runs overlaid, one colour each."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    fig, (ax1, ax2) = figure(1, 2, figsize=(10, 4))
    width = 0.8 / max(len(runs), 1)
    for i, run_ in enumerate(runs):
        c = colour(i)
        seeds = by_seed(run_.records)
        for mover, (marker, ls) in ((0, ("o", "-")), (1, ("s", "--"))):
            xs, ys = [], []
            for recs in seeds.values():
                pts = [(r["round"], r["demand"]) for r in recs if r["proposer"] == mover]
                if pts:
                    xs.append([p[0] for p in pts])
                    ys.append([p[1] for p in pts])
            if ys:
                seed_band(ax1, xs, ys, f"{run_.label}: mover {mover + 1}", c, marker=marker, ls=ls,
                          ragged="truncate")
        per = [f for f in per_seed_summaries(run_.summary).values() if "shares" in f]
        if per:
            xs = [j + i * width for j in range(2)]
            seed_bars(ax2, xs, [[f["shares"][j] for f in per] for j in range(2)], width,
                      f"{run_.label}: agreed", c)
            ax2.scatter(xs, per[0]["spe_shares"], color="k", marker="_", s=400, zorder=3,
                        label="subgame-perfect" if i == 0 else None)
    ax1.set_xlabel("round")
    ax1.set_ylabel("demanded share of the good")
    ax1.set_title("demands over the rounds")
    ax1.legend(fontsize=7)
    ax2.set_xticks([0.4 - width / 2 + 0.0, 1.4 - width / 2])
    ax2.set_xticklabels(["first mover", "second mover"])
    ax2.set_ylabel("share")
    ax2.set_title("final shares")
    ax2.legend(fontsize=7)
    return [save(fig, out_dir / "bargain1d.png", dpi=100)]


KIND = register(Kind(
    name="bargain1d",
    schema=Bargain1DConfig,
    run=run,
    plot=plot,
    description="Rubinstein's 1-D alternating-offers bargain (equilibrium or shrinking demand)",
))
