"""Experiment kind ``pose``: the EvoPose static benchmark and the tracking comparison.

**Static part.** For every model in ``task.models`` and every cell of the grid
``noise_px x missing_rate x false_positive_rate``, ``task.trials`` random poses (uniform
rotation, depth ``distance`` model sizes, centre in the middle of the image) are imaged by a
pinhole camera and solved by each method of ``methods`` on the same image (see
:mod:`agents.skills.pose_peers`): ``evopose`` (the default: the robust fitness),
``evopose_eq11`` (equation 11 only), ``evopose_alternate`` (restarts alternating between the
two, ranked by the robust fitness), ``cma`` (CMA-ES with IPOP restarts on equation 11,
same box and budget), ``solvepnp_known_correspondences`` (OpenCV, the lower bound).
A solve succeeds when the rotation error (modulo the model's symmetries) is below 5 degrees
and the translation error below 5 % of the true distance.

**Tracking part.** A ``tracking.model`` moves for ``tracking.frames`` frames with constant
linear and angular velocity; each frame's image has the same kinds of defects. Methods:
``evopose`` (population carried over + the Table 1 techniques with the Kalman prediction),
``evopose_carry_over`` (population carried over, techniques off), ``evopose_no_tracking``
(a fresh search each frame) and ``only_<technique>`` (one Table 1 technique alone), all with ``tracking.frame_budget`` evaluations a frame (the
first frame, and a re-acquisition after a lost frame, get the static ``budget``). A frame is
lost when the result is flagged low-confidence or fails the success test.

Summary: ``static`` and ``tracking`` map method -> ``success_rate``, ``median_rot_err_deg``,
``median_trans_err_rel``, ``evaluations`` and ``generations`` (mean per solve / per frame;
CMA-ES iterations for ``cma``, 0 for solvePnP), ``wall_s`` (mean per
solve / frame); tracking adds ``frames_lost`` and ``reacquired``; ``tracking_gap`` gives the
success-rate difference and median-error ratio of ``evopose`` against ``evopose_no_tracking``
and ``evopose_carry_over``. The contract's flat view repeats each static method's figures at
the top level (``evopose``, ``cma``, ``solvepnp_known_correspondences``, ...) and the
tracking baseline as ``evopose_no_tracking``. Methods whose peer package is missing are
reported under ``skipped`` with the reason.
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field, field_validator, model_validator
from scipy.spatial.transform import Rotation

from agents.skills.evopose import EvoPoseConfig, PoseTracker, estimate_pose
from agents.skills.evopose_problem import MIN_IMAGE_POINTS, make_intrinsics, rotation_matrices
from agents.skills.evopose_scenes import (
    make_model,
    random_pose,
    rotation_error_deg,
    symmetry_rotations,
    synthesize_image,
)
from agents.skills.pose_peers import MissingPeer, solve_cma, solve_pnp_known
from evolution.tracking import Techniques
from experiments.plotting import by_seed, colour, figure, pose_error_bands, save, seed_bars
from experiments.registry import ExperimentConfig, Kind, StrictModel, register
from experiments.runlog import timer
from experiments.schema_types import CameraConfig

STATIC_METHODS = ("evopose", "evopose_eq11", "evopose_alternate", "cma", "solvepnp_known_correspondences")
TRACK_METHODS = ("evopose", "evopose_carry_over", "evopose_no_tracking")
ModelName = Literal["cube", "satellite", "bar"]


class StaticTask(StrictModel):
    models: list[ModelName] = Field(default_factory=lambda: ["cube", "satellite", "bar"],
                                    description="synthetic models")
    noise_px: list[float] = Field(default_factory=lambda: [0.0, 1.0], description="pixel noise std grid")
    missing_rate: list[float] = Field(default_factory=lambda: [0.0, 0.2],
                                      description="probability a visible corner is lost, grid")
    false_positive_rate: list[float] = Field(default_factory=lambda: [0.0, 0.5],
                                             description="false positives per visible corner, grid")
    trials: int = Field(1, ge=1, le=1000, description="random poses per grid cell and model")
    distance: list[float] = Field(default_factory=lambda: [3.0, 8.0],
                                  description="depth range [near, far] in model sizes")

    @field_validator("noise_px", "false_positive_rate")
    @classmethod
    def _non_negative(cls, v):
        if not v or any(x < 0 for x in v):
            raise ValueError(f"must be a non-empty list of values >= 0, got {v}")
        return v

    @field_validator("missing_rate")
    @classmethod
    def _rates(cls, v):
        if not v or any(not 0 <= x < 1 for x in v):
            raise ValueError(f"must be a non-empty list of values in [0, 1), got {v}")
        return v

    @field_validator("distance")
    @classmethod
    def _range(cls, v):
        if len(v) != 2 or not 0 < v[0] < v[1]:
            raise ValueError(f"distance must be [near, far] with 0 < near < far, got {v}")
        return v


class TrackingTask(StrictModel):
    enabled: bool = Field(True, description="run the tracking comparison")
    model: ModelName = "satellite"
    frames: int = Field(20, ge=2, le=10_000, description="frames per sequence")
    frame_budget: int = Field(1000, ge=100, description="fitness evaluations per frame")
    distance: float = Field(4.0, gt=0, description="initial depth in model sizes")
    speed: float = Field(0.06, ge=0, description="translation per frame, in model sizes")
    spin_deg: float = Field(12.0, ge=0, description="rotation per frame, degrees")
    noise_px: float = Field(0.5, ge=0)
    missing_rate: float = Field(0.1, ge=0, lt=1)
    false_positive_rate: float = Field(0.2, ge=0)
    methods: list[Literal["evopose", "evopose_carry_over", "evopose_no_tracking",
                          "only_new_random_gene", "only_biased_perturbation",
                          "only_single_parent_crossover", "only_refining_function",
                          "only_gifted_individuals"]] = Field(
        default_factory=lambda: list(TRACK_METHODS),
        description="evopose (all five techniques), carry-over without them, restart each frame, "
                    "or one technique alone (only_<technique>)")


class PoseConfig(ExperimentConfig):
    kind: Literal["pose"] = "pose"
    budget: int = Field(10000, ge=200, le=10_000_000, description="fitness evaluations per static solve")
    pop_size: int = Field(50, ge=4, le=100_000, description="EvoPose population")
    methods: list[Literal["evopose", "evopose_eq11", "evopose_alternate", "cma",
                          "solvepnp_known_correspondences"]] = Field(
        default_factory=lambda: list(STATIC_METHODS), description="static methods side by side")
    camera: CameraConfig = Field(default_factory=CameraConfig)
    static: StaticTask = Field(default_factory=StaticTask)
    tracking: TrackingTask = Field(default_factory=TrackingTask)

    @model_validator(mode="after")
    def _budget_vs_pop(self):
        if self.budget < 2 * self.pop_size + 1:
            raise ValueError(f"budget ({self.budget}) must be >= 2 * pop_size + 1 "
                             f"({2 * self.pop_size + 1})")
        if self.tracking.frame_budget < 2 * self.pop_size:
            raise ValueError(f"tracking.frame_budget ({self.tracking.frame_budget}) must be >= "
                             f"2 * pop_size ({2 * self.pop_size})")
        return self


def run(cfg: PoseConfig, seed: int, log) -> dict:
    rng = np.random.default_rng(seed)
    K = make_intrinsics(cfg.camera.focal_px, cfg.camera.width / 2.0, cfg.camera.height / 2.0)
    size = (cfg.camera.width, cfg.camera.height)
    w0 = timer()
    static, skipped = _static(cfg, rng, log, K, size)
    summary: dict = {"static": static}
    if cfg.tracking.enabled:
        track = _tracking(cfg, rng, log, K, size)
        summary["tracking"] = track
        summary["tracking_gap"] = _gap(track)
    # The contract's flat view, as in the satellite summary: each method's figures at the top
    # level — static solves, and the restart-every-frame tracking baseline.
    summary.update(static)
    if cfg.tracking.enabled and "evopose_no_tracking" in summary["tracking"]:
        summary["evopose_no_tracking"] = summary["tracking"]["evopose_no_tracking"]
    if skipped:
        summary["skipped"] = skipped
    summary["wall_s_total"] = timer() - w0
    return summary


def _static(cfg: PoseConfig, rng, log, K, size) -> tuple[dict, dict]:
    """The static grid: one record per solve; each method's figures, and the skipped peers."""
    ecfg = EvoPoseConfig(pop_size=cfg.pop_size, budget=cfg.budget)
    ecfg_eq11 = EvoPoseConfig(pop_size=cfg.pop_size, budget=cfg.budget, robust=False)
    ecfg_alt = EvoPoseConfig(pop_size=cfg.pop_size, budget=cfg.budget, alternate=True)
    st = cfg.static
    rows: dict[str, list[dict]] = {m: [] for m in cfg.methods}
    skipped: dict[str, str] = {}
    cells = list(itertools.product(st.models, st.noise_px, st.missing_rate, st.false_positive_rate,
                                   range(st.trials)))
    with log.progress(len(cells), "pose static") as bar:
        for case, (mname, noise, miss, fpr, trial) in enumerate(cells):
            model = make_model(mname)
            syms = symmetry_rotations(model.points)
            R, t = random_pose(rng, K, (st.distance[0] * model.size, st.distance[1] * model.size), size)
            sc = synthesize_image(model, R, t, K, rng, noise_px=noise, missing_rate=miss,
                                  false_positive_rate=fpr, image_size=size)
            solve_seed = int(rng.integers(2**31 - 1))
            for method in cfg.methods:
                if method in skipped:
                    continue
                w0 = timer()
                if len(sc.image_points) < MIN_IMAGE_POINTS:
                    res = None
                elif method == "evopose":
                    res = estimate_pose(model.points, sc.image_points, K, seed=solve_seed, config=ecfg)
                elif method == "evopose_eq11":
                    res = estimate_pose(model.points, sc.image_points, K, seed=solve_seed, config=ecfg_eq11)
                elif method == "evopose_alternate":
                    res = estimate_pose(model.points, sc.image_points, K, seed=solve_seed, config=ecfg_alt)
                else:  # the peers, skipped for good when their package is missing
                    try:
                        res = (solve_cma(model.points, sc.image_points, K, seed=solve_seed,
                                         budget=cfg.budget, config=ecfg_eq11) if method == "cma"
                               else solve_pnp_known(model.points, sc.image_points, sc.labels, K))
                    except MissingPeer as exc:
                        skipped[method] = str(exc)
                        continue
                wall = timer() - w0
                if res is None:
                    re, te, ok, ev, conf, gens = 180.0, 1.0, False, 0, 0.0, 0
                else:
                    (re, te, ok), ev, conf = _errors(res, R, t, syms), res.evaluations, res.confidence
                    gens = res.generations
                rec = {"part": "static", "case": case, "model": mname, "noise_px": noise,
                       "missing_rate": miss, "false_positive_rate": fpr, "trial": trial,
                       "method": method, "n_image": len(sc.image_points),
                       "n_false": int(np.sum(sc.labels < 0)), "rot_err_deg": re,
                       "trans_err_rel": te, "success": ok, "evaluations": ev,
                       "generations": gens, "confidence": conf, "wall_s": wall}
                log.record(rec)
                rows[method].append(rec)
            bar.update(1)
    return {m: _summarise(r) for m, r in rows.items() if m not in skipped}, skipped


def _tracking(cfg: PoseConfig, rng, log, K, size) -> dict:
    """The tracking comparison on one sequence: one record per method and frame; each
    method's figures (the first frame, a full solve for all, left out)."""
    tc = cfg.tracking
    model = make_model(tc.model)
    syms = symmetry_rotations(model.points)
    frames = []
    for R, t in _trajectory(tc, rng, K, size, model):
        sc = synthesize_image(model, R, t, K, rng, noise_px=tc.noise_px, missing_rate=tc.missing_rate,
                              false_positive_rate=tc.false_positive_rate, image_size=size)
        frames.append((R, t, sc.image_points))
    track_seed = int(rng.integers(2**31 - 1))
    ecfg = EvoPoseConfig(pop_size=cfg.pop_size, budget=cfg.budget, frame_budget=tc.frame_budget)
    out = {}
    with log.progress(len(tc.methods) * len(frames), "pose tracking") as bar:
        for method in tc.methods:
            if method.startswith("only_"):
                tech = Techniques.only(method[len("only_"):])
            else:
                tech = Techniques() if method == "evopose" else Techniques.none()
            tr = PoseTracker(model.points, K, seed=track_seed, config=ecfg, techniques=tech,
                             restart_each_frame=method == "evopose_no_tracking")
            rows, lost, reacq = [], 0, 0
            for k, (R, t, img) in enumerate(frames):
                w0 = timer()
                if len(img) < MIN_IMAGE_POINTS:
                    res = None
                else:
                    res = tr.update(img)
                wall = timer() - w0
                if res is None:
                    re, te, ok, ev, conf, flags = 180.0, 1.0, False, 0, 0.0, ("too_few_points",)
                else:
                    (re, te, ok), ev, conf, flags = _errors(res, R, t, syms), res.evaluations, res.confidence, res.flags
                is_lost = (not ok) or "low_confidence" in flags
                lost += is_lost
                reacq += "reacquired" in flags
                rec = {"part": "tracking", "method": method, "frame": k, "rot_err_deg": re,
                       "trans_err_rel": te, "success": ok, "lost": is_lost,
                       "reacquired": "reacquired" in flags, "evaluations": ev,
                       "generations": 0 if res is None else res.generations, "confidence": conf,
                       "wall_s": wall}
                log.record(rec)
                if k:  # the first frame is the same full solve for every method
                    rows.append(rec)
                bar.update(1)
            s = _summarise(rows)
            s.update(frames_lost=lost, reacquired=reacq)
            out[method] = s
    return out


def _trajectory(tc: TrackingTask, rng, K, size, model):
    """The sequence's true poses ``(R, t)``: constant linear and angular velocity."""
    R0, t0 = random_pose(rng, K, (tc.distance * model.size, tc.distance * model.size * 1.0001), size,
                         margin=0.4)
    axis = rng.standard_normal(3)
    axis /= np.linalg.norm(axis)
    v = rng.standard_normal(3)
    v *= tc.speed * model.size / np.linalg.norm(v)
    w = np.radians(tc.spin_deg)
    for k in range(tc.frames):
        R = Rotation.from_rotvec(axis * w * k).as_matrix() @ R0
        yield R, t0 + v * k


def _gap(track: dict) -> dict:
    """``evopose`` against the restart-each-frame and carry-over baselines."""
    gap = {}
    if "evopose" not in track:
        return gap
    a = track["evopose"]
    for other in ("evopose_no_tracking", "evopose_carry_over"):
        if other in track and track[other]:
            b = track[other]
            gap[f"vs_{other}"] = {
                "success_rate_gain": a["success_rate"] - b["success_rate"],
                "median_rot_err_ratio": (a["median_rot_err_deg"] / b["median_rot_err_deg"]
                                         if b["median_rot_err_deg"] > 0 else None),
                "frames_lost_saved": b["frames_lost"] - a["frames_lost"]}
    return gap


def _errors(res, R, t, syms) -> tuple[float, float, bool]:
    re = rotation_error_deg(res.rotation, R, syms)
    te = float(np.linalg.norm(res.translation - t) / np.linalg.norm(t))
    return re, te, bool(re < 5.0 and te < 0.05)


def _summarise(rows: list[dict]) -> dict:
    if not rows:
        return {}
    rot = [r["rot_err_deg"] for r in rows]
    tr = [r["trans_err_rel"] for r in rows]
    return {"success_rate": float(np.mean([r["success"] for r in rows])),
            "median_rot_err_deg": float(np.median(rot)),
            "median_trans_err_rel": float(np.median(tr)),
            "evaluations": float(np.mean([r["evaluations"] for r in rows])),
            "generations": float(np.mean([r.get("generations", 0) for r in rows])),
            "wall_s": float(np.mean([r["wall_s"] for r in rows])),
            "n": len(rows)}


def plot(runs, out_dir: Path) -> list[Path]:
    """Per run: static success rate per method and model (each seed's rate: mean bar, 95 % error
    bar, seed dots); tracking rotation error per frame per method (geometric mean over seeds
    with a 95 % band on log10 values)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for run_ in runs:
        recs = [r for r in run_.records if r.get("part") == "static"]
        if recs:
            methods = sorted({r["method"] for r in recs})
            models = sorted({r["model"] for r in recs})
            per = by_seed(recs)
            fig, ax = figure(figsize=(7, 4))
            wdt = 0.8 / max(1, len(methods))
            for i, m in enumerate(methods):
                rates = [[float(np.mean(ok)) for ok in
                          ([r["success"] for r in rs if r["method"] == m and r["model"] == mo]
                           for rs in per.values()) if ok] for mo in models]
                seed_bars(ax, np.arange(len(models)) + i * wdt, rates, wdt, m, colour(i))
            ax.set_xticks(np.arange(len(models)) + 0.4 - wdt / 2)
            ax.set_xticklabels(models)
            ax.set_ylabel("success rate")
            ax.set_ylim(0, 1.05)
            ax.legend(fontsize=7)
            ax.set_title(f"static pose: {run_.label}")
            paths.append(save(fig, out_dir / f"{run_.label}_static_success.png", dpi=100))
        trecs = [r for r in run_.records if r.get("part") == "tracking"]
        if trecs:
            fig, ax = figure(figsize=(7, 4))
            pose_error_bands(ax, trecs, "frame", "rot_err_deg", floor=1e-3, threshold=5.0,
                             ylabel="rotation error, deg")
            ax.set(xlabel="frame", title=f"tracking: {run_.label}")
            ax.legend(fontsize=7)
            paths.append(save(fig, out_dir / f"{run_.label}_tracking_error.png", dpi=100))
    return paths


KIND = register(Kind(name="pose", schema=PoseConfig, run=run, plot=plot,
                     description="EvoPose static benchmark (vs CMA-ES, solvePnP) and tracking vs restart"))
