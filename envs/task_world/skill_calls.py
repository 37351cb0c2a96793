"""The skills' own code, called from the task world at the moment of use.

:func:`make_skill_calls` builds the :data:`~envs.task_world.jobs.SkillCall` of each registered
skill for a team, on top of :mod:`agents.skills.skill_use`:

- ``pose_estimation`` (*inspect / dock*): the target stands at the job's ``at`` with its centre
  at ``target["height"]`` m and attitude ``target["attitude"]`` (yaw, pitch, roll in rad, drawn
  by the mission, unknown to the robot); the robot's camera sits at that height on the robot,
  looking along its heading, so the view is computed from the robot's pose in the world *now*
  (:func:`agents.skills.skill_use.relative_pose`), imaged with the mission's defects and solved
  by EvoPose (:class:`~agents.skills.skill_use.PoseUse`);
- ``bin_picking`` (*pick*): a bin holding the objects still in it (the job's ``target["shapes"]``
  from the current one on) is rendered as a depth cloud and matched by PPF, the grasp checked by
  the arm's IK, the time taken from the arm trajectory (:class:`~agents.skills.skill_use.BinPickUse`,
  with the PPF settings of the robot's own measured variant when its figure names them).

Each robot's skill object is built once, on its first use, with ``compute_s`` (the seconds a
solve or a match takes on the robot's computer) from its measured figure: ``compute_s`` when the
figures file gives it, else ``time_per_use_s``. Calls for a robot without the skill fail with
``lacks <skill>`` (a skill-blind allocation can send it there).
"""

from __future__ import annotations

import json

import numpy as np

from envs.task_world.jobs import JobSpec, SkillOutcome

__all__ = ["make_skill_calls", "SHORT_NAMES"]

#: skill -> the short name of its calls in a mission summary's ``skill_calls``
SHORT_NAMES = {"pose_estimation": "pose", "bin_picking": "binpick"}


def _compute_s(fig) -> float:
    c = getattr(fig, "compute_s", None)
    return float(fig.time_per_use_s if c is None else c)


def _vision_settings(fig) -> dict:
    """PPF settings of the binpick run that measured ``fig`` (empty when it does not say)."""
    try:
        cfg = json.loads(dict(fig.source).get("config", "{}"))
    except (TypeError, ValueError):
        return {}
    v = cfg.get("vision", {}) if isinstance(cfg, dict) else {}
    keys = ("sampling_step", "distance_step", "angle_bins", "model_points")
    return {k: v[k] for k in keys if k in v}


def make_skill_calls(team, *, noise_px: float = 0.5, missing_rate: float = 0.1, false_positive_rate: float = 0.0,
                     camera_height: float = 0.6, depth_noise: bool = True) -> dict:
    """Skill name -> call for a team of :class:`agents.Robot` records (robot order
    = world order). See the module docstring."""
    from agents.skills.bin_scene import SHAPES
    from agents.skills.skill_use import BinPickUse, PoseUse, relative_pose

    poses: dict[tuple[int, str], PoseUse] = {}
    picks: dict[int, BinPickUse] = {}
    picked: dict[str, int] = {}

    def pose_call(i: int, job: JobSpec, world, rng: np.random.Generator) -> SkillOutcome:
        fig = team[i].figure("pose_estimation")
        if fig is None:
            return SkillOutcome(False, 0.0, "lacks pose_estimation")
        model = job.target.get("model", "cube")
        key = (i, model)
        if key not in poses:
            poses[key] = PoseUse(model, noise_px=noise_px, missing_rate=missing_rate,
                                 false_positive_rate=false_positive_rate, compute_s=_compute_s(fig))
        h = float(job.target.get("height", camera_height))
        R, t = relative_pose(world.pos[i], float(world.heading[i]), camera_height,
                             (float(job.at[0]), float(job.at[1]), h), tuple(job.target.get("attitude", (0, 0, 0))))
        a = poses[key].attempt(R, t, rng)
        return SkillOutcome(a.ok, a.time_s, a.reason, dict(a.detail))

    def pick_call(i: int, job: JobSpec, world, rng: np.random.Generator) -> SkillOutcome:
        fig = team[i].figure("bin_picking")
        if fig is None:
            return SkillOutcome(False, 0.0, "lacks bin_picking")
        if i not in picks:
            picks[i] = BinPickUse(SHAPES, compute_s=_compute_s(fig), depth_noise=depth_noise,
                                  **_vision_settings(fig))
        shapes = list(job.target.get("shapes") or [SHAPES[k % len(SHAPES)] for k in range(job.uses)])
        k = picked.get(job.name, 0)
        if k >= len(shapes):
            return SkillOutcome(False, 0.0, "the bin is empty")
        a = picks[i].attempt(rng, shapes[k], shapes[k + 1:])
        if a.ok:
            picked[job.name] = k + 1
        return SkillOutcome(a.ok, a.time_s, a.reason, dict(a.detail))

    return {"pose_estimation": pose_call, "bin_picking": pick_call}
