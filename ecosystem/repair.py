"""Self-repair: fault injection, detection and re-learning (EvoSphere feature 5: robots
"detect, identify and then recover from certain types of failures").

- *Faults* (:func:`draw_fault`): a joint locks (one DOF of a joint module is held still by its
  motor, whatever the brain commands) or a leaf module detaches (the body is rebuilt without it
  where it stands; the module goes back to the organ bank, since the closed ecosystem recycles
  it). A fault is drawn with probability ``rate * dt`` per tick for a robot that carries no
  fault and has been out of school for one window (the world's fault process does not depend on
  what the detector knows).

- *Detection* uses only what the robot can sense of itself (choice): its head's motion (the
  speed EMA of :mod:`ecosystem.individual`), its joint encoders and the targets its brain sent,
  its two head range sensors (:func:`modules.phenotype.read_ranges`) and *touch*: the contact
  points of its own links with other bodies (pybullet's contact points, taken as a tactile skin
  on every module). It does not know where the walls are, where the others are, or whether a
  fault was injected. Every ``window`` s a robot summarises its last window
  (:class:`Window`) and :func:`assess` judges it:

  * **obstructed** — for more than ``obstructed_share`` of the window's ticks a link touched
    something sideways (a contact normal within 45 degrees of horizontal: a wall, an obstacle,
    a post, another robot; the floor and the tops of rubble tiles push up and do not count) or a
    range sensor saw something standing within ``clearance`` m (:func:`obstacle_ahead`: a ray
    on the robot's own body or on an upward surface is masked). A robot stopped by a wall or a
    neighbour is obstructed, so its slowness says nothing about its body;
  * **stuck joint** — a DOF whose commanded target swung by more than ``track_error`` rad
    over the window while its encoder moved less than :data:`STILL` rad: the joint does not
    follow its targets at all (a locked joint; a limb pressed against a wall gives way when the
    gait reverses, so this holds obstructed or not). DOF the robot already knows are locked (its
    diagnosis at its last repair) are left out;
  * **slow in free space** — a free (not obstructed) window whose speed is below
    ``speed_ratio`` x the robot's *free-space expectation* and by more than
    :data:`SPEED_SLACK` (a robot that hardly moves cannot lose much). The expectation (and the
    expected tracking error) is an EMA, weight ``learn_rate``, of the speeds of the robot's
    *healthy free* windows only (its own experience of its body in free space): obstructed
    windows and suspicious windows never enter it; it is forgotten at a repair (the brain
    changed) and learnt again from the next free windows;
  * otherwise **healthy** (when free) or **no verdict** (obstructed).

  A fault is declared after ``confirm`` abnormal (stuck or free-and-slow) windows in a row;
  obstructed windows between them neither confirm nor clear the suspicion, a healthy free
  window clears it. The detector can still be wrong (a robot flipped on its back is slow in
  free space); such a repair is logged with ``fault = "none"`` and counted as a false alarm.

- *Re-learning* (:func:`relearn`): a school "move" stage (:func:`ecosystem.school.learn_stage`)
  of ``faults.generations`` generations on the body it still has, with its locked joints locked
  in the sandbox too (re-learning is also the diagnosis: afterwards the robot knows which of its
  joints are locked).

- *Figures* (:func:`repair_figures`): ``repair_precision`` = repairs started on a robot that
  carried an undetected injected fault / repairs started; ``repair_recall`` = injected faults
  detected (a repair started while the robot carried them) / faults injected; None where the
  denominator is 0. A fault on a robot that dies (or a run that ends) before detection counts
  as missed.

The log records the speed before the fault, after it (at detection) and after repair (one
window after re-learning), all world speeds in m/s.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pybullet as pb

from ecosystem.control import dof_keys
from ecosystem.school import StageReport, learn_stage
from ecosystem.settings import FaultSettings, SchoolSettings
from modules.genome import Genome, layout
from modules.parts import HEAD
from modules.phenotype import head_poses

__all__ = ["draw_fault", "detach", "motion_mismatch", "relearn", "senses", "touching",
           "obstacle_ahead", "Window", "assess", "Verdict", "learn", "learn_up", "repair_figures",
           "TRACK_SLACK", "SPEED_SLACK", "STILL", "SIDEWAYS", "UPRIGHT", "ARM_WINDOWS"]

TRACK_SLACK = 0.02   # rad
SPEED_SLACK = 0.02   # m/s: a speed drop smaller than this is noise, not a fault
STILL = 0.01         # rad: an encoder that moved less than this over a window did not move
SIDEWAYS = 0.7       # |normal z| below this: a contact pushes sideways (not the floor)
UPRIGHT = 0.7        # cos 45 deg: a window whose head posture is further from the expected is
                     # not comparable with the expectation (the robot fell over, or got up)
ARM_WINDOWS = 2      # healthy free windows learnt before slowness is judged


def draw_fault(body: Genome, locked: set, rng: np.random.Generator,
               cfg: FaultSettings) -> dict | None:
    """A fault for a robot with ``body`` and ``locked`` DOF: ``{"kind": "lock", "dof": [path,
    k]}`` or ``{"kind": "detach", "path": path}``; None when the body has nothing to break."""
    free = [k for k in dof_keys(body) if k not in locked]
    leaves = [p.path for p in layout(body) if p.parent is not None and not p.node.children]
    kind = "lock" if rng.random() < cfg.p_lock else "detach"
    if kind == "lock" and not free:
        kind = "detach"
    if kind == "detach" and not leaves:
        kind = "lock" if free else None
    if kind is None:
        return None
    if kind == "lock":
        path, k = free[int(rng.integers(len(free)))]
        return {"kind": "lock", "dof": [path, int(k)]}
    return {"kind": "detach", "path": leaves[int(rng.integers(len(leaves)))]}


def detach(body: Genome, path: str) -> tuple[Genome, str]:
    """``body`` without the leaf module at ``path``; also returns the module's type."""
    out = body.copy()
    nodes = {p.path: p for p in layout(out)}
    if path not in nodes or nodes[path].parent is None:
        raise ValueError(f"no detachable module at {path!r}")
    p = nodes[path]
    if p.node.children:
        raise ValueError(f"module {path!r} is not a leaf")
    del nodes[p.parent].node.children[p.face]
    return out, p.node.type


def senses(robots: list, client: int, clearance: float,
           poses: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """What the detector senses of ``robots`` this tick: whether each is obstructed (it
    touches something sideways, :func:`touching`, or sees something within ``clearance`` m,
    :func:`obstacle_ahead`) ``(N,)``, and its head's up vector ``(N, 3)`` (its inclinometer).
    ``poses``: the heads' :func:`modules.phenotype.head_poses` now, when already read."""
    if not robots:
        return np.zeros(0, dtype=bool), np.zeros((0, 3))
    pos, rot = poses if poses is not None else head_poses(robots)
    blocked = (touching([r.body for r in robots], client)
               | obstacle_ahead(robots, client, clearance, (pos, rot)))
    return blocked, rot[:, :, 2].copy()


def obstacle_ahead(robots: list, client: int, clearance: float,
                   poses: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Per robot, whether a head range sensor (the rays of
    :func:`modules.phenotype.read_ranges`) sees an obstacle within ``clearance`` m. A ray that
    hits the robot's own body (a module in front of its head) is masked — the robot knows its
    own shape — and so is one that meets a surface facing up (the floor, seen by a tilted
    head, or a tile's top): only something standing in the way is an obstacle."""
    out = np.zeros(len(robots), dtype=bool)
    if not robots or clearance <= 0:
        return out
    pos, rot = poses if poses is not None else head_poses(robots)
    dirs = np.einsum("nij,sj->nsi", rot, _DIRS)
    start = pos[:, None, :] + dirs * (HEAD.size / 2 + 0.002)
    end = start + dirs * clearance
    hits = pb.rayTestBatch(start.reshape(-1, 3).tolist(), end.reshape(-1, 3).tolist(),
                           physicsClientId=client)
    ns = len(_DIRS)
    for j, h in enumerate(hits):
        i = j // ns
        if h[0] >= 0 and h[0] != robots[i].body and abs(h[4][2]) < SIDEWAYS:
            out[i] = True
    return out


_DIRS = np.array([[np.cos(a), np.sin(a), 0.0] for a in HEAD.sensor_angles])


def touching(bodies: list[int], client: int) -> np.ndarray:
    """Per body, whether any of its links touches another body sideways (a contact normal
    with ``|n_z| <`` :data:`SIDEWAYS`) after the last physics step: the robot's sense of touch."""
    out = np.zeros(len(bodies), dtype=bool)
    for i, b in enumerate(bodies):
        for c in pb.getContactPoints(bodyA=b, physicsClientId=client):
            if c[2] != b and abs(c[7][2]) < SIDEWAYS:
                out[i] = True
                break
    return out


@dataclass
class Window:
    """What a robot gathered over its current detection window: ticks, ticks obstructed
    (:func:`senses`), the sums of its speed EMA (m/s), tracking error EMA (rad) and head up
    vector, and per DOF (``keys``, in build order) the lowest and highest encoder angle and
    commanded target (rad)."""

    keys: list = field(default_factory=list)
    ticks: int = 0
    blocked: int = 0
    speed_sum: float = 0.0
    track_sum: float = 0.0
    up_sum: np.ndarray = field(default_factory=lambda: np.zeros(3))
    q_lo: np.ndarray = field(default_factory=lambda: np.zeros(0))
    q_hi: np.ndarray = field(default_factory=lambda: np.zeros(0))
    t_lo: np.ndarray = field(default_factory=lambda: np.zeros(0))
    t_hi: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def add(self, keys: list, q: np.ndarray, target: np.ndarray, blocked: bool, speed: float,
            track: float, up: np.ndarray) -> None:
        """One tick: encoder angles ``q`` and targets ``target`` of the DOF ``keys``, whether
        obstructed, speed and tracking error EMAs, head up vector. A body whose DOF changed (a
        module fell off, a new body) starts the window's joint figures afresh."""
        keys = [tuple(k) for k in keys]
        if keys != self.keys:
            self.keys = keys
            self.q_lo, self.q_hi = q.astype(float), q.astype(float)
            self.t_lo, self.t_hi = target.astype(float), target.astype(float)
        else:
            np.minimum(self.q_lo, q, out=self.q_lo)
            np.maximum(self.q_hi, q, out=self.q_hi)
            np.minimum(self.t_lo, target, out=self.t_lo)
            np.maximum(self.t_hi, target, out=self.t_hi)
        self.ticks += 1
        self.blocked += int(blocked)
        self.speed_sum += float(speed)
        self.track_sum += float(track)
        self.up_sum = self.up_sum + np.asarray(up, dtype=float)

    @property
    def blocked_share(self) -> float:
        return self.blocked / self.ticks if self.ticks else 1.0

    @property
    def speed(self) -> float:
        """Mean speed over the window, m/s."""
        return self.speed_sum / self.ticks if self.ticks else 0.0

    @property
    def track(self) -> float:
        """Mean tracking error over the window, rad."""
        return self.track_sum / self.ticks if self.ticks else 0.0

    @property
    def up(self) -> np.ndarray:
        """Mean head up vector (unit; zeros before the first tick): the window's posture."""
        n = float(np.linalg.norm(self.up_sum))
        return self.up_sum / n if n > 0 else np.zeros(3)

    def stuck(self, swing: float, known: set) -> list[tuple[str, int]]:
        """DOF (not in ``known``) commanded through more than ``swing`` rad that did not move."""
        if not self.ticks:
            return []
        moved = self.q_hi - self.q_lo
        asked = self.t_hi - self.t_lo
        return [k for j, k in enumerate(self.keys)
                if asked[j] > swing and moved[j] < STILL and k not in known]

    def to_state(self) -> dict:
        return {"keys": [list(k) for k in self.keys], "ticks": self.ticks,
                "blocked": self.blocked, "speed_sum": self.speed_sum,
                "track_sum": self.track_sum, "up_sum": self.up_sum.tolist(),
                "q_lo": self.q_lo.tolist(), "q_hi": self.q_hi.tolist(),
                "t_lo": self.t_lo.tolist(), "t_hi": self.t_hi.tolist()}

    @classmethod
    def from_state(cls, d: dict | None) -> "Window":
        if not d:
            return cls()
        a = {k: np.asarray(d[k], dtype=float) for k in ("q_lo", "q_hi", "t_lo", "t_hi", "up_sum")}
        return cls(keys=[(str(p), int(k)) for p, k in d["keys"]], ticks=int(d["ticks"]),
                   blocked=int(d["blocked"]), speed_sum=float(d["speed_sum"]),
                   track_sum=float(d["track_sum"]), **a)


def motion_mismatch(speed: float, track: float, expected_speed: float, expected_track: float,
                    cfg: FaultSettings) -> bool:
    """Whether a *free-space* window's motion no longer matches the robot's free-space
    expectation: slower than ``speed_ratio`` x expected (and by more than
    :data:`SPEED_SLACK`), or a tracking error above ``1.5 x expected +`` :data:`TRACK_SLACK`."""
    slow = speed < cfg.speed_ratio * expected_speed and expected_speed - speed > SPEED_SLACK
    lagging = track > 1.5 * expected_track + TRACK_SLACK
    return bool(slow or lagging)


@dataclass
class Verdict:
    """:func:`assess`'s judgement of one window: ``state`` is ``"abnormal"`` (evidence of a
    fault), ``"healthy"`` (free, upright as expected and not slow: learn from it) or
    ``"obstructed"`` (no verdict: obstructed, or the posture changed); ``free``, ``slow``,
    ``tipped`` and ``stuck`` (DOF keys) say why."""

    state: str
    free: bool
    slow: bool
    stuck: list
    tipped: bool = False


def assess(win: Window, expected_speed: float | None, expected_track: float | None,
           expected_up, learnt: int, known_locked: set, cfg: FaultSettings) -> Verdict:
    """Judge one window (see the module docstring) against the robot's free-space
    expectation (speed m/s, tracking error rad, head up vector) learnt from ``learnt``
    healthy free windows, leaving out the DOF in ``known_locked``."""
    free = win.blocked_share <= cfg.obstructed_share
    tipped = bool(expected_up is not None
                  and float(win.up @ np.asarray(expected_up, dtype=float)) < UPRIGHT)
    stuck = win.stuck(cfg.track_error, known_locked)
    slow = bool(free and not tipped and learnt >= ARM_WINDOWS
                and motion_mismatch(win.speed, win.track, expected_speed, expected_track, cfg))
    if stuck or slow:
        return Verdict("abnormal", free, slow, stuck, tipped)
    return Verdict("healthy" if free and not tipped else "obstructed", free, slow, stuck, tipped)


def learn(expected: float | None, value: float, rate: float) -> float:
    """The expectation after one more healthy free window (the first one sets it)."""
    return float(value) if expected is None else float(expected + rate * (value - expected))


def learn_up(expected, up: np.ndarray, rate: float) -> list[float]:
    """The expected head up vector (unit) after one more healthy free window."""
    u = np.asarray(up, dtype=float)
    if expected is not None:
        e = np.asarray(expected, dtype=float)
        u = e + rate * (u - e)
    n = float(np.linalg.norm(u))
    return (u / n if n > 0 else u).tolist()


def repair_figures(counts: dict) -> dict:
    """Precision and recall of the detector from an ecosystem's counts (see the module
    docstring): ``repairs`` started, ``faults`` injected, ``faults_detected``."""
    repairs = int(counts.get("repairs", 0))
    faults = int(counts.get("faults", 0))
    detected = int(counts.get("faults_detected", 0))
    return {"repair_precision": detected / repairs if repairs else None,
            "repair_recall": detected / faults if faults else None,
            "false_alarms": repairs - detected, "faults_injected": faults,
            "faults_detected": detected, "repairs_started": repairs}


def relearn(body: Genome, locked: set, school: SchoolSettings, cfg: FaultSettings,
            rng: np.random.Generator, *, substeps: int,
            physics=None) -> tuple[Genome, StageReport]:
    """Re-learn to move with what is left; returns the new body genome and the report."""
    return learn_stage(body, "move", school, rng, substeps=substeps,
                       generations=cfg.generations, locked=locked, physics=physics)
