"""Phenotype: build a genome's body in pybullet (``createMultiBody``) and read its sensors.

A :class:`World` owns one pybullet client in DIRECT mode (no GUI, no shared state), its ground
plane, fixed physics settings and a cache of collision/visual shapes (one per module type, so
building many robots does not create shapes without bound). :func:`build` creates a
:class:`Robot` (one multibody) and :func:`remove` deletes it; the tests check that body and
constraint counts return to their baseline. Measured: pybullet itself keeps about 6 kB per
removed multibody until ``resetSimulation``; :meth:`World.reset` releases it, so memory
stays bounded over build/remove/reset cycles (tested). :meth:`World.clear` (what
:func:`modules.simulate` and the ecosystem's sandbox run between rollouts) removes the bodies
but keeps the ground and shapes, and resets after :data:`CLEAR_LIMIT` removals. A long-lived
world that builds and removes robots without ever resetting (the ecosystem) should reset or
reopen its world now and then.

Body layout (see :mod:`modules.parts`): the head is the base link, centred in its cell. A
brick is one link on a fixed joint. A joint module is two links: a massless-looking "yoke"
(10 g, no collision shape) on a revolute joint about the module's local z axis, and the
module body on a revolute joint about local y, both pivoting at the centre of the parent face.
Joint limits are set with ``changeDynamics(jointLowerLimit/jointUpperLimit)``; motors are
velocity-controlled with the module's maximum torque: the commanded velocity is
``clip(kp * (target - angle), -max_speed, max_speed)`` (a P position servo that respects the
speed limit, computed for all joints with numpy in :func:`apply_targets`).

Physics settings (deterministic, same for every world): time step 1/240 s, 50 solver
iterations, deterministic overlapping pairs, sleeping disabled (a resting robot must not stop
being simulated), friction 1.0 on the ground and the modules, self-collision off (modules of
one robot do not collide with each other; the lattice check keeps their rest pose apart).
"""

from __future__ import annotations

import atexit
import math
from dataclasses import dataclass, field

import numpy as np
import pybullet as pb

from modules.bullet import DirectClient
from modules.genome import Genome, layout, validate
from modules.parts import CELL, FACE_DIRS, HEAD, MODULE_TYPES, face_rotation
from modules.terrain import RoughTerrain, add_heightfield, terrain_heights

__all__ = ["World", "WorldPool", "Robot", "build", "remove", "read_ranges", "read_ranges_apart",
           "head_poses", "apply_targets", "joint_states", "TIME_STEP", "SOLVER_ITERATIONS",
           "SERVO_KP"]

TIME_STEP = 1.0 / 240.0
SOLVER_ITERATIONS = 50
SERVO_KP = 8.0          # 1/s: commanded velocity per rad of position error
CLEAR_LIMIT = 200       # World.clear resets after this many bodies removed since a reset
YOKE_MASS = 0.01        # kg, taken from the joint module's mass


def _quat(rot: np.ndarray) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a proper rotation matrix (integer lattice rotations here)."""
    m = np.asarray(rot, dtype=float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        w, x = 0.25 * s, (m[2, 1] - m[1, 2]) / s
        y, z = (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        w, x = (m[2, 1] - m[1, 2]) / s, 0.25 * s
        y, z = (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
        w, x = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s
        y, z = 0.25 * s, (m[1, 2] + m[2, 1]) / s
    else:
        s = math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
        w, x = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s
        y, z = (m[1, 2] + m[2, 1]) / s, 0.25 * s
    return (x, y, z, w)


class World:
    """One pybullet DIRECT client with a ground plane and the fixed physics settings.

    Use as a context manager or call :meth:`close`; ``client`` is the pybullet client id.
    ``terrain``: None (default) for the flat plane, or a :class:`modules.terrain.RoughTerrain`
    to stand on that heightfield instead (same settings and friction; its start pad is at
    height 0, the plane's level). ``plane`` is the ground's body id either way.
    ``time_step`` (s) and ``solver_iterations`` set the engine (default 1/240 s, 50).
    """

    def __init__(self, time_step: float = TIME_STEP, friction: float = 1.0,
                 terrain: "RoughTerrain | None" = None,
                 solver_iterations: int = SOLVER_ITERATIONS) -> None:
        self._conn = DirectClient()          # quiet DIRECT connect (modules.bullet)
        self.client = self._conn.id
        self.time_step = float(time_step)
        self.friction = float(friction)
        self.solver_iterations = int(solver_iterations)
        if terrain is not None and not isinstance(terrain, RoughTerrain):
            raise TypeError(f"terrain must be None (flat) or a RoughTerrain, got {terrain!r}")
        self.terrain = terrain
        self._heights = None if terrain is None else terrain_heights(terrain)
        self.closed = False
        self.reset()

    def reset(self) -> None:
        """Empty the world (``resetSimulation``) and set it up again as if new: settings,
        ground plane, no robots, no cached shapes. Cheaper than a new client (about 3 ms
        against about 150 ms for ``connect``), and a rollout in a reset world is identical to
        one in a fresh world (tested)."""
        c = self.client
        pb.resetSimulation(physicsClientId=c)
        pb.setGravity(0, 0, -9.81, physicsClientId=c)
        pb.setPhysicsEngineParameter(fixedTimeStep=self.time_step,
                                     numSolverIterations=self.solver_iterations,
                                     numSubSteps=0, deterministicOverlappingPairs=1,
                                     physicsClientId=c)
        if self.terrain is None:
            plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=c)
            pvis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=[50, 50, 0.001],
                                        visualFramePosition=[0, 0, -0.001],
                                        rgbaColor=[0.55, 0.6, 0.55, 1], physicsClientId=c)
            self.plane = pb.createMultiBody(0, plane, pvis, physicsClientId=c)
            pb.changeDynamics(self.plane, -1, lateralFriction=self.friction, physicsClientId=c)
        else:
            self.plane = add_heightfield(c, self.terrain, friction=self.friction, heights=self._heights)
        self._shapes: dict[str, tuple[int, int, int, int]] = {}
        self.robots: list[Robot] = []
        self._removed = 0          # bodies removed since this reset (see clear)
        self._applied = (self.time_step, self.solver_iterations, self.friction)

    def clear(self, max_removed: int = CLEAR_LIMIT) -> None:
        """Empty the world for the next rollout as :meth:`reset` does, but cheaply: remove
        every body except the ground, and keep the ground, the settings and the cached shapes
        (about 0.1 ms against about 3 ms for a reset and the ground and shapes rebuilt). A
        rollout in a cleared world is bit for bit the one in a fresh world (tested, link
        states at every tick): removing a body removes its contact manifolds and broadphase
        pairs, and bodies built after it get higher ids, so the solver meets the contacts in
        the same order. Resets instead when more than ``max_removed`` bodies have been removed
        since the last reset (pybullet keeps about 6 kB per removed multibody until then),
        when the physics settings were changed since (they take effect at a reset) or when
        the world holds constraints."""
        c = self.client
        bodies = [pb.getBodyUniqueId(i, physicsClientId=c)
                  for i in range(pb.getNumBodies(physicsClientId=c))]
        others = [b for b in bodies if b != self.plane]
        if (self._removed + len(others) > max_removed or self.plane not in bodies
                or self._applied != (self.time_step, self.solver_iterations, self.friction)
                or pb.getNumConstraints(physicsClientId=c) > 0):
            self.reset()
            return
        for b in others:
            pb.removeBody(b, physicsClientId=c)
        self._removed += len(others)
        for r in self.robots:
            r.removed = True
        self.robots = []

    def shapes(self, type_name: str) -> tuple[int, int, int, int]:
        """(collision, visual) shapes of a module type, centred and offset by half a cell."""
        if type_name not in self._shapes:
            mt = MODULE_TYPES[type_name]
            c, h = self.client, mt.size / 2
            col0 = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[h] * 3, physicsClientId=c)
            vis0 = pb.createVisualShape(pb.GEOM_BOX, halfExtents=[h] * 3, rgbaColor=mt.color,
                                        physicsClientId=c)
            off = [CELL / 2, 0, 0]
            col1 = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[h] * 3,
                                           collisionFramePosition=off, physicsClientId=c)
            vis1 = pb.createVisualShape(pb.GEOM_BOX, halfExtents=[h] * 3, rgbaColor=mt.color,
                                        visualFramePosition=off, physicsClientId=c)
            self._shapes[type_name] = (col0, vis0, col1, vis1)
        return self._shapes[type_name]

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            pb.stepSimulation(physicsClientId=self.client)

    def close(self) -> None:
        if not self.closed:
            self._conn.close()
            self.closed = True

    def __enter__(self) -> "World":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # pragma: no cover
            pass


class WorldPool:
    """Worlds kept for reuse in one process: opening a pybullet client costs about 150 ms, so
    rollouts take pooled worlds and reset them instead; the pool closes them at interpreter
    exit. Iterating a pool gives its worlds."""

    def __init__(self) -> None:
        self.worlds: list[World] = []
        atexit.register(self.close)

    def take(self, n: int, time_step: float = TIME_STEP,
             solver_iterations: int = SOLVER_ITERATIONS) -> list[World]:
        """``n`` pooled worlds (opened as needed) with this physics: a pooled world whose physics
        differ is given these, which take effect at its next :meth:`World.reset`."""
        while len(self.worlds) < n:
            self.worlds.append(World(time_step=time_step, solver_iterations=solver_iterations))
        for w in self.worlds[:n]:
            if w.time_step != time_step or w.solver_iterations != solver_iterations:
                w.time_step, w.solver_iterations = float(time_step), int(solver_iterations)
        return self.worlds[:n]

    def close(self) -> None:
        for w in self.worlds:
            w.close()
        self.worlds.clear()

    def __iter__(self):
        return iter(self.worlds)


@dataclass
class Robot:
    """A built robot: its pybullet ``body`` in ``world`` and its actuated joints.

    joints: pybullet joint indices in DOF order (two per joint module, in layout order);
    limits, max_torque, max_speed: per DOF (rad, N m, rad/s); body_length: longest horizontal
    extent of the rest pose, m; start: base position at build, m.
    """

    world: World
    body: int
    genome: Genome
    joints: list[int]
    limits: np.ndarray
    max_torque: np.ndarray
    max_speed: np.ndarray
    body_length: float
    start: np.ndarray
    links: int = 0
    removed: bool = field(default=False)

    @property
    def num_dof(self) -> int:
        return len(self.joints)


def build(genome: Genome, world: World, position: tuple[float, float] = (0.0, 0.0),
          yaw: float = 0.0) -> Robot:
    """Build ``genome``'s body in ``world`` with its head above ``position`` (x, y in m),
    facing ``yaw`` (rad), resting just above the ground. Returns the :class:`Robot`."""
    validate(genome)
    c = world.client
    placed = layout(genome)
    index_of: dict[str, int] = {}       # path -> link index carrying the module body
    masses, cols, viss, poss, orns, ipos, parents, jtypes, axes = ([] for _ in range(9))
    dof_links: list[int] = []
    limits, torques, speeds = [], [], []
    for p in placed:
        mt = MODULE_TYPES[p.node.type]
        if p.parent is None:
            index_of[p.path] = -1
            continue
        par = index_of[p.parent]
        centre = np.zeros(3) if par == -1 else np.array([CELL / 2, 0, 0])
        pivot = centre + np.asarray(FACE_DIRS[p.face], dtype=float) * CELL / 2
        orn = _quat(face_rotation(p.face, p.node.rotation))
        col0, vis0, col1, vis1 = world.shapes(p.node.type)
        if mt.dof == 2:
            # yoke: DOF 0 about local z
            masses.append(YOKE_MASS); cols.append(-1); viss.append(-1)
            poss.append(pivot.tolist()); orns.append(orn); ipos.append([0, 0, 0])
            parents.append(par + 1); jtypes.append(pb.JOINT_REVOLUTE); axes.append([0, 0, 1])
            yoke = len(masses) - 1
            dof_links.append(yoke)
            # body: DOF 1 about local y, same pivot
            masses.append(mt.mass - YOKE_MASS); cols.append(col1); viss.append(vis1)
            poss.append([0, 0, 0]); orns.append((0, 0, 0, 1)); ipos.append([CELL / 2, 0, 0])
            parents.append(yoke + 1); jtypes.append(pb.JOINT_REVOLUTE); axes.append([0, 1, 0])
            dof_links.append(len(masses) - 1)
            limits += [mt.joint_limit] * 2
            torques += [mt.max_torque] * 2
            speeds += [mt.max_speed] * 2
        else:
            masses.append(mt.mass); cols.append(col1); viss.append(vis1)
            poss.append(pivot.tolist()); orns.append(orn); ipos.append([CELL / 2, 0, 0])
            parents.append(par + 1); jtypes.append(pb.JOINT_FIXED); axes.append([0, 0, 1])
        index_of[p.path] = len(masses) - 1
    cells = np.array([p.cell for p in placed], dtype=float)
    z0 = -cells[:, 2].min() * CELL + HEAD.size / 2 + 0.005
    ext = (cells[:, :2].max(axis=0) - cells[:, :2].min(axis=0) + 1) * CELL
    hcol, hvis, _, _ = world.shapes(HEAD.name)
    base_pos = [float(position[0]), float(position[1]), float(z0)]
    base_orn = pb.getQuaternionFromEuler([0, 0, yaw])
    n = len(masses)
    body = pb.createMultiBody(
        HEAD.mass, hcol, hvis, base_pos, base_orn,
        linkMasses=masses, linkCollisionShapeIndices=cols, linkVisualShapeIndices=viss,
        linkPositions=poss, linkOrientations=orns, linkInertialFramePositions=ipos,
        linkInertialFrameOrientations=[(0, 0, 0, 1)] * n, linkParentIndices=parents,
        linkJointTypes=jtypes, linkJointAxis=axes, physicsClientId=c)
    if body < 0:
        raise RuntimeError("pybullet failed to create the robot body")
    for link in range(-1, n):
        pb.changeDynamics(body, link, lateralFriction=world.friction,
                          activationState=pb.ACTIVATION_STATE_DISABLE_SLEEPING,
                          linearDamping=0.0, angularDamping=0.0, physicsClientId=c)
    for j, lim in zip(dof_links, limits):
        pb.changeDynamics(body, j, jointLowerLimit=-lim, jointUpperLimit=lim,
                          physicsClientId=c)
    if dof_links:  # switch off the default velocity motors; apply_targets sets them each step
        pb.setJointMotorControlArray(body, dof_links, pb.VELOCITY_CONTROL,
                                     targetVelocities=[0.0] * len(dof_links),
                                     forces=torques, physicsClientId=c)
    robot = Robot(world, body, genome.copy(), dof_links, np.asarray(limits, dtype=float),
                  np.asarray(torques, dtype=float), np.asarray(speeds, dtype=float),
                  float(ext.max()), np.asarray(base_pos), links=n)
    world.robots.append(robot)
    return robot


def remove(robot: Robot) -> None:
    """Delete ``robot``'s body from its world (idempotent)."""
    if robot.removed:
        return
    pb.removeBody(robot.body, physicsClientId=robot.world.client)
    robot.removed = True
    robot.world._removed += 1
    if robot in robot.world.robots:
        robot.world.robots.remove(robot)


def joint_states(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """Joint angles (rad) and velocities (rad/s) of ``robot``'s DOF."""
    if not robot.joints:
        return np.zeros(0), np.zeros(0)
    st = pb.getJointStates(robot.body, robot.joints, physicsClientId=robot.world.client)
    return (np.array([s[0] for s in st], dtype=float), np.array([s[1] for s in st], dtype=float))


def apply_targets(robot: Robot, targets: np.ndarray, angles: np.ndarray | None = None) -> None:
    """Drive ``robot``'s joints toward ``targets`` (rad, clipped to the limits) with the
    speed-limited P servo described in the module docstring."""
    if not robot.joints:
        return
    if angles is None:
        angles, _ = joint_states(robot)
    tgt = np.clip(np.asarray(targets, dtype=float), -robot.limits, robot.limits)
    vel = np.clip(SERVO_KP * (tgt - angles), -robot.max_speed, robot.max_speed)
    pb.setJointMotorControlArray(robot.body, robot.joints, pb.VELOCITY_CONTROL,
                                 targetVelocities=vel.tolist(), forces=robot.max_torque.tolist(),
                                 physicsClientId=robot.world.client)


def head_poses(robots: list[Robot]) -> tuple[np.ndarray, np.ndarray]:
    """Head positions ``(N, 3)`` (m) and rotation matrices ``(N, 3, 3)`` (head -> world)."""
    if not robots:
        return np.zeros((0, 3)), np.zeros((0, 3, 3))
    get, mat = pb.getBasePositionAndOrientation, pb.getMatrixFromQuaternion
    poses = [get(r.body, physicsClientId=r.world.client) for r in robots]
    pos = np.array([p for p, _ in poses], dtype=float)
    rot = np.array([mat(q) for _, q in poses], dtype=float).reshape(len(robots), 3, 3)
    return pos, rot


def _rays(pos: np.ndarray, rot: np.ndarray) -> tuple[list, list]:
    """Start and end points (lists of ``[x, y, z]``, two per head, sensor order) of the range
    rays of heads at ``pos`` ``(N, 3)`` with rotations ``rot`` ``(N, 3, 3)``."""
    dirs = np.einsum("nij,sj->nsi", rot, _SENSOR_DIRS)                          # (N, 2, 3)
    start = pos[:, None, :] + dirs * (HEAD.size / 2 + 0.002)
    end = start + dirs * HEAD.sensor_range
    return start.reshape(-1, 3).tolist(), end.reshape(-1, 3).tolist()


def read_ranges(robots: list[Robot], poses: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Range readings ``(N, 2)`` in m of the two head sensors of ``robots`` (all in one world;
    one ray-cast batch). A ray starts just outside the head's front face, in the head's x-y
    plane at the sensor angle, and reports the distance to the first hit, or the sensor range."""
    if not robots:
        return np.zeros((0, 2))
    if any(r.world is not robots[0].world for r in robots):
        raise ValueError("read_ranges takes robots of one world; call it once per world")
    pos, rot = poses if poses is not None else head_poses(robots)
    start, end = _rays(pos, rot)
    hits = pb.rayTestBatch(start, end, physicsClientId=robots[0].world.client)
    frac = np.array([h[2] if h[0] >= 0 else 1.0 for h in hits]).reshape(len(robots), 2)
    return frac * HEAD.sensor_range


def read_ranges_apart(robots: list[Robot],
                      poses: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """:func:`read_ranges` of robots that may each be in a world of its own (one ray batch per
    robot, in its world): the same readings as ``read_ranges([r])`` for every robot ``r``, with
    the ray geometry computed for all at once."""
    if not robots:
        return np.zeros((0, 2))
    pos, rot = poses if poses is not None else head_poses(robots)
    start, end = _rays(pos, rot)
    frac = []
    for i, r in enumerate(robots):
        for h in pb.rayTestBatch(start[2 * i:2 * i + 2], end[2 * i:2 * i + 2],
                                 physicsClientId=r.world.client):
            frac.append(h[2] if h[0] >= 0 else 1.0)
    return np.array(frac).reshape(len(robots), 2) * HEAD.sensor_range


_ANG = np.asarray(HEAD.sensor_angles)
#: Sensor directions in the head frame (forward-left, forward-right, in the x-y plane).
_SENSOR_DIRS = np.stack([np.cos(_ANG), np.sin(_ANG), np.zeros_like(_ANG)], axis=1)
