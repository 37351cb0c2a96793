"""An evolved robot joins a team: a modular body's measured gait as its negotiation record.

:func:`walker_capabilities` measures a genome's gait with :func:`modules.gait.measure_gait`
on flat ground and, when its terrain names ``"rough"``, on the heightfield (pooled over
:data:`modules.gait.ROUGH_SEEDS`), and returns an :class:`agents.Robot` (built by
:func:`agents.capabilities.robot_from_capabilities`) whose locomotion is *measured*: ``speed`` (m/s) and ``energy_per_m`` (J/m), ``rough_speed`` and
``rough_energy_per_m``. ``agents`` never sees the genome: the record is plain numbers (plus
its origin for reports). The record's other capabilities (sensing, payload, battery, cost)
come from the arguments.

Why here: the conversion needs both :mod:`modules` (the genome and its rollout) and
:mod:`agents` (the record), and ``ecosystem`` is the lowest package allowed to import both.
Where the genome comes from (a run directory, a genome file) is the caller's business
(:mod:`experiments.evolved` reads run logs).

A body that does not walk forward (flat speed <= 0) cannot be a team member: a clear error
says so. Which terrain a robot *may* cross is the caller's (default ``("flat", "rough")`` for
legged bodies); a robot allowed rough ground whose measured rough speed is <= 0 loses
``"rough"`` (the origin says why): measured, it cannot cross it.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping

from agents.capabilities import robot_from_capabilities
from agents.robot import Robot
from modules.gait import ROUGH_SEEDS, measure_gait
from modules.genome import Genome

__all__ = ["walker_capabilities"]


def walker_capabilities(name: str, position, genome: Genome, origin: Mapping[str, str] | None = None, *,
                        terrain: Iterable[str] = ("flat", "rough"), sensor_range: float = 2.0,
                        footprint: float = 0.5, payload: float = 1.0, battery: float = math.inf,
                        cost_per_s: float = 1.0, seconds: float = 3.0, control_hz: float = 60.0,
                        settle: float = 0.5, rough_seeds: tuple[int, ...] = ROUGH_SEEDS) -> Robot:
    """The capabilities record of robot ``name`` at ``position`` (m) with body and brain
    ``genome``: speed and energy per metre measured from its own gait (``seconds`` of rollout at
    ``control_hz``, measured after ``settle`` s) on flat ground and, when ``terrain`` names
    ``"rough"``, on the heightfield pooled over ``rough_seeds`` (see module docstring).
    ``origin`` (text -> text, e.g. the run and individual it came from) leads the record's
    origin, followed by the measured figures."""
    gait = measure_gait(genome, seconds, control_hz=control_hz, settle=settle)
    if not gait["speed"] > 0:
        raise ValueError(f"evolved robot {name!r} (genome {genome.hash()}) does not walk forward: measured speed "
                         f"{gait['speed']:.4f} m/s")
    origin = {**(origin or {}), "measured_speed": f"{gait['speed']:.6g}", "modules": str(genome.num_modules)}
    kinds = set(terrain)
    rough_speed = rough_epm = None
    if "rough" in kinds:
        rg = measure_gait(genome, seconds, control_hz=control_hz, settle=settle, terrain="rough",
                          rough_seeds=tuple(rough_seeds))
        origin["measured_rough_speed"] = f"{rg['speed']:.6g}"
        origin["rough_terrain_seeds"] = ",".join(str(x) for x in rg["terrain_seeds"])
        if rg["speed"] > 0:
            rough_speed, rough_epm = rg["speed"], rg["energy_per_m"]
        else:                          # measured: it does not make headway on rough ground
            kinds.discard("rough")
            origin["rough"] = "no forward progress on the heightfield: cannot cross rough terrain"
    return robot_from_capabilities(name, tuple(position), gait["speed"], gait["energy_per_m"], terrain=kinds,
                                   rough_speed=rough_speed, rough_energy_per_m=rough_epm,
                                   sensor_range=sensor_range, footprint=footprint, payload=payload,
                                   battery=battery, cost_per_s=cost_per_s, origin=origin)
