"""3-D body pictures (modules.render): TinyRenderer in a DIRECT client."""

from __future__ import annotations

import numpy as np
import pytest

from modules import World, render_body, snake


def test_a_body_picture_has_the_size_asked_and_shows_the_body():
    img, mask = render_body(snake(1), size=(160, 120), with_mask=True)
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8
    assert mask.shape == (120, 160) and mask.any() and not mask.all()
    # the body's pixels differ from the background (ground) around it
    assert np.abs(img[mask].mean(axis=0) - img[~mask].mean(axis=0)).max() > 20
    # the gold head is there: red and green high, blue low
    px = img[mask].astype(int)
    assert ((px[:, 0] > 120) & (px[:, 1] > 90) & (px[:, 2] < 80)).any()


def test_a_six_module_body_looks_different_from_a_two_module_body():
    small, m2 = render_body(snake(1), distance=1.0, with_mask=True)
    big, m6 = render_body(snake(5), distance=1.0, with_mask=True)
    assert m6.sum() > 1.5 * m2.sum()              # same camera distance: the snake is longer
    assert (small != big).any(axis=2).sum() > 100
    # joint modules are blue: the snake shows many more blue body pixels
    def blue(img, m):
        px = img[m].astype(int)
        return int(((px[:, 2] > px[:, 0] + 40) & (px[:, 2] > px[:, 1])).sum())
    assert blue(big, m6) > 2 * blue(small, m2)


def test_same_genome_same_image_in_a_fresh_or_a_reused_world():
    g = snake(3, rng=np.random.default_rng(0))
    a = render_body(g, size=(96, 72))
    with World() as w:
        render_body(snake(5), size=(96, 72), world=w)     # an earlier body leaves no trace
        b = render_body(g, size=(96, 72), world=w)
        assert not w.closed                                # a passed world is not closed
    assert np.array_equal(a, render_body(g, size=(96, 72)))
    assert np.array_equal(a, b)


def test_render_body_rejects_bad_arguments():
    with pytest.raises(TypeError, match="Genome"):
        render_body({"body": {}})
    with pytest.raises(ValueError, match="size"):
        render_body(snake(1), size=(4, 4))
    with pytest.raises(ValueError, match="settle_s"):
        render_body(snake(1), settle_s=-1.0)
