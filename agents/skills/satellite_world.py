"""The world of a servicing chaser near a tumbling target: Clohessy-Wiltshire relative orbit,
torque-free tumbling, the chaser's camera (shadows and reflections), the chaser's estimators
(an alpha-beta filter of its position, an SO(3) alpha-beta filter of the target's attitude),
and the docking geometry. The phases and the approach loop are in
:mod:`agents.skills.satellite_approach`.

Frames and units (SI: m, s, rad; angles named ``_deg`` are degrees):

- **LVLH (Hill) frame** centred on the target: ``x`` radial (away from Earth; R-bar), ``y``
  along-track (V-bar), ``z`` orbit normal. Mean motion ``n = sqrt(mu / a^3)``
  (:func:`mean_motion`, ``mu`` = :data:`MU_EARTH`).
- **Clohessy-Wiltshire equations** for the chaser position ``r = (x, y, z)`` relative to the
  target: ``x'' = 3 n^2 x + 2 n y' + a_x``, ``y'' = -2 n x' + a_y``, ``z'' = -n^2 z + a_z``
  (:func:`cw_accel` is the natural part). Free drift uses the exact state-transition matrix
  (:func:`cw_stm`); the approach applies thrust as an impulse ``a dt`` at the start of each
  step.
- **Target attitude** (:class:`TumblingBody`): torque-free rigid body; Euler's equations
  ``J w' = -w x (J w)`` in the body frame (RK4) and ``R' = R [w]x`` (integrated with the
  exact exponential of each RK4-averaged rate, ``Rotation.from_rotvec``). ``R`` maps body to
  LVLH. Every rotation vector here (attitude, filters, slews, great circles) goes through
  ``scipy.spatial.transform.Rotation``.
- **Camera** on the chaser (:func:`camera_rotation`, :func:`render_corners`), boresight slewed
  onto the target's bearing by a coarse bearing sensor (angles only: no range, no attitude;
  the chaser's own attitude is known from star trackers); ``K`` pinhole (px), 1 frame a step.
  Range, relative position and the target's attitude come from the pose method only. A model
  point's camera coordinates are ``R_cam^T (R X - r)``, so the true pose seen by the pose
  method is ``R_true = R_cam^T R``, ``t_true = -R_cam^T r``.
- **Shadows** (the seed: light lost, dynamic range exceeded): a visible body corner none of
  whose faces is lit by the Sun, or a panel corner whose camera-side face is unlit, is lost
  with probability ``shadow_drop``; **reflections** (thermal blankets, glints): a Poisson
  number of false points with mean ``glints`` per frame, uniform in the target's image box.
- **Estimators.** :class:`AlphaBeta` filters the chaser's relative position and velocity from
  position fixes, :class:`AttitudeFilter` the target's attitude and body rate from attitude
  fixes, on SO(3) and through the model's symmetries; both lock in on consistent fixes and
  gate outliers.
- **Docking geometry.** Ports: :data:`PORT_AXES_BODY`; :func:`facing_port`,
  :func:`docking_attitude_error_deg`, the slew-rate-limited pointing :func:`slew`, the
  great circle :func:`great_circle` and the reference that turns with the target,
  :func:`synchronised_reference`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from agents.skills.evopose_scenes import visible_mask

__all__ = [
    "MU_EARTH",
    "PORT_AXES_BODY",
    "AlphaBeta",
    "AttitudeFilter",
    "TumblingBody",
    "angle_between_deg",
    "camera_rotation",
    "cw_accel",
    "cw_stm",
    "docking_attitude_error_deg",
    "facing_port",
    "great_circle",
    "mean_motion",
    "render_corners",
    "slew",
    "synchronised_reference",
]

MU_EARTH = 3.986004418e14  # m^3 / s^2


# ------------------------------------------------------------------------------ orbit
def mean_motion(altitude_m: float) -> float:
    """Circular-orbit mean motion (rad/s) at ``altitude_m`` above a 6378.137 km Earth."""
    a = 6378137.0 + altitude_m
    return float(np.sqrt(MU_EARTH / a ** 3))


def cw_stm(n: float, dt: float) -> np.ndarray:
    """Exact 6x6 Clohessy-Wiltshire state-transition matrix for state (r, v) over ``dt``."""
    s, c = np.sin(n * dt), np.cos(n * dt)
    return np.array([
        [4 - 3 * c, 0, 0, s / n, 2 * (1 - c) / n, 0],
        [6 * (s - n * dt), 1, 0, -2 * (1 - c) / n, (4 * s - 3 * n * dt) / n, 0],
        [0, 0, c, 0, 0, s / n],
        [3 * n * s, 0, 0, c, 2 * s, 0],
        [-6 * n * (1 - c), 0, 0, -2 * s, 4 * c - 3, 0],
        [0, 0, -n * s, 0, 0, c],
    ])


def cw_accel(r, v, n: float) -> np.ndarray:
    """The CW natural acceleration at (r, v): what thrust must cancel to hold a point."""
    return np.array([3 * n * n * r[0] + 2 * n * v[1], -2 * n * v[0], -n * n * r[2]])


# ------------------------------------------------------------------------------ target
class TumblingBody:
    """Torque-free rigid body: inertia ``J`` (3,) principal moments (kg m^2), body rate ``w``
    (rad/s), attitude ``R`` (body -> LVLH)."""

    def __init__(self, inertia, w0, R0) -> None:
        self.J = np.asarray(inertia, dtype=float)
        if self.J.shape != (3,) or np.any(self.J <= 0):
            raise ValueError(f"inertia must be 3 positive principal moments, got {inertia}")
        self.w = np.asarray(w0, dtype=float).copy()
        self.R = np.asarray(R0, dtype=float).copy()

    def _wdot(self, w):
        return -np.cross(w, self.J * w) / self.J

    def step(self, dt: float) -> None:
        """Advance ``dt`` s: RK4 on Euler's equations, then ``R <- R exp([w_mean dt]x)``
        with ``w_mean`` the mean of the rates at both ends."""
        w = self.w
        k1 = self._wdot(w)
        k2 = self._wdot(w + 0.5 * dt * k1)
        k3 = self._wdot(w + 0.5 * dt * k2)
        k4 = self._wdot(w + dt * k3)
        w_new = w + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        self.R = self.R @ Rotation.from_rotvec(0.5 * (w + w_new) * dt).as_matrix()
        u, _, vt = np.linalg.svd(self.R)  # keep R orthonormal
        self.R = u @ vt
        self.w = w_new

    def energy(self) -> float:
        """Rotational kinetic energy, J."""
        return float(0.5 * np.sum(self.J * self.w ** 2))

    def momentum_lvlh(self) -> np.ndarray:
        """Angular momentum in the (inertial-like) LVLH axes, kg m^2/s."""
        return self.R @ (self.J * self.w)


# ------------------------------------------------------------------------------ camera
def camera_rotation(direction, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Camera-to-LVLH rotation whose boresight (+Z) points along ``direction``."""
    z = np.asarray(direction, dtype=float)
    z = z / np.linalg.norm(z)
    u = np.asarray(up, dtype=float)
    if abs(np.dot(u, z)) > 0.95:
        u = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(u, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


def render_corners(model, R_target, r_chaser, R_cam, K, image_size, sun_lvlh, rng, *,
                   noise_px: float, shadow_drop: float, glints: float):
    """The chaser camera's corner image: ``(points (P, 2) px, labels (P,), R_true, t_true)``.

    ``model`` is an :class:`agents.skills.evopose_scenes.CornerModel` whose first 8 points are
    the body box (``model.faces``) and any further points flat panels in the body x-y plane;
    ``labels`` is the model index of each point, -1 for a reflection (false positive).
    """
    R_true = R_cam.T @ R_target
    t_true = -R_cam.T @ np.asarray(r_chaser, dtype=float)
    vis = visible_mask(model, R_true, t_true, K, image_size)
    # shadows: in the body frame
    sun_b = R_target.T @ np.asarray(sun_lvlh, dtype=float)
    cam_b = R_target.T @ (np.asarray(r_chaser, dtype=float))  # camera position in body axes
    pts = model.points
    body_c = pts[:8].mean(axis=0)
    lit = np.zeros(len(pts), dtype=bool)
    for f in model.faces:
        nrm = pts[list(f)].mean(axis=0) - body_c
        if np.dot(nrm, sun_b) > 0:
            lit[list(f)] = True
    if len(pts) > 8:  # flat panels in the body x-y plane, normal +z
        cam_side = np.sign(cam_b[2] - pts[8:, 2])
        lit[8:] = np.sign(sun_b[2]) == cam_side
    drop = vis & ~lit & (rng.random(len(pts)) < shadow_drop)
    keep = np.flatnonzero(vis & ~drop)
    cam = pts[keep] @ R_true.T + t_true
    uv = (cam @ K.T)[:, :2] / cam[:, 2:3] + rng.standard_normal((len(keep), 2)) * noise_px
    n_g = int(rng.poisson(glints)) if glints > 0 else 0
    allc = pts @ R_true.T + t_true
    front = allc[:, 2] > 1e-3
    if n_g and front.any():
        uv_all = (allc[front] @ K.T)[:, :2] / allc[front, 2:3]
        lo = np.clip(uv_all.min(axis=0), 0, None)
        hi = np.minimum(uv_all.max(axis=0), image_size)
        if np.all(hi > lo):
            g = lo + rng.random((n_g, 2)) * (hi - lo)
        else:
            g = np.zeros((0, 2))
    else:
        g = np.zeros((0, 2))
    points = np.vstack([uv, g])
    labels = np.concatenate([keep, -np.ones(len(g), dtype=int)])
    order = rng.permutation(len(points))
    return points[order], labels[order], R_true, t_true


# ------------------------------------------------------------------------------ estimators
@dataclass
class _LockInGate:
    """The lock-in and gate of both filters: ``max_rejects`` rejections in a row drop the
    estimate (state: ``rejects``, the fixes ``_pending`` a lock-in). A subclass has ``lock``
    and says when a fix continues the pending ones (``_continues``), how the estimate starts
    from them (``_start``), a locked fix's residual (``_residual``), whether it is in the gate
    (``_in_gate``), the update (``_update``) and how the estimate is dropped (``_drop``)."""

    max_rejects: int = field(default=8, kw_only=True)

    def __post_init__(self) -> None:
        self.rejects = 0
        self._pending: list[np.ndarray] = []
        self._drop()

    def offer(self, z, dt: float) -> bool:
        """Take a fix if it passes the lock-in / gate; returns whether it was used."""
        z = np.asarray(z, dtype=float)
        if not self.locked:
            z_b = self._continues(self._pending[-1], z, dt) if self._pending else z
            if z_b is None:  # disagrees with the pending fixes: the lock-in starts over
                self._pending, z_b = [], z
            self._pending.append(z_b)
            if len(self._pending) >= self.lock:
                self._start(self._pending, dt)
                self._pending = []
            return self.locked
        e = self._residual(z)
        if not self._in_gate(e):
            self.rejects += 1
            if self.rejects >= self.max_rejects:
                self._drop()
                self.rejects = 0
                self._pending = [z]
            return False
        self.rejects = 0
        self._update(z, e, dt)
        return True


@dataclass
class AlphaBeta(_LockInGate):
    """Alpha-beta filter of the chaser's relative position ``r`` (m) and velocity ``v`` (m/s)
    from position fixes, with a lock-in and a gate: it starts from ``lock`` consecutive fixes
    that agree within ``gate_rel`` of the range, then rejects fixes farther than
    ``max(gate_m, gate_rel * range)`` from its prediction, and starts over after
    ``max_rejects`` rejections in a row. Update: ``r <- r + alpha e``, ``v <- v + beta e / dt``
    with ``e`` the fix minus the prediction. ``r`` and ``v`` are ``None`` until locked."""

    alpha: float = 0.4
    beta: float = 0.05
    lock: int = 3
    gate_m: float = 2.0
    gate_rel: float = 0.15

    @property
    def locked(self) -> bool:
        return self.r is not None

    def predict(self, dt: float, accel) -> None:
        """``r <- r + v dt``, ``v <- v + accel dt`` (``accel`` in m/s^2)."""
        if self.r is not None:
            self.r = self.r + self.v * dt
            self.v = self.v + np.asarray(accel) * dt

    def correct(self, z, dt: float) -> None:
        """The alpha-beta update on the fix ``z`` (no gate; starts at ``z`` at rest if unlocked)."""
        z = np.asarray(z, dtype=float)
        if self.r is None:
            self.r, self.v = z.copy(), np.zeros(3)
            return
        e = z - self.r
        self.r = self.r + self.alpha * e
        self.v = self.v + self.beta * e / dt

    def _continues(self, prev, z, dt):
        return None if np.linalg.norm(z - prev) > self.gate_rel * np.linalg.norm(z) else z

    def _start(self, pending, dt) -> None:
        self.r = pending[-1].copy()
        self.v = (pending[-1] - pending[0]) / (dt * (len(pending) - 1))

    def _residual(self, z):
        return z - self.r

    def _in_gate(self, e) -> bool:
        return not np.linalg.norm(e) > max(self.gate_m, self.gate_rel * np.linalg.norm(self.r))

    def _update(self, z, e, dt) -> None:
        self.correct(z, dt)

    def _drop(self) -> None:
        self.r = self.v = None


@dataclass
class AttitudeFilter(_LockInGate):
    """Alpha-beta filter of the target's attitude ``R`` (body -> LVLH) and body rate ``w``
    (rad/s) from attitude fixes (the pose method's rotation turned into LVLH), on SO(3).

    Each step predicts ``R <- R exp(w dt)``; a fix ``R_m`` is compared with the prediction as
    the body-frame rotation vector ``e = log(R^T R_m S)``, with ``S`` the model symmetry
    (``symmetries``, (k, 3, 3)) that makes ``|e|`` smallest — a symmetric model's fix is only
    defined up to ``S``, and the prediction picks the branch, so the filter does not flip
    between the equivalent poses. Then ``R <- R exp(alpha e)``, ``w <- w + beta e / dt``.
    Lock-in: ``lock`` consecutive fixes that agree (after symmetry) within ``gate_deg`` plus
    the rotation a ``max_rate_deg_s`` tumble makes between them; the rate starts from the
    first and last of them. Then fixes with ``|e| > gate_deg`` are rejected, and
    ``max_rejects`` rejections in a row start the lock-in over. The target's inertia is
    unknown to the chaser, so the rate is modelled as constant between fixes. ``exp`` and
    ``log`` are ``scipy.spatial.transform.Rotation``'s rotation-vector maps. ``R`` and ``w``
    are ``None`` until locked; ``age`` is the time (s) since the last fix the filter took."""

    symmetries: np.ndarray | None = None
    alpha: float = 0.3
    beta: float = 0.03
    lock: int = 4
    gate_deg: float = 15.0
    max_rate_deg_s: float = 10.0

    def __post_init__(self) -> None:
        self.syms = np.eye(3)[None] if self.symmetries is None else np.asarray(self.symmetries, float)
        self.age = 0.0
        super().__post_init__()

    def _branch(self, R_ref, R_m) -> tuple[np.ndarray, np.ndarray]:
        """The symmetric copy of ``R_m`` nearest ``R_ref`` and its body-frame residual."""
        best, best_e = None, None
        for S in self.syms:
            e = Rotation.from_matrix(R_ref.T @ R_m @ S).as_rotvec()
            if best_e is None or np.linalg.norm(e) < np.linalg.norm(best_e):
                best, best_e = R_m @ S, e
        return best, best_e

    @property
    def locked(self) -> bool:
        return self.R is not None

    def predict(self, dt: float) -> None:
        """Age the last fix by ``dt`` s and turn ``R`` by the estimated rate."""
        self.age += dt
        if self.R is not None:
            self.R = self.R @ Rotation.from_rotvec(self.w * dt).as_matrix()

    def rate_lvlh(self) -> np.ndarray:
        """The estimated angular velocity in LVLH axes (rad/s)."""
        return self.R @ self.w

    def _continues(self, prev, R_m, dt):
        Rb, e = self._branch(prev, R_m)
        return None if np.degrees(np.linalg.norm(e)) > self.gate_deg + self.max_rate_deg_s * dt else Rb

    def _start(self, pending, dt) -> None:
        span = dt * (len(pending) - 1)
        self.R = pending[-1].copy()
        self.w = Rotation.from_matrix(pending[0].T @ pending[-1]).as_rotvec() / span
        self.age = 0.0

    def _residual(self, R_m):
        return self._branch(self.R, R_m)[1]

    def _in_gate(self, e) -> bool:
        return not np.degrees(np.linalg.norm(e)) > self.gate_deg

    def _update(self, R_m, e, dt) -> None:
        self.age = 0.0
        self.R = self.R @ Rotation.from_rotvec(self.alpha * e).as_matrix()
        u, _, vt = np.linalg.svd(self.R)
        self.R = u @ vt
        self.w = self.w + self.beta * e / dt

    def _drop(self) -> None:
        self.R = self.w = None


# ------------------------------------------------------------------------------ docking geometry
#: The docking port's outward axis in the target's body frame. The satellite model is
#: symmetric under 180 deg turns about its body axes, which map +x onto -x, so no image can
#: tell the +x face from the -x face: the target carries a port (grapple fixture) on both,
#: and the chaser docks with the one facing it. Approaching along +-x keeps the solar panels
#: (spanning body y) out of the corridor.
PORT_AXES_BODY = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])


def angle_between_deg(a, b) -> float:
    """Angle (deg) between two non-zero vectors."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    c = float(np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b)))
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def facing_port(R_target, r_chaser, ports_body=PORT_AXES_BODY) -> np.ndarray:
    """The port axis (LVLH unit vector, outward) of the port facing the chaser at ``r_chaser``:
    the one of ``R_target @ ports_body`` with the largest component along ``r_chaser``."""
    axes = np.asarray(ports_body, dtype=float) @ np.asarray(R_target, dtype=float).T
    return axes[int(np.argmax(axes @ np.asarray(r_chaser, dtype=float)))]


def docking_attitude_error_deg(dock_axis, port_axis) -> float:
    """Attitude error (deg) at docking: the angle between the chaser's docking axis (the
    direction its docking mechanism points, LVLH) and the port's *inward* axis
    ``-port_axis``; 0 when the chaser looks straight into the port."""
    return angle_between_deg(dock_axis, -np.asarray(port_axis, dtype=float))


def _turn_axis(a, g) -> np.ndarray:
    """Unit axis turning unit vector ``a`` toward ``g`` (any perpendicular one when opposite)."""
    k = np.cross(a, g)
    nk = float(np.linalg.norm(k))
    if nk < 1e-12:
        k = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        nk = float(np.linalg.norm(k))
    return k / nk


def slew(axis, goal, max_angle: float) -> np.ndarray:
    """Turn the unit vector ``axis`` toward ``goal`` along the great circle by at most
    ``max_angle`` rad (the chaser's attitude control: a slew-rate limit)."""
    a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    g = np.asarray(goal, dtype=float) / np.linalg.norm(goal)
    th = float(np.arccos(np.clip(np.dot(a, g), -1.0, 1.0)))
    if th <= max_angle or th < 1e-12:
        return g
    return Rotation.from_rotvec(_turn_axis(a, g) * max_angle).as_matrix() @ a


def great_circle(u0, g, angle: float) -> tuple[np.ndarray, np.ndarray]:
    """The unit vector ``angle`` rad from ``u0`` toward ``g`` on their great circle (``g``
    once past it) and the unit tangent of the motion there (zero once at ``g``)."""
    u0 = np.asarray(u0, dtype=float) / np.linalg.norm(u0)
    g = np.asarray(g, dtype=float) / np.linalg.norm(g)
    th = float(np.arccos(np.clip(np.dot(u0, g), -1.0, 1.0)))
    if angle >= th or th < 1e-9:
        return g, np.zeros(3)
    k = _turn_axis(u0, g)
    u = Rotation.from_rotvec(k * angle).as_matrix() @ u0
    return u, np.cross(k, u)


def synchronised_reference(d: float, d_dot: float, d_ddot: float, R, w_lvlh, u_body,
                           u_body_dot=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Reference position, velocity and acceleration (LVLH) of the point at distance ``d``
    (rate ``d_dot``, acceleration ``d_ddot``) from the target centre along the body-fixed
    direction ``u_body`` (moving in the body frame at ``u_body_dot``), for a target at
    attitude ``R`` turning at ``w_lvlh``: the point rotates with the target. The target's
    angular acceleration is neglected (unknown inertia)."""
    u = R @ np.asarray(u_body, dtype=float)
    ub = np.zeros(3) if u_body_dot is None else R @ np.asarray(u_body_dot, dtype=float)
    w = np.asarray(w_lvlh, dtype=float)
    du = np.cross(w, u) + ub
    ddu = np.cross(w, np.cross(w, u)) + 2.0 * np.cross(w, ub)
    return d * u, d_dot * u + d * du, d_ddot * u + 2.0 * d_dot * du + d * ddu
