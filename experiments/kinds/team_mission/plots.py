"""``team_mission`` figures: who took what and why, the map with trajectories, the timeline per
robot, completion per method."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from experiments.plotting import colour, per_seed_summaries, pyplot, save, seed_bars, trajectories

LABEL_COLOURS = {"travel": "0.75", "work": "tab:green", "skill": "tab:purple", "wait": "tab:orange",
                 "idle": "white"}
KIND_MARKERS = {"survey": ("s", "tab:green"), "inspect": ("*", "tab:purple"), "pick": ("^", "tab:orange"),
                "carry": ("D", "tab:blue")}


def _first_seed(run_):
    seeds = run_.config.get("seeds", [0])
    seed0 = seeds[0] if isinstance(seeds, list) and seeds else 0
    summ = run_.summary or {}
    if "per_seed" in summ:
        summ = summ["per_seed"].get(str(seed0), summ["per_seed"].get(seed0, summ))
    return seed0, summ


def _assignment(plt, summ, out_dir: Path, seed0=0) -> Path | None:
    asg = summ.get("assignment", {})
    robots = list(asg)
    cells, jobs_order = {}, []
    for r, parts in asg.items():
        for p in parts:
            jobs_order.append(p["job"])
            cells[p["job"]] = {r: {"price_s": p["price_s"]}, **p["alternatives"], "_owner": r}
    if not robots or not jobs_order:
        return None
    fig, ax = plt.subplots(figsize=(1.1 * len(jobs_order) + 2.5, 0.8 * len(robots) + 2.2))
    M = np.full((len(robots), len(jobs_order)), np.nan)
    for jx, j in enumerate(jobs_order):
        for rx, r in enumerate(robots):
            c = cells[j].get(r, {})
            if c.get("price_s") is not None:
                M[rx, jx] = c["price_s"]
    im = ax.imshow(np.log10(np.maximum(M, 1e-3)), cmap="viridis_r", aspect="auto")
    mid = np.nanmean(np.log10(np.maximum(M, 1e-3)))
    for jx, j in enumerate(jobs_order):
        for rx, r in enumerate(robots):
            c = cells[j].get(r, {})
            if "refused" in c:
                ax.text(jx, rx, "✗\n" + c["refused"].replace("cannot cross ", "").replace("lacks ", "no "),
                        ha="center", va="center", fontsize=6, color="tab:red")
            elif np.isfinite(M[rx, jx]):
                ax.text(jx, rx, f"{M[rx, jx]:.0f} s", ha="center", va="center", fontsize=7,
                        color="white" if np.log10(max(M[rx, jx], 1e-3)) > mid else "black")
            if cells[j]["_owner"] == r:
                ax.add_patch(plt.Rectangle((jx - 0.5, rx - 0.5), 1, 1, fill=False, lw=2.5, ec="tab:red"))
    ax.set_xticks(range(len(jobs_order)), jobs_order, rotation=35, ha="right", fontsize=8)
    ax.set_yticks(range(len(robots)), robots)
    fig.colorbar(im, ax=ax, label="log10 expected time of the job alone (s)")
    ax.set_title(f"negotiation (seed {seed0}): who took what (red box) and why — each robot's price of each job from\n"
                 "speed, rough-terrain speed, footprint, payload and measured skill figures", fontsize=9)
    return save(fig, out_dir / "assignment.png", dpi=110)


def _map(plt, recs, out_dir: Path, seed0) -> Path | None:
    from matplotlib.patches import Polygon as MplPolygon, Rectangle

    maps = [r for r in recs if r.get("type") == "map"]
    methods = list(dict.fromkeys(r["method"] for r in recs if r.get("type") == "sample"))
    if not maps or not methods:
        return None
    mp = maps[0]
    names = list(dict.fromkeys(n for r in recs if r.get("type") == "sample" for n in r["pos"]))
    cols = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    colour = {n: cols[i % len(cols)] for i, n in enumerate(names)}
    fig, axes = plt.subplots(1, len(methods), figsize=(4.6 * len(methods), 3.9), squeeze=False)
    for ax, m in zip(axes[0], methods):
        ax.add_patch(Rectangle((0, 0), mp["width"], mp["height"], fill=False, lw=1))
        for o in mp.get("rough", []):
            ax.add_patch(MplPolygon(o, facecolor="peru", alpha=0.3, hatch="..", edgecolor="saddlebrown",
                                    label="rough terrain" if ax is axes[0][0] else None))
        for o in mp["obstacles"]:
            ax.add_patch(MplPolygon(o, color="0.45"))
        for j in mp["jobs"]:
            if j["region"]:
                ax.add_patch(MplPolygon(j["region"], fill=False, ls="--", ec="tab:green", lw=0.8))
            mk, c = KIND_MARKERS[j["kind"]]
            ax.scatter([j["at"][0]], [j["at"][1]], marker=mk, s=60, color=c, edgecolor="k", zorder=5)
            ax.annotate(j["name"], j["at"], xytext=(3, 3), textcoords="offset points", fontsize=6)
            if j["to"]:
                ax.annotate("", j["to"], xytext=j["at"], arrowprops=dict(arrowstyle="->", color="tab:blue", lw=0.7))
        samples = [r for r in recs if r.get("type") == "sample" and r["method"] == m]
        trajectories(ax, samples, names, colour)
        ax.set_xlim(0, mp["width"])
        ax.set_ylim(0, mp["height"])
        ax.set_aspect("equal")
        ax.set_title(m.replace("_", " "), fontsize=9)
    axes[0][0].legend(fontsize=6, loc="upper right")
    fig.suptitle(f"team mission in the task world (seed {seed0}): job sites (square survey, star inspect, "
                 "triangle pick, diamond carry), trajectories", fontsize=9)
    return save(fig, out_dir / "map.png", dpi=90)


def _timeline(plt, recs, summ, out_dir: Path, seed0) -> Path | None:
    tls = [r for r in recs if r.get("type") == "timeline"]
    if not tls:
        return None
    names = list(tls[0]["robots"])
    fig, axes = plt.subplots(len(tls), 1, figsize=(10, 0.9 + 0.5 * len(names) * len(tls) + 0.4 * len(tls)),
                             sharex=True, squeeze=False)
    comp = summ.get("completion_s", {}) if isinstance(summ.get("completion_s"), dict) else {}
    for ax, tl in zip(axes[:, 0], tls):
        m = tl["method"]
        for y, n in enumerate(names):
            for lab, job, a, b in tl["robots"][n]:
                if lab == "idle" or b <= a:
                    continue
                ax.barh(y, b - a, left=a, height=0.55, color=LABEL_COLOURS[lab], ec="k" if lab != "travel" else None,
                        lw=0.3)
        fails = [r for r in recs if r.get("type") == "job" and r.get("method") == m and not r["ok"]]
        for k, r in enumerate(fails):
            y = names.index(r["robot"])
            ax.plot(r["end_s"], y, marker="x", color="tab:red", ms=6, mew=1.5)
            ax.annotate(f"{r['job']}: {r['reason'][:40]}", (r["end_s"], y), xytext=(3, 7 + 7 * (k % 2)),
                        textcoords="offset points", fontsize=5.5, color="tab:red")
        c = comp.get(m)
        if c:
            ax.axvline(c, color="k", ls="--", lw=1)
        ax.set_yticks(range(len(names)), names, fontsize=7)
        ax.set_title(f"{m.replace('_', ' ')}: done at " + (f"{c:.0f} s" if c else "— (incomplete)"), fontsize=8)
    axes[-1, 0].set_xlabel(f"mission time (s), seed {seed0}; red x = a job that failed or was skipped")
    fig.suptitle(f"timeline per robot (seed {seed0})", fontsize=9)
    handles = [plt.Rectangle((0, 0), 1, 1, color=v, ec="k") for k, v in LABEL_COLOURS.items() if k != "idle"]
    axes[0, 0].legend(handles, [k for k in LABEL_COLOURS if k != "idle"], fontsize=7, loc="lower right", ncols=4)
    return save(fig, out_dir / "timeline.png", dpi=110)


def _completion(plt, runs, out_dir: Path) -> Path | None:
    per_run = []
    for run_ in runs:
        rows: dict[str, list[float]] = {}
        for f in per_seed_summaries(run_.summary).values():
            comp = f.get("completion_s")
            for m, v in (comp.items() if isinstance(comp, dict) else []):
                if v is not None:
                    rows.setdefault(m, []).append(v)
        if rows:
            per_run.append((run_, rows))
    if not per_run:
        return None
    ms = list(dict.fromkeys(m for _, rows in per_run for m in rows))
    fig, ax = plt.subplots(figsize=(max(6.5, 1.2 * len(ms) * len(per_run)), 3.2))
    width = 0.8 / len(per_run)
    for k, (run_, rows) in enumerate(per_run):
        x = np.arange(len(ms)) + k * width - 0.4 + width / 2
        if len(per_run) == 1:
            c = ["tab:red" if m == "negotiation" else "0.6" for m in ms]
        else:
            c = colour(k)
        seed_bars(ax, x, [rows.get(m, []) for m in ms], width,
                  run_.label if len(per_run) > 1 else None, c)
    ax.set_xticks(range(len(ms)), [m.replace("_", " ") for m in ms], fontsize=8)
    ax.set_ylabel("mission completion (s)")
    ax.set_title("completion per method, executed in the task world "
                 "(bars: mean; error bars: 95 % CI; dots: seeds)", fontsize=9)
    if len(per_run) > 1:
        ax.legend(fontsize=7)
    return save(fig, out_dir / "completion.png", dpi=110)


def plot(runs, out_dir: Path) -> list[Path]:
    """assignment.png, map.png, timeline.png (one-seed pictures: the first seed of the first run,
    named in their titles) and completion.png (per method and run: mean over seeds, 95 % error
    bar, seed dots)."""
    plt = pyplot()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    run_ = runs[0]
    seed0, summ = _first_seed(run_)
    recs = [r for r in run_.records if r.get("seed", seed0) == seed0]
    paths = [_assignment(plt, summ, out_dir, seed0), _map(plt, recs, out_dir, seed0),
             _timeline(plt, recs, summ, out_dir, seed0), _completion(plt, runs, out_dir)]
    return [p for p in paths if p is not None]
