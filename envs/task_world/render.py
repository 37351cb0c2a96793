"""Headless rendering of a :class:`~envs.task_world.world.TaskWorld` to RGB frames, and GIFs.

Drawn with PIL (no display needed): covered cells light green, rough terrain tan, obstacles
grey, the drop zone (and objects' own delivery zones) yellow, victims red (green once found),
objects brown (large = heavier than the lightest robot's payload; objects not yet released are
not drawn), robots as coloured discs with a heading tick and their range rays.
"""

from __future__ import annotations


import numpy as np
from PIL import Image, ImageDraw

from envs.media import save_gif

__all__ = ["render_frame", "save_gif", "ROBOT_COLOURS"]

ROBOT_COLOURS = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
                 (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207)]


def render_frame(world, px_per_m: float = 12.0, rays: bool = True) -> np.ndarray:
    """An ``(H, W, 3)`` uint8 image of the world now (y axis up)."""
    spec = world.spec
    W = int(round(spec.width * px_per_m))
    H = int(round(spec.height * px_per_m))
    g = world.grid
    base = np.full((g.ny, g.nx, 3), 255, np.uint8)
    base[g.covered & g.free] = (200, 235, 200)
    base[~g.free] = (150, 150, 150)
    img = Image.fromarray(base[::-1]).resize((W, H), Image.NEAREST)
    d = ImageDraw.Draw(img)

    def P(xy):
        return (float(xy[0] * px_per_m), float(H - xy[1] * px_per_m))

    for o in spec.rough:
        d.polygon([P(v) for v in o], fill=(222, 196, 150), outline=(160, 110, 60))
    zones = {tuple(z) for z in world.obj_zone} if len(spec.object_zones) else {tuple(spec.drop_zone)}
    for x0, y0, x1, y1 in sorted(zones):
        d.rectangle([P((x0, y1)), P((x1, y0))], outline=(200, 170, 0), fill=(255, 240, 150))
    for o in spec.obstacles:
        d.polygon([P(v) for v in o], fill=(110, 110, 110))
    for k, v in enumerate(world.victims):
        c = (40, 170, 40) if world.found[k] else (220, 30, 30)
        x, y = P(v)
        d.ellipse([x - 4, y - 4, x + 4, y + 4], fill=c)
    light = float(np.min(world.payload))
    for k, p in enumerate(world.obj_pos):
        if world.delivered[k] or not world.obj_active[k]:
            continue
        r = (0.45 if world.obj_mass[k] > light else 0.3) * px_per_m
        x, y = P(p)
        d.rectangle([x - r, y - r, x + r, y + r], fill=(139, 90, 43))
    for i in range(world.n):
        col = ROBOT_COLOURS[i % len(ROBOT_COLOURS)]
        if not world.alive[i]:
            col = (60, 60, 60)
        x, y = P(world.pos[i])
        r = world.radius[i] * px_per_m
        if rays and world.alive[i]:
            for a, rng in zip(world.rel_angles[i], world.ranges[i]):
                e = world.pos[i] + rng * np.array([np.cos(world.heading[i] + a), np.sin(world.heading[i] + a)])
                d.line([P(world.pos[i]), P(e)], fill=col + (0,), width=1)
        d.ellipse([x - r, y - r, x + r, y + r], fill=col, outline=(0, 0, 0))
        tip = world.pos[i] + world.radius[i] * np.array([np.cos(world.heading[i]), np.sin(world.heading[i])])
        d.line([P(world.pos[i]), P(tip)], fill=(0, 0, 0), width=2)
    return np.asarray(img, dtype=np.uint8)
