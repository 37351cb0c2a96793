"""The ``satellite`` kind's figures: pose error over time per method and the approach
trajectory."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from experiments.plotting import first_seed, pose_error_bands, pyplot, save

__all__ = ["plot"]


def plot(runs, out_dir: Path) -> list[Path]:
    """Per run: pose error over time per method (geometric mean over seeds with a 95 % band on
    log10 values; phases marked from the first seed's first method) and the 3-D approach
    trajectory of the first seed (a one-seed picture)."""
    plt = pyplot()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for run_ in runs:
        recs = run_.records
        methods = sorted({r["method"] for r in recs})
        if not methods:
            continue
        seed0 = first_seed(run_)
        fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        pose_error_bands(axes[0], recs, "t", "rot_err_deg", floor=1e-3, threshold=5,
                         ylabel="rotation error, deg", lw=0.8)
        pose_error_bands(axes[1], recs, "t", "trans_err_rel", floor=1e-5, threshold=0.05,
                         ylabel="translation error / range", labels=False, lw=0.8)
        first = [r for r in recs if r["method"] == methods[0] and r["seed"] == seed0]
        for i in range(1, len(first)):
            if first[i]["phase"] != first[i - 1]["phase"]:
                for ax in axes:
                    ax.axvline(first[i]["t"], color="grey", lw=0.5, ls=":")
                axes[0].text(first[i]["t"], 90, first[i]["phase"], fontsize=6, rotation=90, va="top")
        axes[1].set_xlabel(f"time, s (phases: seed {seed0}, {methods[0]})")
        axes[0].legend(fontsize=7)
        axes[0].set_title(f"satellite relative navigation: {run_.label}")
        paths.append(save(fig, out_dir / f"{run_.label}_pose_error.png", dpi=100))

        fig = plt.figure(figsize=(7, 6))
        ax = fig.add_subplot(projection="3d")
        mine = [r for r in recs if r["seed"] == seed0]
        for mth in methods:
            rr = [r for r in mine if r["method"] == mth]
            if rr:
                ax.plot([r["y"] for r in rr], [r["x"] for r in rr], [r["z"] for r in rr], lw=1,
                        label=f"{mth} (true)")
        ax.scatter([0], [0], [0], color="k", marker="*", s=80, label="target")
        xyz = np.array([[r["y"], r["x"], r["z"]] for r in mine] + [[0.0, 0.0, 0.0]])
        span = np.maximum(xyz.max(axis=0) - xyz.min(axis=0), 1.0)
        span = np.maximum(span, 0.25 * span.max())  # keep a flat orbit-plane path readable
        ax.set_box_aspect(tuple(span / span.max()))  # equal metres in the orbit plane
        ax.set(xlabel="V-bar y, m", ylabel="R-bar x, m", zlabel="orbit normal z, m",
               title=f"approach trajectory (LVLH), seed {seed0}")
        ax.legend(fontsize=6)
        paths.append(save(fig, out_dir / f"{run_.label}_trajectory.png", dpi=100))
    return paths
