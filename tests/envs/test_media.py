import numpy as np
import pytest
from PIL import Image

from envs.media import save_gif


def test_gif_holds_every_frame_at_the_asked_rate(tmp_path):
    frames = [np.full((8, 10, 3), v, dtype=np.uint8) for v in (0, 120, 240)]
    path = save_gif(frames, tmp_path / "sub" / "a.gif", fps=4)
    with Image.open(path) as im:
        assert im.n_frames == 3 and im.size == (10, 8)
        assert im.info["duration"] == 250


@pytest.mark.parametrize("frames, fps, match", [([], 10, "at least one frame"),
                                                 ([np.zeros((2, 2, 3))], 0, "fps must be > 0")])
def test_bad_gif_arguments_are_refused(tmp_path, frames, fps, match):
    with pytest.raises(ValueError, match=match):
        save_gif(frames, tmp_path / "b.gif", fps=fps)
    assert not (tmp_path / "b.gif").exists()
