"""3-D pictures of a genome's body: pybullet's TinyRenderer, headless (DIRECT client).

:func:`render_body` builds the body with :func:`modules.phenotype.build` in a
:class:`modules.phenotype.World` (the flat ground plane, the fixed physics settings), lets it
settle under gravity with its joints held at zero (the velocity motors :func:`build` sets up),
and takes one picture with ``pb.getCameraImage(..., renderer=pb.ER_TINY_RENDERER)``: a camera
orbiting the settled body's bounding-box centre at ``yaw``/``pitch`` (degrees, pybullet's
``computeViewMatrixFromYawPitchRoll`` convention), a directional light and its shadow on the
ground. Module colours are the module types' own (:mod:`modules.parts`: gold head, blue joint,
red brick).

Choices:

- **Framing.** Unless ``distance`` is given, the camera distance is chosen so the body's
  bounding sphere (settled AABB) fills about 90 % of the smaller image side, with a floor so a
  two-module body is not drawn huge; bodies of different sizes are therefore drawn at
  different scales. Pass one ``distance`` to compare sizes on the same scale.
- **Determinism.** The world is reset before building, physics is deterministic and
  TinyRenderer is a software rasteriser, so the same genome and arguments give the same image
  (tested), whether a fresh world is used or ``world=`` passes one to reuse (a reused world is
  reset first, so earlier bodies leave no trace; reusing saves the ~0.1 s of a new client).
- **Mask.** ``with_mask=True`` also returns the body's pixels (TinyRenderer's segmentation
  mask: pixels whose object is the body), for tests and compositing.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as pb

from modules.genome import Genome
from modules.phenotype import World, build

__all__ = ["render_body"]


def render_body(genome: Genome, size: tuple[int, int] = (160, 120), *, yaw: float = 35.0,
                pitch: float = -30.0, distance: float | None = None, fov: float = 50.0,
                light_direction: tuple[float, float, float] = (0.6, 0.8, 1.6),
                settle_s: float = 0.5, shadow: bool = True, world: World | None = None,
                with_mask: bool = False):
    """A picture of ``genome``'s body: ``(H, W, 3)`` uint8 RGB with ``size = (W, H)``.

    ``yaw``/``pitch`` (degrees) orient the camera around the body's centre; ``distance`` (m)
    overrides the automatic framing; ``light_direction`` points from the scene towards the
    light; ``settle_s`` (simulated s) lets the body come to rest first (0 renders the rest
    pose as built). ``world``: a :class:`World` to reuse (it is reset, and left with the body
    in it); by default a fresh one is opened and closed. With ``with_mask=True`` returns
    ``(rgb, mask)``, ``mask`` a ``(H, W)`` bool array of the body's pixels."""
    if not isinstance(genome, Genome):
        raise TypeError(f"render_body takes a modules.Genome, got {type(genome).__name__}")
    w, h = (int(v) for v in size)
    if w < 8 or h < 8:
        raise ValueError(f"size must be at least (8, 8) pixels, got {size!r}")
    if settle_s < 0:
        raise ValueError(f"settle_s must be >= 0, got {settle_s!r}")
    own = world is None
    wd = World() if own else world
    try:
        wd.reset()
        robot = build(genome, wd)
        c = wd.client
        wd.step(int(round(settle_s / wd.time_step)))
        lo, hi = _aabb(robot.body, robot.links, c)
        centre = (lo + hi) / 2
        if distance is None:
            radius = max(0.5 * float(np.linalg.norm(hi - lo)), 0.12)
            half = math.radians(fov) / 2 * (min(w, h) / h)    # half-angle of the smaller side
            distance = radius / math.sin(half) / 0.9
        view = pb.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=centre.tolist(), distance=float(distance), yaw=float(yaw),
            pitch=float(pitch), roll=0.0, upAxisIndex=2)
        proj = pb.computeProjectionMatrixFOV(fov=float(fov), aspect=w / h, nearVal=0.02,
                                             farVal=20.0)
        _, _, rgba, _, seg = pb.getCameraImage(
            w, h, view, proj, renderer=pb.ER_TINY_RENDERER,
            lightDirection=[float(v) for v in light_direction], shadow=int(bool(shadow)),
            lightAmbientCoeff=0.55, lightDiffuseCoeff=0.5, lightSpecularCoeff=0.05,
            physicsClientId=c)
        rgb = np.ascontiguousarray(np.asarray(rgba, dtype=np.uint8).reshape(h, w, 4)[:, :, :3])
        if not with_mask:
            return rgb
        seg = np.asarray(seg, dtype=np.int64).reshape(h, w)
        # the segmentation value is body + (link + 1) << 24 for links; the body id in low bits
        mask = (seg >= 0) & ((seg & ((1 << 24) - 1)) == robot.body)
        return rgb, mask
    finally:
        if own:
            wd.close()


def _aabb(body: int, links: int, client: int) -> tuple[np.ndarray, np.ndarray]:
    """The axis-aligned bounding box of every link of ``body`` (m)."""
    boxes = [pb.getAABB(body, link, physicsClientId=client) for link in range(-1, links)]
    lo = np.min([b[0] for b in boxes], axis=0)
    hi = np.max([b[1] for b in boxes], axis=0)
    return np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
