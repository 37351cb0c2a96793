"""Rough ground: a deterministic heightfield (pybullet ``GEOM_HEIGHTFIELD``) for modular bodies.

:class:`RoughTerrain` holds the parameters, in metres; :func:`terrain_heights` turns them into a
height grid (a pure function of the parameters and the seed) and :func:`add_heightfield` builds
it as one static body in a pybullet client and returns the body id. A
:class:`modules.phenotype.World` built with ``terrain=RoughTerrain(...)`` stands on it instead of
its flat plane; :func:`height_at` reads the grid's height under any point (bilinear, the way
Bullet triangulates a cell closely enough for placing bodies and for tests).

The ground (choices; the seeds are silent on terrain):

- *Smoothed random bumps.* White Gaussian noise on the grid (``numpy.random.default_rng(seed)``)
  is smoothed by a Gaussian filter of standard deviation ``correlation_m`` (the bumps' typical
  half-width; ``scipy.ndimage.gaussian_filter``, wrapping at the edges), its mean removed, and
  scaled so that the heights' root-mean-square is exactly ``rms_m``. Default 2 cm RMS bumps
  about one module (10 cm) wide: a step of a few centimetres under a 10 cm module, rough for a
  body of that scale and never a wall.
- *A flat start pad.* Heights inside ``pad_radius_m`` of ``pad_center`` are 0 (the level of the
  flat plane), blending to full roughness over the next ``correlation_m`` by a smooth (cosine)
  ramp, so a body built at the pad centre rests as on flat ground (measured: under 1 mm lower,
  Bullet's triangle contacts against its plane's), and its settling (:func:`modules.simulate`'s
  first ``settle`` seconds) is not a fall onto a bump.
- *Placement.* The grid covers a ``size_m`` square centred at ``center`` (its cells ``cell_m``
  wide, rows along x, columns along y); Bullet centres a heightfield vertically between its
  lowest and highest sample, so the body is placed at z = (min + max) / 2 and the heights are
  world z (height 0 = the flat plane's level). Beyond the grid there is no ground: size it to
  cover the walk (the default 8 m square covers any rollout of a few seconds).
- Friction: ``lateralFriction`` as the world's (1.0 by default, as on flat ground).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from common.checks import point2, positive

__all__ = ["RoughTerrain", "terrain_heights", "add_heightfield", "height_at"]


@dataclass(frozen=True)
class RoughTerrain:
    """Parameters of a rough ground (metres; see module docstring).

    size_m: side of the square it covers; cell_m: grid spacing; rms_m: root-mean-square height
    of the bumps (0 = flat heightfield); correlation_m: smoothing length (bump half-width);
    seed: the noise seed; pad_radius_m: radius of the flat start pad (0 = none) at
    ``pad_center`` (x, y); center: (x, y) of the grid's centre.
    """

    size_m: float = 8.0
    cell_m: float = 0.05
    rms_m: float = 0.02
    correlation_m: float = 0.1
    seed: int = 0
    pad_radius_m: float = 0.35
    pad_center: tuple[float, float] = (0.0, 0.0)
    center: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        for what in ("size_m", "cell_m", "rms_m", "correlation_m", "pad_radius_m"):
            object.__setattr__(self, what, positive(f"rough terrain {what}", getattr(self, what),
                                                    zero=what in ("rms_m", "pad_radius_m"), unit="m"))
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ValueError(f"rough terrain seed must be an integer >= 0, got {self.seed!r}")
        if self.size_m < 2 * self.cell_m:
            raise ValueError(f"rough terrain size_m ({self.size_m}) must be at least two cells "
                             f"(cell_m = {self.cell_m})")
        if self.n > 2049:
            raise ValueError(f"rough terrain of {self.n} x {self.n} samples is too fine "
                             f"(size_m / cell_m + 1 must be <= 2049)")
        for what in ("pad_center", "center"):
            object.__setattr__(self, what, point2(f"rough terrain {what}", getattr(self, what)))

    @property
    def n(self) -> int:
        """Samples per side of the grid (``round(size_m / cell_m) + 1``)."""
        return int(round(self.size_m / self.cell_m)) + 1

    def axes(self) -> tuple[np.ndarray, np.ndarray]:
        """x and y coordinates (m) of the grid's samples, (n,) each."""
        off = (np.arange(self.n) - (self.n - 1) / 2) * self.cell_m
        return self.center[0] + off, self.center[1] + off


def terrain_heights(spec: RoughTerrain) -> np.ndarray:
    """Height grid (m) of ``spec``: ``(n, n)`` array, ``h[i, j]`` at ``(x_i, y_j)`` of
    :meth:`RoughTerrain.axes`. Deterministic for the parameters and the seed; RMS height
    ``rms_m`` before the start pad is cut in (module docstring)."""
    from scipy.ndimage import gaussian_filter

    n = spec.n
    if spec.rms_m == 0:
        return np.zeros((n, n))
    noise = np.random.default_rng(spec.seed).standard_normal((n, n))
    h = gaussian_filter(noise, sigma=spec.correlation_m / spec.cell_m, mode="wrap")
    h -= h.mean()
    rms = float(np.sqrt(np.mean(h * h)))
    h *= spec.rms_m / rms if rms > 0 else 0.0
    if spec.pad_radius_m > 0:
        x, y = spec.axes()
        r = np.hypot(x[:, None] - spec.pad_center[0], y[None, :] - spec.pad_center[1])
        u = np.clip((r - spec.pad_radius_m) / spec.correlation_m, 0.0, 1.0)
        h *= 0.5 - 0.5 * np.cos(np.pi * u)                   # 0 on the pad, 1 beyond the ramp
    return h


def add_heightfield(client: int, spec: RoughTerrain, *, friction: float = 1.0,
                    heights: np.ndarray | None = None,
                    rgba: tuple[float, float, float, float] = (0.5, 0.45, 0.35, 1.0)) -> int:
    """Build ``spec``'s ground (``heights`` if given, else :func:`terrain_heights`) as one static
    ``GEOM_HEIGHTFIELD`` body in pybullet client ``client`` with lateral friction ``friction``;
    heights are world z (m). Returns the body id."""
    import pybullet as pb

    h = terrain_heights(spec) if heights is None else np.asarray(heights, dtype=float)
    n = spec.n
    if h.shape != (n, n) or not np.all(np.isfinite(h)):
        raise ValueError(f"heights must be a finite ({n}, {n}) grid for this terrain, got shape {h.shape}")
    shape = pb.createCollisionShape(pb.GEOM_HEIGHTFIELD, meshScale=[spec.cell_m, spec.cell_m, 1.0],
                                    heightfieldData=h.ravel(order="F").tolist(),    # data[i + j * rows]
                                    numHeightfieldRows=n, numHeightfieldColumns=n,
                                    physicsClientId=client)
    if shape < 0:
        raise RuntimeError("pybullet could not create the heightfield shape")
    z = 0.5 * (float(h.min()) + float(h.max()))             # Bullet centres it between min and max
    body = pb.createMultiBody(0, shape, -1, [spec.center[0], spec.center[1], z], physicsClientId=client)
    if body < 0:
        raise RuntimeError("pybullet could not create the heightfield body")
    pb.changeDynamics(body, -1, lateralFriction=float(friction), physicsClientId=client)
    pb.changeVisualShape(body, -1, rgbaColor=list(rgba), physicsClientId=client)
    return body


def height_at(spec: RoughTerrain, x, y, heights: np.ndarray | None = None) -> np.ndarray:
    """Ground height (m) of ``spec`` under points ``(x, y)`` (m, broadcast), bilinear in the
    grid; points off the grid read the nearest edge sample."""
    h = terrain_heights(spec) if heights is None else np.asarray(heights, dtype=float)
    n = spec.n
    fx = np.clip((np.asarray(x, dtype=float) - spec.center[0]) / spec.cell_m + (n - 1) / 2, 0, n - 1)
    fy = np.clip((np.asarray(y, dtype=float) - spec.center[1]) / spec.cell_m + (n - 1) / 2, 0, n - 1)
    i0 = np.minimum(np.floor(fx).astype(int), n - 2)
    j0 = np.minimum(np.floor(fy).astype(int), n - 2)
    a, b = fx - i0, fy - j0
    return ((1 - a) * (1 - b) * h[i0, j0] + a * (1 - b) * h[i0 + 1, j0]
            + (1 - a) * b * h[i0, j0 + 1] + a * b * h[i0 + 1, j0 + 1])
