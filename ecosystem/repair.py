"""Self-repair: fault injection, detection and re-learning (EvoSphere feature 5: robots
"detect, identify and then recover from certain types of failures").

- *Faults* (:func:`draw_fault`): a joint locks (one DOF of a joint module is held still by its
  motor, whatever the brain commands) or a leaf module detaches (the body is rebuilt without it
  where it stands; the module goes back to the organ bank, since the closed ecosystem recycles
  it). A fault is drawn for a healthy robot with probability ``rate * dt`` per tick.
- *Detection* (:func:`motion_mismatch`): every ``window`` s a robot compares its motion with
  what its brain expects — the speed and joint tracking error it measured on its healthy body
  in its first window after release (or after its last repair). A fault is detected when the
  speed EMA drops below ``speed_ratio`` x the expected speed (and by more than
  :data:`SPEED_SLACK`, so that the noise of a robot that hardly moves is no alarm), or the tracking error EMA exceeds
  ``1.5 x expected + 0.02`` rad (a locked joint does not follow its targets), at two checks in
  a row (a single window of mismatch is only a suspicion: robots bump into walls and each
  other). The detector does not know whether a fault was injected: a robot stuck against a wall can raise a false alarm,
  logged as a repair with ``fault = "none"``.
- *Re-learning* (:func:`relearn`): a school "move" stage (:func:`ecosystem.school.learn_stage`)
  of ``faults.generations`` generations on the body it still has, with its locked joints locked
  in the sandbox too.

The log records the speed before the fault, after it (at detection) and after repair (one
window after re-learning), all world speeds in m/s.
"""

from __future__ import annotations

import numpy as np

from ecosystem.control import dof_keys
from ecosystem.school import StageReport, learn_stage
from ecosystem.settings import FaultSettings, SchoolSettings
from modules.genome import Genome, layout

__all__ = ["draw_fault", "detach", "motion_mismatch", "relearn", "TRACK_SLACK", "SPEED_SLACK"]

TRACK_SLACK = 0.02   # rad
SPEED_SLACK = 0.02   # m/s: a speed drop smaller than this is noise, not a fault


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


def motion_mismatch(speed: float, track: float, expected_speed: float, expected_track: float,
                    cfg: FaultSettings) -> bool:
    """Whether the motion no longer matches what the brain expects (see the module
    docstring)."""
    slow = speed < cfg.speed_ratio * expected_speed and expected_speed - speed > SPEED_SLACK
    lagging = track > 1.5 * expected_track + TRACK_SLACK
    return bool(slow or lagging)


def relearn(body: Genome, locked: set, school: SchoolSettings, cfg: FaultSettings,
            rng: np.random.Generator, *, substeps: int,
            physics=None) -> tuple[Genome, StageReport]:
    """Re-learn to move with what is left; returns the new body genome and the report."""
    return learn_stage(body, "move", school, rng, substeps=substeps,
                       generations=cfg.generations, locked=locked, physics=physics)
