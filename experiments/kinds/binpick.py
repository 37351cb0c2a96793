"""Experiment kind ``binpick``: the seed's bin-picking cell end to end (seed 001, Fig. 2).

Per seed: one :class:`envs.bin_pick.BinPickEnv` cell is calibrated eye-to-hand by
:func:`envs.calibrate_bin_pick` — the arm shows its palm marker at ``calibration.pairs +
calibration.test_pairs`` random poses over the bin, the HSV filter finds the marker in each RGB
image, its depth gives the camera point (eqs. 9-10, plus the marker radius along the ray) and
forward kinematics the robot point; P comes from the regularised pseudo-inverse (eqs. 15-18) on
the first ``pairs`` and is tested on the rest.
A :class:`agents.skills.link.ControllerServer` (the arm controller: IK and motion) is started on
127.0.0.1 and the vision host talks to it through a :class:`LinkClient` for every pick.

Then for every clutter level in ``task.clutter``, every shape in ``task.shapes`` and
``task.trials_per_shape`` trials, a bin with that many objects (one of them guaranteed to be of
the shape) is dropped, and the host runs **capture** (render + depth noise), **pre-processing**
(deproject, crop with P, voxel, outliers, normals), **matching** (PPF), **planning** (grasp
candidates, closed-form IK to choose a reachable one) and **motion** (the pick request over the
link; its time is the simulated arm time, the others are compute wall time).

Figures: ``pose_recall`` — the best pose's ADD-S to the nearest object of that shape below
``0.1 x`` the shape's diameter; ``grasp_success_rate`` — an object of the target shape lifted
out of the bin; ``mean_pick_s`` — mean time per pick (all five stages); ``shapes`` — both
rates per shape; ``stage_s`` — mean seconds per stage; ``clutter`` — both rates per clutter
level; ``calibration`` — held-out error of P; ``repeatability`` — mean and max tool error
per axis (mm) over 20 repeated moves, as the seed's Tables 3-5; ``skill`` — the skill's
:class:`~agents.skills.bin_picking.SkillFigures` (the capability record). Per-trial records
carry compute times as ``wall_*`` fields (they differ between runs; everything else is
deterministic for a seed). ``stage_s`` and ``mean_pick_s`` include wall-clock compute time.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field, field_validator

from agents.skills.arm import choose_reachable_grasp, repeatability_report, top_down_ik
from agents.skills.bin_picking import BinPickingSkill, Workspace
from agents.skills.bin_scene import SHAPES, adds_error, make_shape
from agents.skills.link import ControllerServer, LinkClient
from envs.bin_pick import BIN_CENTRE, BIN_SIZE, BinPickEnv
from envs.bin_pick_calibration import calibrate_bin_pick
from experiments.plotting import by_seed, colour, figure, first_seed, pyplot, save, seed_bars
from experiments.registry import ExperimentConfig, Kind, StrictModel, register
from experiments.runlog import timer

STAGES = ("capture", "preprocess", "matching", "planning", "motion")


class Task(StrictModel):
    shapes: list[str] = Field(default_factory=lambda: list(SHAPES),
                              description="target shapes, from the seed's five")
    clutter: list[int] = Field(default_factory=lambda: [4],
                               description="objects per bin, one trial set per level")
    trials_per_shape: int = Field(1, ge=1, le=100, description="trials per shape and clutter")
    depth_noise: bool = Field(True, description="D435 stereo noise, flying pixels, dropouts")

    @field_validator("shapes")
    @classmethod
    def _shapes(cls, v: list[str]) -> list[str]:
        bad = [s for s in v if s not in SHAPES]
        if not v or bad:
            raise ValueError(f"shapes must be a non-empty list from {list(SHAPES)}, got {v}")
        return v

    @field_validator("clutter")
    @classmethod
    def _clutter(cls, v: list[int]) -> list[int]:
        if not v or any(not 1 <= c <= 12 for c in v):
            raise ValueError(f"clutter levels must be in [1, 12], got {v}")
        return v


class Vision(StrictModel):
    sampling_step: float = Field(0.05, gt=0, lt=1, description="PPF step, x model diameter")
    distance_step: float = Field(0.05, gt=0, lt=1, description="PPF distance step, x diameter")
    angle_bins: int = Field(30, ge=4, le=360, description="n_angle of §4.3")
    model_points: int = Field(1500, ge=50, le=20000, description="model cloud size")


class Calibration(StrictModel):
    pairs: int = Field(40, ge=4, le=200, description="fitting pairs (the seed: 40)")
    test_pairs: int = Field(10, ge=1, le=100, description="held-out pairs (the seed: 10)")
    lam: float = Field(1e-4, ge=0, description="regularisation of eq. 18")


class BinPickConfig(ExperimentConfig):
    kind: Literal["binpick"] = "binpick"
    task: Task = Field(default_factory=Task)
    vision: Vision = Field(default_factory=Vision)
    calibration: Calibration = Field(default_factory=Calibration)


WORKSPACE = Workspace((BIN_CENTRE[0] - BIN_SIZE / 2, BIN_CENTRE[0] + BIN_SIZE / 2),
                      (BIN_CENTRE[1] - BIN_SIZE / 2, BIN_CENTRE[1] + BIN_SIZE / 2), 0.005)


def _controller(env: BinPickEnv):
    def handle(msg: dict) -> dict:
        if msg["type"] == "pick":
            res = env.execute_pick(np.array(msg["position"]), float(msg["yaw"]),
                                   float(msg.get("lift", 0.12)))
            return {"ok": res["picked"] is not None, **res}
        if msg["type"] == "status":
            return {"objects": len(env.objects)}
        return {}
    return handle


def run(cfg: BinPickConfig, seed: int, log) -> dict:
    rng = np.random.default_rng(seed)
    # the full cell: every physics step simulated (no fast-forwarding), so records do not
    # depend on the gym defaults; images come from env.capture() at the camera's 640 x 480
    env = BinPickEnv(n_objects=max(cfg.task.clutter), shapes=tuple(SHAPES),
                     depth_noise=cfg.task.depth_noise, fast_motion=False)
    env.reset(seed=int(rng.integers(2 ** 31)))
    w0 = timer()
    P, cal = calibrate_bin_pick(env, rng, cfg.calibration.pairs, cfg.calibration.test_pairs,
                                cfg.calibration.lam)
    log.record(phase="calibration", **{k: v for k, v in cal.items()},
               wall_s=timer() - w0)
    skill = BinPickingSkill(cfg.task.shapes, env.K, P, WORKSPACE,
                            sampling_step=cfg.vision.sampling_step,
                            distance_step=cfg.vision.distance_step,
                            angle_bins=cfg.vision.angle_bins,
                            model_points=cfg.vision.model_points, seed=seed)
    trials = [(c, s, k) for c in cfg.task.clutter for s in cfg.task.shapes
              for k in range(cfg.task.trials_per_shape)]
    rows = []
    server = ControllerServer(_controller(env)).start()
    client = LinkClient(server.port)
    overlay_done = False
    try:
        with log.progress(len(trials), "binpick") as bar:
            for i, (clutter, shape, _) in enumerate(trials):
                env.n_objects = clutter
                for attempt in range(4):
                    env.reset(seed=int(rng.integers(2 ** 31)), options={"include": shape})
                    if shape in env.objects.values():
                        break
                world_to_cam = np.linalg.inv(env.cam_to_world)
                gt = [world_to_cam @ env.object_pose(b) for b, n in env.objects.items()
                      if n == shape]
                t = {}
                t0 = timer()
                img = env.capture(rng)
                t["capture"] = timer() - t0
                t0 = timer()
                pts, nrm = skill.preprocess(img["depth"])
                t["preprocess"] = timer() - t0
                t0 = timer()
                poses = skill.locate(pts, nrm, shape)
                t["matching"] = timer() - t0
                model = skill.models[shape][0]
                diameter = make_shape(shape).diameter
                err = float("inf")
                if poses and gt:
                    err = min(adds_error(poses[0][0], g, model) for g in gt)
                pose_ok = bool(err < 0.1 * diameter)
                t0 = timer()
                grasp, reason = None, ""
                if poses:
                    cands = skill.grasp_candidates(shape, poses[0][0], pts)
                    if cands:
                        ik = choose_reachable_grasp(cands)
                        if ik.reachable:
                            grasp = cands[ik.candidate]
                        else:
                            reason = ik.reason
                    else:
                        reason = "object wider than the gripper opening"
                else:
                    reason = "no pose found"
                t["planning"] = timer() - t0
                reply = {"picked": None, "motion_s": 0.0, "finger_forces": [0.0, 0.0],
                         "grasp_detected": False}
                if grasp is not None:
                    reply = client.request("pick", position=[float(x) for x in grasp[0]],
                                           yaw=float(grasp[1]))
                    reason = reply.get("reason", "") or reason
                t["motion"] = float(reply.get("motion_s", 0.0))
                success = reply.get("picked") == shape
                pick_s = sum(t.values())
                skill.figures.record(success, pick_s, shape)
                rec = {"phase": "trial", "trial": i, "shape": shape, "clutter": clutter,
                       "objects": len(gt), "pose_found": bool(poses),
                       "adds_mm": err * 1000 if np.isfinite(err) else None,
                       "pose_ok": pose_ok, "score": poses[0][1] if poses else None,
                       "picked": reply.get("picked"), "success": bool(success),
                       "grasp_detected": bool(reply.get("grasp_detected", False)),
                       "finger_forces": reply.get("finger_forces"), "reason": reason,
                       "motion_s": t["motion"], "points": int(len(pts))}
                rec.update({f"wall_{k}_s": v for k, v in t.items() if k != "motion"})
                rec["wall_pick_s"] = pick_s
                if not overlay_done and poses and len(pts):
                    sub = pts[np.linspace(0, len(pts) - 1, min(len(pts), 1500)).astype(int)]
                    T = poses[0][0]
                    mp = model[:: max(1, len(model) // 300)] @ T[:3, :3].T + T[:3, 3]
                    rec["overlay"] = {"scene": np.round(sub, 4).tolist(),
                                      "model": np.round(mp, 4).tolist(), "shape": shape}
                    overlay_done = True
                log.record(rec)
                rows.append({**rec, "t": t})
                bar.update(1)
    finally:
        client.close()
        server.close()
        env.close()

    def rates(sel):
        return {"trials": len(sel),
                "pose_recall": float(np.mean([r["pose_ok"] for r in sel])) if sel else None,
                "grasp_success_rate": float(np.mean([r["success"] for r in sel])) if sel else None}

    summary = {
        **{k: v for k, v in rates(rows).items() if k != "trials"},
        "trials": len(rows),
        "mean_pick_s": float(np.mean([sum(r["t"].values()) for r in rows])),
        "shapes": {s: rates([r for r in rows if r["shape"] == s]) for s in cfg.task.shapes},
        "clutter": {str(c): rates([r for r in rows if r["clutter"] == c])
                    for c in cfg.task.clutter},
        "stage_s": {k: float(np.mean([r["t"][k] for r in rows])) for k in STAGES},
        "calibration": cal,
        # the seed's Tables 3-5: tool error per axis over 20 repeated moves to one command
        "repeatability": {k: v for k, v in repeatability_report(
            top_down_ik(np.array([BIN_CENTRE[0], 0.0, 0.05]), 0.0).q,
            np.random.default_rng(seed)).items() if k != "errors_mm"},
        "wall_fit_s": skill.fit_s,
        "skill": skill.figures.to_dict(),
        "wall_s": timer() - w0,
    }
    return summary


def plot(runs, out_dir: Path) -> list[Path]:
    """Success by shape and time per stage (per-seed rates or means: mean bar, 95 % error bar,
    seed dots; runs side by side), and the first seed's matched model over its scene cloud."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    # success by shape: each seed's rate per shape, then mean and interval over seeds
    fig, ax = figure(figsize=(7, 3.5))
    width = 0.8 / max(1, 2 * len(runs))
    for k, run in enumerate(runs):
        trials = by_seed(run.records, lambda r: r.get("phase") == "trial")
        shapes = list(dict.fromkeys(r["shape"] for ts in trials.values() for r in ts))
        x = np.arange(len(shapes))

        def rates(key, shape):
            return [float(np.mean([r[key] for r in ts if r["shape"] == shape]))
                    for ts in trials.values() if any(r["shape"] == shape for r in ts)]
        seed_bars(ax, x + (2 * k) * width, [rates("pose_ok", s) for s in shapes], width,
                  f"{run.label} pose recall", colour(2 * k))
        seed_bars(ax, x + (2 * k + 1) * width, [rates("success", s) for s in shapes], width,
                  f"{run.label} grasp success", colour(2 * k + 1))
        ax.set_xticks(x + width * (len(runs) - 0.5))
        ax.set_xticklabels(shapes)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("rate")
    ax.legend(fontsize=7)
    ax.set_title("bin picking: success by shape")
    paths.append(save(fig, out_dir / "binpick_success_by_shape.png", dpi=110))
    # time per stage: each seed's mean per pick, then mean and interval over seeds
    fig, ax = figure(figsize=(7, 3.5))
    groups = list(STAGES) + ["total"]
    width = 0.8 / max(1, len(runs))
    for k, run in enumerate(runs):
        trials = by_seed(run.records, lambda r: r.get("phase") == "trial")
        if not trials:
            continue
        per_seed = []
        for ts in trials.values():
            v = [np.mean([r.get(f"wall_{s}_s", 0.0) for r in ts]) if s != "motion"
                 else np.mean([r["motion_s"] for r in ts]) for s in STAGES]
            per_seed.append([float(x) for x in v] + [float(sum(v))])
        seed_bars(ax, np.arange(len(groups)) + k * width, [list(col) for col in zip(*per_seed)],
                  width, run.label, colour(k))
    ax.set_xticks(np.arange(len(groups)) + width * (len(runs) - 1) / 2)
    ax.set_xticklabels(groups)
    ax.set_ylabel("seconds per pick")
    ax.set_title("time per stage (motion: simulated arm time)")
    ax.legend(fontsize=7)
    paths.append(save(fig, out_dir / "binpick_time_per_stage.png", dpi=110))
    # matched model over the scene cloud: a one-seed picture
    for run in runs:
        seed = first_seed(run)
        with_ov = [r for r in run.records if "overlay" in r]
        rec = next((r for r in with_ov if r.get("seed", seed) == seed), with_ov[0] if with_ov else None)
        if rec is None:
            continue
        ov, seed = rec["overlay"], rec.get("seed", seed)
        s, m = np.array(ov["scene"]), np.array(ov["model"])
        fig = pyplot().figure(figsize=(9, 4))
        for j, (a, b) in enumerate(((0, 1), (0, 2))):
            ax = fig.add_subplot(1, 2, j + 1)
            ax.scatter(s[:, a], s[:, b], s=2, c="0.6", label="scene cloud")
            ax.scatter(m[:, a], m[:, b], s=4, c="tab:red", label=f"matched {ov['shape']}")
            ax.set_xlabel("xyz"[a] + " (m, camera)")
            ax.set_ylabel("xyz"[b] + " (m, camera)")
            ax.set_aspect("equal")
            if b == 1:
                ax.invert_yaxis()
        fig.axes[0].legend(fontsize=7)
        fig.suptitle(f"{run.label}: PPF pose overlaid on the scene (seed {seed})")
        paths.append(save(fig, out_dir / f"binpick_overlay_{run.label}.png".replace("/", "_"), dpi=110))
    return paths


KIND = register(Kind(name="binpick", schema=BinPickConfig, run=run, plot=plot,
                     description="bin picking in pybullet: calibration, PPF pose, grasp over TCP",
                     resumable=False))
