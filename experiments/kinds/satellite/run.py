"""The ``satellite`` kind's run: the config mapped onto an
:class:`agents.skills.satellite_approach.ApproachPlan`, one
:func:`~agents.skills.satellite_approach.fly_approach` per method (each from the same start),
every step recorded."""

from __future__ import annotations

from agents.skills.pose_peers import MissingPeer
from agents.skills.satellite_approach import (
    ApproachMission,
    ApproachPlan,
    ChaserCameras,
    ChaserSpec,
    TargetSpec,
    approach_steps,
    fly_approach,
)
from experiments.kinds.satellite.schema import SatelliteConfig

__all__ = ["plan_from_config", "run"]


def plan_from_config(cfg: SatelliteConfig) -> ApproachPlan:
    """The library's plain parameters for ``cfg`` (vectors as tuples)."""

    def plain(table) -> dict:
        return {k: tuple(v) if isinstance(v, list) else v for k, v in table.model_dump().items()}

    return ApproachPlan(altitude_m=cfg.orbit.altitude_m, target=TargetSpec(**plain(cfg.target)),
                        chaser=ChaserSpec(**plain(cfg.chaser)), cameras=ChaserCameras(**plain(cfg.camera)),
                        mission=ApproachMission(**plain(cfg.mission)), pop_size=cfg.pop_size,
                        budget=cfg.budget, frame_budget=cfg.frame_budget)


def run(cfg: SatelliteConfig, seed: int, log) -> dict:
    """Each method's mission summary by name; methods whose peer package is missing go under
    ``skipped`` with the reason."""
    plan = plan_from_config(cfg)
    out, skipped = {}, {}
    for method in cfg.methods:
        with log.progress(approach_steps(plan.mission), f"satellite {method}") as bar:

            def step(rec: dict) -> None:
                log.record(rec)
                bar.update(1)

            try:
                out[method] = fly_approach(plan, method, seed, on_step=step)
            except MissingPeer as exc:
                skipped[method] = str(exc)
    if skipped:
        out["skipped"] = skipped
    return out
