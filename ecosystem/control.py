"""Sensing and actuation of many robots at once: padded per-DOF arrays and the servo law.

The brains of all robots are one :class:`modules.BrainBatch` (one batched computation per
tick); this module turns its ``(N, D)`` joint targets into motor commands with numpy over the
whole batch, then sends one ``setJointMotorControlArray`` per body. The servo law is the one
of :func:`modules.apply_targets` (``v = clip(kp (target - angle), -v_max, v_max)`` at the
module's maximum torque); a *locked* DOF (a fault) is instead held at zero velocity with
:data:`LOCK_TORQUE`, so it does not move whatever the brain commands.

DOF keys: a DOF is named ``(module path, k)`` with k = 0, 1 for the two DOF of a joint module;
:func:`dof_keys` lists them in the order of :func:`modules.build` (layout order), which is how
faults and learned parameters survive a rebuilt body.
"""

from __future__ import annotations

import numpy as np
import pybullet as pb

from modules.brain import sensor_inputs
from modules.genome import Genome, layout
from modules.parts import HEAD, MODULE_TYPES
from modules.phenotype import SERVO_KP, Robot, head_poses, read_ranges, read_ranges_apart

__all__ = ["dof_keys", "module_links", "Padded", "pad_robots", "read_joints", "drive", "sense",
           "LOCK_TORQUE"]

LOCK_TORQUE = 20.0   # N m: holds a locked joint still


def dof_keys(genome: Genome) -> list[tuple[str, int]]:
    """``(path, k)`` of every DOF in build order."""
    return [(p.path, k) for p in layout(genome)
            for k in range(MODULE_TYPES[p.node.type].dof)]


def module_links(genome: Genome) -> dict[str, int]:
    """pybullet link index of each module's body (``-1`` for the head), following the link
    layout documented in :mod:`modules.phenotype` (a joint module is a yoke link then its body
    link; a brick one link)."""
    out: dict[str, int] = {}
    n = 0
    for p in layout(genome):
        if p.parent is None:
            out[p.path] = -1
            continue
        n += 2 if MODULE_TYPES[p.node.type].dof == 2 else 1
        out[p.path] = n - 1
    return out


class Padded:
    """Per-DOF arrays of N robots padded to D columns: limits (rad), max speed (rad/s), max
    torque (N m), ``mask`` (1 for a real DOF) and ``locked`` (bool)."""

    def __init__(self, robots: list[Robot], d: int, locked: list[set] | None = None,
                 keys: list[list[tuple[str, int]]] | None = None) -> None:
        n = len(robots)
        self.d = d
        self.limits = np.zeros((n, d))
        self.max_speed = np.zeros((n, d))
        self.max_torque = np.zeros((n, d))
        self.mask = np.zeros((n, d), dtype=bool)
        self.locked = np.zeros((n, d), dtype=bool)
        for i, r in enumerate(robots):
            k = r.num_dof
            self.limits[i, :k] = r.limits
            self.max_speed[i, :k] = r.max_speed
            self.max_torque[i, :k] = r.max_torque
            self.mask[i, :k] = True
            if locked is not None and keys is not None and locked[i]:
                for j, key in enumerate(keys[i]):
                    self.locked[i, j] = key in locked[i]
        self._forces: list | None = None

    def forces(self) -> list[list[float]]:
        """Motor torque per DOF (N m; :data:`LOCK_TORQUE` where locked) as lists, one per robot
        (computed once: the arrays are not meant to change after padding)."""
        if self._forces is None:
            self._forces = np.where(self.locked, LOCK_TORQUE, self.max_torque).tolist()
        return self._forces


def pad_robots(robots: list[Robot], d: int, locked: list[set] | None = None,
               keys: list[list[tuple[str, int]]] | None = None) -> Padded:
    """:class:`Padded` arrays of ``robots`` (``locked``: per robot, DOF keys held still;
    ``keys``: per robot, its :func:`dof_keys`)."""
    return Padded(robots, d, locked, keys)


def read_joints(robots: list[Robot], d: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Joint angles (rad), velocities (rad/s) and applied motor torques (N m), ``(N, d)``."""
    n = len(robots)
    out = np.zeros((3, n, d))                  # angles, velocities, torques
    get = pb.getJointStates
    for i, r in enumerate(robots):
        if not r.joints:
            continue
        st = get(r.body, r.joints, physicsClientId=r.world.client)
        out[:, i, :len(st)] = np.array([(s[0], s[1], s[3]) for s in st], dtype=float).T
    return out[0], out[1], out[2]


def drive(robots: list[Robot], targets: np.ndarray, angles: np.ndarray, pad: Padded) -> None:
    """Send every robot its motor commands for joint ``targets`` ``(N, D)`` rad."""
    tgt = np.clip(targets, -pad.limits, pad.limits)
    vel = np.clip(SERVO_KP * (tgt - angles), -pad.max_speed, pad.max_speed)
    vel = np.where(pad.locked, 0.0, vel).tolist()
    force = pad.forces()
    send, mode = pb.setJointMotorControlArray, pb.VELOCITY_CONTROL
    for i, r in enumerate(robots):
        k = len(r.joints)
        if k:
            send(r.body, r.joints, mode, targetVelocities=vel[i][:k], forces=force[i][:k],
                 physicsClientId=r.world.client)


def sense(robots: list[Robot], shared_world: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Head positions ``(N, 3)``, rotations ``(N, 3, 3)`` and network inputs ``(N, 4)``.
    With ``shared_world`` all range rays go in one batch; else one batch per robot's world."""
    pos, rot = head_poses(robots)
    if shared_world:
        ranges = read_ranges(robots, (pos, rot))
    else:
        ranges = read_ranges_apart(robots, (pos, rot))
    return pos, rot, sensor_inputs(ranges, rot, HEAD.sensor_range)
