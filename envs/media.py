"""Writing rendered frames to disk: the one GIF writer every environment and plot uses."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

__all__ = ["save_gif"]


def save_gif(frames, path: str | Path, fps: float = 10.0) -> Path:
    """Write RGB frames ``(H, W, 3)`` uint8 to ``path`` as a looping animated GIF (pillow) at
    ``fps`` frames per second; the parent folder is created. Raises ``ValueError`` for no
    frames or a non-positive ``fps``."""
    frames = list(frames)
    if not frames:
        raise ValueError("save_gif needs at least one frame")
    if not fps > 0:
        raise ValueError(f"save_gif: fps must be > 0, got {fps!r}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ims = [Image.fromarray(np.asarray(f, dtype=np.uint8)) for f in frames]
    ims[0].save(path, save_all=True, append_images=ims[1:], loop=0,
                duration=max(1, int(round(1000.0 / fps))))
    return path
