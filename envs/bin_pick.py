"""Gymnasium environment ``robosphere/BinPick-v0``: the seed's bin-picking cell in pybullet.

The cell (seed 001, Figs. 1-4, 21): the 5-DOF arm of :data:`agents.skills.arm.SEED_ARM` (its
URDF is generated from the DH table, so pybullet and the DH forward kinematics agree), a
dual-finger gripper with two linear (prismatic) fingers, a load cell per finger (the summed
normal contact force on the finger, N) and grasp detection, a bin 0.20 m square at 0.40 m in
front of the base, and objects of the seed's five shapes (``agents.skills.bin_scene``) dropped at
random poses so that they settle on top of one another. An eye-to-hand depth camera with the
seed's D435 intrinsics (640 x 480, fx=611, fy=610, cx=313, cy=231) looks down at the bin.

- **Observation** (dict): the ``channels`` asked for — ``depth`` (H, W) float32 metres with 0
  for no data (noisy when ``depth_noise``) and/or ``rgb`` (H, W, 3) uint8 — at
  ``obs_size=(W, H)``, and ``intrinsics`` the 3x3 K of that image (the seed's K scaled,
  float32). Default: ``depth`` alone at 160 x 120, rendered without a segmentation mask;
  ``obs_size=None, channels=("rgb", "depth")`` observes the camera's full 640 x 480 images.
  :meth:`BinPickEnv.capture` always renders RGB, depth, true depth and segmentation at the
  camera's ``width`` x ``height`` (the ``binpick`` kind's calibration and trials use it).
- **Action**: a top-down grasp ``[x, y, z, yaw]`` in the robot base frame (m, rad): the TCP
  goes above the point, descends, closes the fingers, lifts by 0.12 m.
- **Reward**: 1 for a successful pick (both load cells over ``grasp_force`` N on the same object
  and the object lifted clear of the bin), else 0. A picked object is removed from the cell.
- Episodes terminate when the bin is empty and are truncated after ``max_attempts`` attempts.
  ``info`` tells what happened: ``picked`` (shape or None), ``grasp_detected``,
  ``finger_forces``, ``reachable``, ``reason``, ``motion_s`` (the cell's seconds),
  ``physics_steps`` (pybullet steps actually simulated).
- **Fast-forwarding** (``fast_motion=True``, the default for :meth:`step`; the ``binpick`` kind
  and :meth:`execute_pick` without ``fast`` simulate every step): motion that nothing can
  observe is skipped. A move (home -> above, above -> grasp, the close, grasp -> lift, back
  home) is checked before it runs: when every object is at rest (under 2 mm/s and 0.05 rad/s)
  and the gripper's collision hull (palm and fingers, :data:`GRIPPER_HULL`) cannot come within
  8 mm of any object along the planned path (pybullet's broadphase AABBs, then exact closest
  points every 4 mm of travel; the arm tracks its plan to within 3 mm), the arm is placed at
  the move's end and the clock advances by its duration without stepping. A move that can
  touch an object is simulated at 240 Hz from just before the first possible contact (the arm
  starts there with its planned velocity). The close stops stepping once the fingers and the
  objects are at rest; the way home steps the objects only until they rest; ``reset`` stops
  settling once the dropped objects rest (after at least 0.5 s). Grasp success still comes
  only from the simulated contacts and load cells.
  ``reset(options={"include": "cone"})`` guarantees one object of that shape in the bin.

Choices where the seed is silent:

* the arm links carry no collision shapes (only the palm and fingers do): the planner of the
  seed plans the approach from above and the simulation checks the grasp, not arm collisions;
* depth noise is the D435's stereo model ``sigma_z = z^2 * 0.08 px / (fx * 0.05 m)``, plus
  flying pixels at depth edges, 0.5 % dropouts and 1 mm quantisation (the sensor's z16 units);
* the camera sits 0.62 m above the bin floor, 0.10 m behind its centre, tilted towards it;
* joint motors are position-controlled along quintic joint trajectories at 240 Hz; the fingers
  close under a 25 N force limit at 0.05 m/s;
* ``render_mode="rgb_array"`` returns the camera's RGB image (TinyRenderer: headless, CPU).
"""

from __future__ import annotations

import os
import tempfile
from typing import Any

import gymnasium as gym
import numpy as np
import pybullet as pb
from gymnasium import spaces

from agents.skills.arm import SEED_ARM, Arm, forward_kinematics, joint_trajectory, top_down_ik
from agents.skills.bin_scene import SEED_INTRINSICS, SHAPES, look_at, make_shape
from modules.bullet import DirectClient

__all__ = ["BinPickEnv", "arm_urdf", "BIN_CENTRE", "BIN_SIZE"]

BIN_CENTRE = np.array([0.40, 0.0])
BIN_SIZE = 0.20
WALL_H = 0.05
FINGER_LEN = 0.05
MAX_OPEN = 0.045  # half-opening of the fingers (m): 9 cm stroke
MARKER_OFFSET = np.array([0.0, 0.035, -0.075])  # magenta marker on the palm, tool frame (m)
MARKER_RADIUS = 0.012  # radius of that spherical marker (m)
CHANNELS = ("rgb", "depth")
DT = 1 / 240
#: the gripper's collision hull in the tool frame (m): palm and both fingers at full opening
GRIPPER_HULL = np.array([[x, y, z] for x in (-0.055, 0.055) for y in (-0.02, 0.02)
                         for z in (-FINGER_LEN - 0.02, 0.0)])
CLEARANCE = 0.015   # m: broadphase margin round the gripper hull's box (see _first_contact)
NEAR = 0.008        # m: narrowphase: closer than this to an object counts as a possible contact
NEAR_STEP = 0.004   # m: hull-corner travel between the configurations the narrowphase checks
REST_SPEED = 0.002  # m/s: an object slower than this (and REST_SPIN) is at rest
REST_SPIN = 0.05    # rad/s (1.5 mm/s at the rim of a 3 cm part)


def _origin(xyz, rpy=(0, 0, 0)) -> str:
    return (f'<origin xyz="{xyz[0]:.6f} {xyz[1]:.6f} {xyz[2]:.6f}" '
            f'rpy="{rpy[0]:.6f} {rpy[1]:.6f} {rpy[2]:.6f}"/>')


def _inertial(mass: float) -> str:
    i = max(mass * 1e-3, 1e-6)
    return (f'<inertial><mass value="{mass}"/>{_origin((0, 0, 0))}'
            f'<inertia ixx="{i}" ixy="0" ixz="0" iyy="{i}" iyz="0" izz="{i}"/></inertial>')


def arm_urdf(arm: Arm = SEED_ARM) -> str:
    """URDF text of the arm + gripper. Joint ``i`` turns about z of DH frame ``i-1``; the
    offsets ``Tz(d) Tx(a) Rx(alpha)`` of row ``i`` become the origin of joint ``i+1``."""
    L = arm.links
    parts = ['<?xml version="1.0"?>', '<robot name="robosphere_arm5">',
             f'<link name="base">{_inertial(2.0)}<visual>{_origin((0, 0, 0.05))}'
             f'<geometry><cylinder radius="0.06" length="0.10"/></geometry></visual></link>']
    prev = "base"
    for i, l in enumerate(L):
        if i == 0:
            org = _origin((0, 0, 0))
        else:
            p = L[i - 1]
            org = _origin((p.a, 0, p.d), (p.alpha, 0, 0))
        name = f"link{i + 1}"
        vis = ""
        if i == len(L) - 1:      # the wrist column ends at the palm
            ln = l.d - FINGER_LEN - 0.02
            vis = (f'<visual>{_origin((0, 0, ln / 2))}<geometry><cylinder radius="0.018" '
                   f'length="{ln:.4f}"/></geometry></visual>')
        elif l.a > 0:
            vis = (f'<visual>{_origin((l.a / 2, 0, l.d))}<geometry><box size="{l.a:.4f} 0.04 '
                   f'0.04"/></geometry></visual>')
        elif l.d > 0:
            vis = (f'<visual>{_origin((0, 0, l.d / 2))}<geometry><cylinder radius="0.02" '
                   f'length="{l.d:.4f}"/></geometry></visual>')
        parts.append(f'<link name="{name}">{_inertial(0.5)}{vis}</link>')
        parts.append(f'<joint name="j{i + 1}" type="revolute"><parent link="{prev}"/>'
                     f'<child link="{name}"/>{org}<axis xyz="0 0 1"/>'
                     f'<limit lower="{l.lower:.6f}" upper="{l.upper:.6f}" effort="500" '
                     f'velocity="3"/></joint>')
        prev = name
    last = L[-1]
    # palm: the fingers reach from the palm down to the TCP (frame 5 origin)
    palm_z = last.d - FINGER_LEN
    parts.append(f'<link name="palm">{_inertial(0.3)}'
                 f'<visual>{_origin((0, 0, -0.01))}<geometry><box size="0.11 0.04 0.02"/>'
                 f'</geometry></visual><collision>{_origin((0, 0, -0.01))}<geometry>'
                 f'<box size="0.11 0.04 0.02"/></geometry></collision>'
                 f'<visual>{_origin(MARKER_OFFSET - (0, 0, palm_z - last.d))}'
                 f'<geometry><sphere radius="{MARKER_RADIUS}"/></geometry>'
                 f'<material name="marker"><color rgba="1 0 1 1"/></material></visual></link>')
    parts.append(f'<joint name="palm_fix" type="fixed"><parent link="{prev}"/>'
                 f'<child link="palm"/>{_origin((0, 0, palm_z))}</joint>')
    for side, sgn in (("left", 1), ("right", -1)):
        parts.append(f'<link name="finger_{side}">{_inertial(0.05)}'
                     f'<visual>{_origin((sgn * 0.005, 0, FINGER_LEN / 2))}<geometry>'
                     f'<box size="0.01 0.025 {FINGER_LEN}"/></geometry></visual>'
                     f'<collision>{_origin((sgn * 0.005, 0, FINGER_LEN / 2))}<geometry>'
                     f'<box size="0.01 0.025 {FINGER_LEN}"/></geometry></collision></link>')
        parts.append(f'<joint name="finger_{side}" type="prismatic"><parent link="palm"/>'
                     f'<child link="finger_{side}"/>{_origin((0, 0, 0))}'
                     f'<axis xyz="{sgn} 0 0"/><limit lower="0" upper="{MAX_OPEN}" '
                     f'effort="25" velocity="0.05"/></joint>')
    parts.append("</robot>")
    return "\n".join(parts)


def _fk_batch(Q: np.ndarray, arm: Arm = SEED_ARM) -> np.ndarray:
    """Tool poses (N, 4, 4) of :func:`agents.skills.arm.forward_kinematics` for joint
    vectors ``Q`` (N, dof), vectorised."""
    Q = np.asarray(Q, float)
    T = np.broadcast_to(np.eye(4), (len(Q), 4, 4)).copy()
    for th, l in zip(Q.T, arm.links):
        ct, st, ca, sa = np.cos(th), np.sin(th), np.cos(l.alpha), np.sin(l.alpha)
        A = np.zeros((len(Q), 4, 4))
        A[:, 0, 0], A[:, 0, 1], A[:, 0, 2], A[:, 0, 3] = ct, -st * ca, st * sa, l.a * ct
        A[:, 1, 0], A[:, 1, 1], A[:, 1, 2], A[:, 1, 3] = st, ct * ca, -ct * sa, l.a * st
        A[:, 2, 1], A[:, 2, 2], A[:, 2, 3] = sa, ca, l.d
        A[:, 3, 3] = 1.0
        T = T @ A
    return T


class BinPickEnv(gym.Env):
    """The bin-picking cell; see the module docstring."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, render_mode: str | None = None, *, shapes: tuple[str, ...] = SHAPES,
                 n_objects: int = 5, width: int = 640, height: int = 480,
                 obs_size: tuple[int, int] | None = (160, 120),
                 channels: tuple[str, ...] = ("depth",), depth_noise: bool = True,
                 max_attempts: int = 10, grasp_force: float = 1.0, settle_steps: int = 360,
                 fast_motion: bool = True) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        unknown = [s for s in shapes if s not in SHAPES + ("lbracket", "chamfered")]
        if not shapes or unknown:
            raise ValueError(f"shapes must be a non-empty list drawn from {SHAPES}, got {shapes}")
        if not 1 <= n_objects <= 12:
            raise ValueError(f"n_objects must be in [1, 12], got {n_objects}")
        if width < 16 or height < 16:
            raise ValueError(f"image size must be at least 16 x 16, got {width} x {height}")
        if obs_size is None:
            obs_size = (width, height)
        if (len(tuple(obs_size)) != 2 or any(int(v) != v or v < 16 for v in obs_size)):
            raise ValueError(f"obs_size must be (width, height), integers >= 16, or None for "
                             f"the camera's size, got {obs_size!r}")
        if (isinstance(channels, str) or not channels or len(set(channels)) != len(channels)
                or any(c not in CHANNELS for c in channels)):
            raise ValueError(f"channels must be a non-empty tuple drawn from {CHANNELS}, got "
                             f"{channels!r}")
        self.render_mode = render_mode
        self.shapes = tuple(shapes)
        self.n_objects = int(n_objects)
        self.width, self.height = int(width), int(height)
        self.depth_noise = bool(depth_noise)
        self.max_attempts = int(max_attempts)
        self.grasp_force = float(grasp_force)
        self.settle_steps = int(settle_steps)
        self.obs_width, self.obs_height = int(obs_size[0]), int(obs_size[1])
        self.channels = tuple(c for c in CHANNELS if c in channels)
        self.fast_motion = bool(fast_motion)
        # the seed's intrinsics, scaled if a smaller image is asked for
        self.K = self._intrinsics(self.width, self.height)
        self.obs_K = self._intrinsics(self.obs_width, self.obs_height)
        self.near, self.far = 0.1, 2.0
        eye = np.array([BIN_CENTRE[0] - 0.10, 0.0, 0.62])
        self.cam_to_world = look_at(eye, np.array([BIN_CENTRE[0], 0.0, 0.0]))
        oh, ow = self.obs_height, self.obs_width
        obs = {"rgb": spaces.Box(0, 255, (oh, ow, 3), dtype=np.uint8),
               "depth": spaces.Box(0.0, self.far, (oh, ow), dtype=np.float32)}
        self.observation_space = spaces.Dict({
            **{c: obs[c] for c in self.channels},
            "intrinsics": spaces.Box(-1e4, 1e4, (3, 3), dtype=np.float32),
        })
        lo = np.array([BIN_CENTRE[0] - BIN_SIZE / 2, -BIN_SIZE / 2, 0.0, -np.pi], np.float32)
        hi = np.array([BIN_CENTRE[0] + BIN_SIZE / 2, BIN_SIZE / 2, 0.2, np.pi], np.float32)
        self.action_space = spaces.Box(lo, hi, dtype=np.float32)
        self._bc: DirectClient | None = None
        self._urdf_path: str | None = None
        self.objects: dict[int, str] = {}
        self.attempts = 0
        self._last_obs: dict | None = None
        self.sim_time = 0.0
        self.physics_steps = 0      # pybullet steps simulated by picks so far (not skipped)

    # --------------------------------------------------------------------------- world
    def _build(self) -> None:
        if self._bc is not None:
            self._bc.close()
        bc = DirectClient()
        self._bc = bc
        bc.setGravity(0, 0, -9.81)
        bc.setTimeStep(1 / 240)
        bc.setPhysicsEngineParameter(numSolverIterations=60)
        plane = bc.createMultiBody(0, bc.createCollisionShape(pb.GEOM_PLANE),
                                   bc.createVisualShape(pb.GEOM_BOX, halfExtents=[2, 2, 0.001],
                                                        rgbaColor=[0.6, 0.6, 0.6, 1]),
                                   basePosition=[0, 0, -0.001])
        self.plane = plane
        # the bin: a floor tile and four walls
        cx, cy = BIN_CENTRE
        half, t = BIN_SIZE / 2, 0.01
        col = [0.35, 0.3, 0.25, 1]
        for pos, ext in (((cx, cy, 0.0025), (half + t, half + t, 0.0025)),
                         ((cx + half + t / 2, cy, WALL_H / 2), (t / 2, half + t, WALL_H / 2)),
                         ((cx - half - t / 2, cy, WALL_H / 2), (t / 2, half + t, WALL_H / 2)),
                         ((cx, cy + half + t / 2, WALL_H / 2), (half, t / 2, WALL_H / 2)),
                         ((cx, cy - half - t / 2, WALL_H / 2), (half, t / 2, WALL_H / 2))):
            bc.createMultiBody(0, bc.createCollisionShape(pb.GEOM_BOX, halfExtents=ext),
                               bc.createVisualShape(pb.GEOM_BOX, halfExtents=ext, rgbaColor=col),
                               basePosition=pos)
        self.bin_floor = 0.005
        fd, path = tempfile.mkstemp(suffix=".urdf", prefix="robosphere_arm5_")
        with os.fdopen(fd, "w") as fh:
            fh.write(arm_urdf(SEED_ARM))
        self._urdf_path = path
        self.robot = bc.loadURDF(path, useFixedBase=True,
                                 flags=pb.URDF_USE_SELF_COLLISION_EXCLUDE_ALL_PARENTS)
        os.unlink(path)
        names = {bc.getJointInfo(self.robot, j)[1].decode(): j
                 for j in range(bc.getNumJoints(self.robot))}
        self.arm_joints = [names[f"j{i}"] for i in range(1, 6)]
        self.fingers = [names["finger_left"], names["finger_right"]]
        self.palm = names["palm_fix"]
        for j in self.fingers:
            bc.changeDynamics(self.robot, j, lateralFriction=1.2, spinningFriction=0.01)
        bc.setCollisionFilterPair(self.robot, self.robot, self.fingers[0], self.fingers[1], 0)
        self.home = np.array([0.0, np.deg2rad(110), np.deg2rad(-100), np.deg2rad(-100), 0.0])
        self._set_arm(self.home)
        self._set_fingers(MAX_OPEN)

    def _set_arm(self, q: np.ndarray) -> None:
        for j, v in zip(self.arm_joints, q):
            self._bc.resetJointState(self.robot, j, float(v))
        self._q = np.array(q, float)

    def _set_fingers(self, w: float) -> None:
        for j in self.fingers:
            self._bc.resetJointState(self.robot, j, float(w))

    def _spawn_objects(self, rng: np.random.Generator, include: str | None = None) -> None:
        bc = self._bc
        self.objects = {}
        for k in range(self.n_objects):
            name = self.shapes[int(rng.integers(len(self.shapes)))]
            if include is not None and k == self.n_objects // 2:
                name = include           # dropped mid-stack: partly covered, rarely buried
            mesh = make_shape(name)
            vis = bc.createVisualShape(pb.GEOM_MESH, vertices=mesh.vertices.tolist(),
                                       indices=mesh.faces.ravel().tolist(),
                                       rgbaColor=[*mesh.color, 1.0])
            if name == "sphere":
                cols = [bc.createCollisionShape(pb.GEOM_SPHERE, radius=0.022)]
            else:
                cols = [bc.createCollisionShape(pb.GEOM_MESH, vertices=part.tolist())
                        for part in mesh.convex_parts]
            pos = [BIN_CENTRE[0] + rng.uniform(-0.06, 0.06), rng.uniform(-0.06, 0.06),
                   0.05 + 0.05 * k]
            quat = self._random_quat(rng)
            if len(cols) == 1:
                body = bc.createMultiBody(0.08, cols[0], vis, basePosition=pos,
                                          baseOrientation=quat)
            else:
                n = len(cols) - 1
                body = bc.createMultiBody(
                    0.04, cols[0], vis, basePosition=pos, baseOrientation=quat,
                    linkMasses=[0.01] * n, linkCollisionShapeIndices=cols[1:],
                    linkVisualShapeIndices=[-1] * n, linkPositions=[[0, 0, 0]] * n,
                    linkOrientations=[[0, 0, 0, 1]] * n,
                    linkInertialFramePositions=[[0, 0, 0]] * n,
                    linkInertialFrameOrientations=[[0, 0, 0, 1]] * n,
                    linkParentIndices=[0] * n, linkJointTypes=[pb.JOINT_FIXED] * n,
                    linkJointAxis=[[0, 0, 1]] * n)
            bc.changeDynamics(body, -1, lateralFriction=0.8, rollingFriction=0.001,
                              spinningFriction=0.001)
            self.objects[body] = name
        if self.fast_motion:     # stop once everything has come to rest
            for k in range(0, self.settle_steps, 12):
                if k >= 120 and self._at_rest():
                    break
                for _ in range(min(12, self.settle_steps - k)):
                    bc.stepSimulation()
        else:
            for _ in range(self.settle_steps):
                bc.stepSimulation()
        # anything that bounced out of the bin is taken away
        for body in list(self.objects):
            p = self.object_pose(body)[:3, 3]
            if (abs(p[0] - BIN_CENTRE[0]) > BIN_SIZE / 2 or abs(p[1]) > BIN_SIZE / 2
                    or p[2] < 0):
                bc.removeBody(body)
                del self.objects[body]

    @staticmethod
    def _random_quat(rng: np.random.Generator) -> list[float]:
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        return q.tolist()

    # ------------------------------------------------------------------------- sensors
    def object_pose(self, body: int) -> np.ndarray:
        """World (= robot base) pose 4x4 of an object's mesh frame."""
        pos, quat = self._bc.getBasePositionAndOrientation(body)
        T = np.eye(4)
        T[:3, :3] = np.array(self._bc.getMatrixFromQuaternion(quat)).reshape(3, 3)
        T[:3, 3] = pos
        return T

    @staticmethod
    def _intrinsics(width: int, height: int) -> np.ndarray:
        """The seed's D435 K scaled to a ``width`` x ``height`` image."""
        return SEED_INTRINSICS * np.array([[width / 640.0], [height / 480.0], [1.0]])

    def _projection(self, K: np.ndarray | None = None, w: int | None = None,
                    h: int | None = None) -> list[float]:
        K = self.K if K is None else K
        w = self.width if w is None else w
        h = self.height if h is None else h
        n, f = self.near, self.far
        P = np.array([[2 * K[0, 0] / w, 0, 1 - 2 * K[0, 2] / w, 0],
                      [0, 2 * K[1, 1] / h, 2 * K[1, 2] / h - 1, 0],
                      [0, 0, -(f + n) / (f - n), -2 * f * n / (f - n)],
                      [0, 0, -1, 0]])
        return P.T.ravel().tolist()           # column-major for OpenGL

    def _view(self) -> list[float]:
        gl = self.cam_to_world @ np.diag([1.0, -1.0, -1.0, 1.0])
        return np.linalg.inv(gl).T.ravel().tolist()

    def capture(self, rng: np.random.Generator | None = None) -> dict[str, np.ndarray]:
        """Render the camera: ``rgb``, ``depth`` (m, noisy when enabled, 0 = no data),
        ``segmentation`` (body id per pixel, -1 background) and the noise-free ``depth_true``."""
        rng = self.np_random if rng is None else rng
        img = self._bc.getCameraImage(self.width, self.height, self._view(), self._projection(),
                                      renderer=pb.ER_TINY_RENDERER,
                                      flags=pb.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX)
        rgb = np.reshape(np.asarray(img[2], dtype=np.uint8), (self.height, self.width, 4))[..., :3]
        zbuf = np.reshape(np.asarray(img[3], dtype=np.float64), (self.height, self.width))
        seg = np.reshape(np.asarray(img[4], dtype=np.int64), (self.height, self.width))
        body = np.where(seg >= 0, seg & ((1 << 24) - 1), -1)
        n, f = self.near, self.far
        depth = f * n / (f - (f - n) * zbuf)
        depth[zbuf >= 1.0] = 0.0
        true = depth.copy()
        if self.depth_noise:
            depth = self._noisy(depth, rng)
        return {"rgb": np.ascontiguousarray(rgb), "depth": depth.astype(np.float32),
                "segmentation": body, "depth_true": true}

    def _noisy(self, depth: np.ndarray, rng: np.random.Generator,
               fx: float | None = None) -> np.ndarray:
        fx = self.K[0, 0] if fx is None else fx
        d = depth.copy()
        right = np.pad(d, ((0, 0), (0, 1)), mode="edge")[:, 1:]
        edge = (np.abs(right - d) > 0.01) & (d > 0) & (right > 0)
        blend = rng.random(int(edge.sum()))
        d[edge] = blend * d[edge] + (1 - blend) * right[edge]         # flying pixels
        ok = d > 0
        sigma = d[ok] ** 2 * 0.08 / (fx * 0.05)
        d[ok] += rng.normal(size=int(ok.sum())) * sigma
        d[rng.random(d.shape) < 0.005] = 0.0                           # dropouts
        return np.round(d, 3)                                          # 1 mm z16 units

    def _render(self, channels: tuple[str, ...]) -> dict[str, np.ndarray]:
        """The observation's images only: ``obs_size``, no segmentation mask, depth noise
        from ``np_random`` when enabled."""
        w, h = self.obs_width, self.obs_height
        img = self._bc.getCameraImage(w, h, self._view(), self._projection(self.obs_K, w, h),
                                      renderer=pb.ER_TINY_RENDERER,
                                      flags=pb.ER_NO_SEGMENTATION_MASK)
        out = {}
        if "rgb" in channels:
            rgb = np.reshape(np.asarray(img[2], dtype=np.uint8), (h, w, 4))[..., :3]
            out["rgb"] = np.ascontiguousarray(rgb)
        if "depth" in channels:
            zbuf = np.reshape(np.asarray(img[3], dtype=np.float64), (h, w))
            n, f = self.near, self.far
            depth = f * n / (f - (f - n) * zbuf)
            depth[zbuf >= 1.0] = 0.0
            if self.depth_noise:
                depth = self._noisy(depth, self.np_random, self.obs_K[0, 0])
            out["depth"] = np.clip(depth, 0, self.far).astype(np.float32)
        return out

    def _obs(self) -> dict[str, np.ndarray]:
        self._last_obs = {**self._render(self.channels),
                          "intrinsics": self.obs_K.astype(np.float32)}
        return self._last_obs

    # ------------------------------------------------------------------------ actuation
    def finger_forces(self) -> np.ndarray:
        """Load-cell readings: summed normal contact force on each finger from the objects in
        the bin (N)."""
        out = np.zeros(2)
        for k, j in enumerate(self.fingers):
            for c in self._bc.getContactPoints(bodyA=self.robot, linkIndexA=j):
                if c[2] in self.objects:
                    out[k] += c[9]
        return out

    def _finger_contact_bodies(self) -> list[set[int]]:
        return [{c[2] for c in self._bc.getContactPoints(bodyA=self.robot, linkIndexA=j)
                 if c[9] > 0} for j in self.fingers]

    def grasp_detected(self) -> int | None:
        """The object held between both fingers with at least ``grasp_force`` N on each, or
        None."""
        f = self.finger_forces()
        if f.min() < self.grasp_force:
            return None
        both = self._finger_contact_bodies()
        common = (both[0] & both[1]) & set(self.objects)
        return next(iter(sorted(common)), None)

    def _drive(self, q_target: np.ndarray, duration: float, finger: float | None = None) -> None:
        self._drive_along(joint_trajectory(self._q, q_target, duration, DT), finger)

    def _drive_along(self, traj: np.ndarray, finger: float | None = None) -> None:
        """Track the joint trajectory ``traj`` (its first row is where the arm is) at 240 Hz."""
        for q in traj[1:]:
            self._bc.setJointMotorControlArray(self.robot, self.arm_joints, pb.POSITION_CONTROL,
                                               targetPositions=q.tolist(), forces=[500] * 5,
                                               positionGains=[0.3] * 5)
            if finger is not None:
                self._bc.setJointMotorControlArray(self.robot, self.fingers, pb.POSITION_CONTROL,
                                                   targetPositions=[finger] * 2,
                                                   forces=[25.0] * 2)
            self._bc.stepSimulation()
            self.physics_steps += 1
            self.sim_time += DT
        self._q = traj[-1].copy()

    def _close_fingers(self, seconds: float = 1.0, fast: bool = False) -> None:
        """Close the fingers for ``seconds``, holding the arm. ``fast``: stop stepping once
        the fingers and every object are at rest (checked every 12 steps); the clock still
        advances by ``seconds``."""
        n = int(seconds * 240)
        for k in range(n):
            if fast and k and k % 12 == 0 and self._fingers_at_rest() and self._at_rest():
                for _ in range(n - k):
                    self.sim_time += DT
                return
            self._bc.setJointMotorControlArray(self.robot, self.fingers, pb.POSITION_CONTROL,
                                               targetPositions=[0.0, 0.0], forces=[25.0] * 2)
            self._bc.setJointMotorControlArray(self.robot, self.arm_joints, pb.POSITION_CONTROL,
                                               targetPositions=self._q.tolist(),
                                               forces=[500] * 5, positionGains=[0.3] * 5)
            self._bc.stepSimulation()
            self.physics_steps += 1
            self.sim_time += DT

    # ------------------------------------------------------------- fast-forwarding
    def _hull_corners(self, traj: np.ndarray) -> np.ndarray:
        """World positions (N, 8, 3) of the gripper hull's corners along ``traj``."""
        T = _fk_batch(traj)
        pts = T[:, None, :3, :3] @ GRIPPER_HULL[None, :, :, None]
        return pts[..., 0] + T[:, None, :3, 3]

    def _first_contact(self, traj: np.ndarray, openings: tuple[float, ...] = (MAX_OPEN,),
                       chunk: int = 12) -> int | None:
        """Index into ``traj`` of the first configuration at which the gripper (fingers at any
        of ``openings``) could touch an object, or None when the whole move is clear.

        Broadphase: the hull's box over each run of ``chunk`` configurations, grown by
        ``CLEARANCE``, against the objects' AABBs (pybullet's ``getOverlappingObjects``).
        Narrowphase, for a run the broadphase flags: pybullet's closest points between the
        gripper and the flagged objects within ``NEAR`` m at configurations no more than
        ``NEAR_STEP`` m of hull-corner travel apart (the arm's measured deviation from its
        planned path while tracking is under 3 mm, well inside ``NEAR - NEAR_STEP / 2``).
        The arm and fingers are put back as they were, velocities included."""
        if not self.objects:
            return None
        pts = self._hull_corners(traj)
        saved = None
        try:
            for i in range(0, max(1, len(traj) - 1), chunk):
                p = pts[i:i + chunk + 1].reshape(-1, 3)
                lo, hi = p.min(axis=0) - CLEARANCE, p.max(axis=0) + CLEARANCE
                hits = self._bc.getOverlappingObjects(lo.tolist(), hi.tolist()) or ()
                bodies = sorted({b for b, _ in hits if b in self.objects})
                if not bodies:
                    continue
                if saved is None:
                    saved = self._bc.getJointStates(self.robot, self.arm_joints + self.fingers)
                seg = pts[i:i + chunk + 1]
                travel = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(seg, axis=0),
                                                             axis=2).max(axis=1))]
                picks = np.unique(np.r_[np.searchsorted(travel, np.arange(0, travel[-1], NEAR_STEP)),
                                        len(seg) - 1])
                for k in picks:
                    for j, v in zip(self.arm_joints, traj[i + k]):
                        self._bc.resetJointState(self.robot, j, float(v))
                    for w in openings:
                        self._set_fingers(w)
                        if any(self._bc.getClosestPoints(self.robot, b, NEAR) for b in bodies):
                            return i + int(k)
            return None
        finally:
            if saved is not None:
                for j, st in zip(self.arm_joints + self.fingers, saved):
                    self._bc.resetJointState(self.robot, j, st[0], st[1])

    def _at_rest(self) -> bool:
        """Whether every object moves slower than ``REST_SPEED`` m/s and ``REST_SPIN``
        rad/s."""
        for b in self.objects:
            v, w = self._bc.getBaseVelocity(b)
            if max(map(abs, v)) > REST_SPEED or max(map(abs, w)) > REST_SPIN:
                return False
        return True

    def _fingers_at_rest(self) -> bool:
        return all(abs(st[1]) < REST_SPEED
                   for st in self._bc.getJointStates(self.robot, self.fingers))

    def _skip_to(self, q: np.ndarray, finger: float, steps: int) -> None:
        """Fast-forward ``steps`` unobserved physics steps of a move that cannot touch anything
        (checked by the caller) with the objects at rest: the arm is placed at its end
        configuration ``q`` and the clock advances as if it had moved."""
        self._set_arm(q)
        self._set_fingers(finger)
        for _ in range(steps):
            self.sim_time += DT

    def _drive_fast(self, q_target: np.ndarray, duration: float, finger: float) -> None:
        """:meth:`_drive`, but the part of the move before the gripper could come near an
        object is skipped (:meth:`_skip_to`) when the objects are at rest; the arm then starts
        tracking with the trajectory's velocity one run of configurations before the first
        possible contact, so everything that can touch is simulated."""
        traj = joint_trajectory(self._q, q_target, duration, DT)
        first = self._first_contact(traj) if self._at_rest() else 0
        if first is None:
            self._skip_to(q_target, finger, len(traj) - 1)
            return
        start = max(0, first - 12)
        if start > 0:
            vel = (traj[start + 1] - traj[start - 1]) / (2 * DT)
            for j, v, w in zip(self.arm_joints, traj[start], vel):
                self._bc.resetJointState(self.robot, j, float(v), float(w))
            self._set_fingers(finger)
            for _ in range(start):
                self.sim_time += DT
        self._drive_along(traj[start:], finger)

    def _settle(self, max_steps: int) -> None:
        """Step up to ``max_steps`` times, stopping once every object is at rest (checked every
        12 steps): the rest of an unobserved wait changes nothing."""
        done = 0
        while done < max_steps and not self._at_rest():
            for _ in range(min(12, max_steps - done)):
                self._bc.stepSimulation()
                self.physics_steps += 1
            done += min(12, max_steps - done)

    def execute_pick(self, position: np.ndarray, yaw: float, lift: float = 0.12, *,
                     fast: bool = False) -> dict:
        """Run one top-down pick at ``position`` (robot frame, m) with finger direction ``yaw``
        (rad). Returns what happened (see the module docstring's ``info``).

        ``fast``: fast-forward what nothing observes (see the module docstring): moves whose
        gripper hull stays ``CLEARANCE`` clear of every object while the objects are at rest
        are skipped, not stepped; descending, closing and lifting near objects are simulated
        at 240 Hz as without it. ``motion_s`` counts the cell's seconds either way."""
        t0, n0 = self.sim_time, self.physics_steps
        position = np.asarray(position, float)
        above = position + np.array([0.0, 0.0, 0.10])
        plans = [top_down_ik(p, yaw) for p in (above, position, position + [0, 0, lift])]
        out = {"picked": None, "grasp_detected": False, "finger_forces": [0.0, 0.0],
               "reachable": all(p.reachable for p in plans), "reason": "", "motion_s": 0.0,
               "physics_steps": 0}
        if not out["reachable"]:
            out["reason"] = next(p.reason for p in plans if not p.reachable)
            return out
        q_above, q_grasp, q_lift = (p.q for p in plans)
        # keep the roll joint continuous between the three plans
        n_close = int(0.8 * 240)
        if not fast:
            self._drive(q_above, 1.0, finger=MAX_OPEN)
            self._drive(q_grasp, 0.8, finger=MAX_OPEN)
        else:
            self._drive_fast(q_above, 1.0, finger=MAX_OPEN)
            down = joint_trajectory(self._q, q_grasp, 0.8, DT)
            up = joint_trajectory(q_grasp, q_lift, 1.0, DT)
            closing = tuple(np.linspace(MAX_OPEN, 0.0, 12))       # 4 mm apart
            if (self._at_rest() and self._first_contact(down) is None
                    and self._first_contact(down[-1:], closing) is None
                    and self._first_contact(up, (0.0,)) is None):
                # the gripper descends, closes and lifts without coming near anything
                self._skip_to(q_lift, 0.0, len(down) - 1 + n_close + len(up) - 1)
                out["reason"] = "no object held after lifting"
                self._return_home(fast=True)
                out["motion_s"] = self.sim_time - t0
                out["physics_steps"] = self.physics_steps - n0
                return out
            self._drive_fast(q_grasp, 0.8, finger=MAX_OPEN)
        self._close_fingers(0.8, fast)
        held = self.grasp_detected()
        out["grasp_detected"] = held is not None
        out["finger_forces"] = self.finger_forces().round(3).tolist()
        up = joint_trajectory(self._q, q_lift, 1.0, DT)
        if (fast and held is None and self._at_rest() and self._fingers_at_rest()
                and self._first_contact(up, (0.0,)) is None):
            self._skip_to(q_lift, 0.0, len(up) - 1)      # lifting away from nothing
        else:
            self._drive_along(up, finger=0.0)
        held_after = self.grasp_detected()
        if held_after is not None:
            z = self.object_pose(held_after)[2, 3]
            if z > self.bin_floor + 0.06:
                out["picked"] = self.objects[held_after]
                self._bc.removeBody(held_after)
                del self.objects[held_after]
        if out["picked"] is None and not out["reason"]:
            out["reason"] = "no object held after lifting" if held is None else \
                "object slipped while lifting"
        self._return_home(fast)
        out["motion_s"] = self.sim_time - t0
        out["physics_steps"] = self.physics_steps - n0
        return out

    def _return_home(self, fast: bool) -> None:
        """Open the fingers and go home (0.6 s), then wait 0.25 s. ``fast``: when the way home
        is clear of every object, the arm is placed at home at once and the objects are
        stepped only until they are at rest."""
        if fast:
            traj = joint_trajectory(self._q, self.home, 0.6, DT)
            opening = tuple(np.linspace(0.0, MAX_OPEN, 7))        # the fingers open on the way
            if self._first_contact(traj, opening) is None:
                self._skip_to(self.home, MAX_OPEN, len(traj) - 1)
                self._settle(len(traj) - 1 + 60)
                return
        self._drive(self.home, 0.6, finger=MAX_OPEN)
        self._set_arm(self.home)
        self._set_fingers(MAX_OPEN)
        for _ in range(60):
            self._bc.stepSimulation()
            self.physics_steps += 1

    def marker_position(self) -> np.ndarray:
        """World position (m) of the calibration marker on the palm, from forward kinematics."""
        T = forward_kinematics(self._q)
        return T[:3, :3] @ MARKER_OFFSET + T[:3, 3]

    def move_arm(self, q: np.ndarray) -> None:
        """Place the arm at joint angles ``q`` (rad) at once (calibration poses)."""
        self._set_arm(np.asarray(q, float))

    # ------------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        include = (options or {}).get("include")
        if include is not None and include not in SHAPES + ("lbracket", "chamfered"):
            raise ValueError(f"options['include'] must be a shape name, got {include!r}")
        self._build()
        self._spawn_objects(self.np_random, include)
        self.attempts = 0
        self.sim_time = 0.0
        return self._obs(), {"objects": sorted(self.objects.values())}

    def step(self, action):
        if self._bc is None:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (4,) or not np.all(np.isfinite(a)):
            raise ValueError(f"action must be [x, y, z, yaw] (4 finite numbers), got {action!r}")
        a = np.clip(a, self.action_space.low, self.action_space.high)
        info = self.execute_pick(a[:3], float(a[3]), fast=self.fast_motion)
        self.attempts += 1
        reward = 1.0 if info["picked"] else 0.0
        terminated = len(self.objects) == 0
        truncated = (not terminated) and self.attempts >= self.max_attempts
        return self._obs(), reward, terminated, truncated, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._bc is None:
            return np.zeros((self.obs_height, self.obs_width, 3), dtype=np.uint8)
        if self._last_obs is not None and "rgb" in self._last_obs:
            return self._last_obs["rgb"].copy()
        return self._render(("rgb",))["rgb"]        # rgb is not observed: render it now

    def close(self) -> None:
        if self._bc is not None:
            self._bc.close()
            self._bc = None
