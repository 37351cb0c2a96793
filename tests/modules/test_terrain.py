"""The rough ground: a deterministic heightfield that is actually rough, and a World on it."""

import numpy as np
import pybullet as pb
import pytest

from modules import RoughTerrain, World, build, head_poses, quadruped, remove, terrain_heights
from modules.terrain import height_at


def test_same_seed_same_heights_other_seed_other_heights():
    a = terrain_heights(RoughTerrain(size_m=3.0, seed=4))
    b = terrain_heights(RoughTerrain(size_m=3.0, seed=4))
    c = terrain_heights(RoughTerrain(size_m=3.0, seed=5))
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)


def test_heights_have_the_asked_rms_and_a_real_range():
    spec = RoughTerrain(size_m=4.0, rms_m=0.02, pad_radius_m=0.0)
    h = terrain_heights(spec)
    assert h.shape == (spec.n, spec.n) == (81, 81)
    assert np.sqrt(np.mean(h ** 2)) == pytest.approx(0.02, rel=1e-9)
    assert h.max() - h.min() > 0.06                    # bumps of several cm, not noise
    assert abs(h.mean()) < 1e-12


def test_start_pad_is_flat_at_plane_level():
    spec = RoughTerrain(size_m=4.0, pad_radius_m=0.4, pad_center=(0.5, -0.5))
    x, y = spec.axes()
    h = terrain_heights(spec)
    r = np.hypot(x[:, None] - 0.5, y[None, :] + 0.5)
    assert np.all(h[r <= 0.4] == 0.0)
    assert np.abs(h[r > 0.4 + spec.correlation_m]).max() > 0.02


def test_pybullet_ground_matches_the_grid_in_world_z():
    spec = RoughTerrain(size_m=3.0, seed=2)
    h = terrain_heights(spec)
    with World(terrain=spec) as w:
        pts = np.random.default_rng(0).uniform(-1.4, 1.4, (100, 2))
        hits = pb.rayTestBatch([[x, y, 1.0] for x, y in pts], [[x, y, -1.0] for x, y in pts],
                               physicsClientId=w.client)
        assert all(hit[0] == w.plane for hit in hits)
        z = np.array([hit[3][2] for hit in hits])
    assert np.abs(z - height_at(spec, pts[:, 0], pts[:, 1], h)).max() < 3e-3    # Bullet's triangles vs bilinear
    assert z.max() - z.min() > 0.04


def test_world_on_the_heightfield_keeps_its_ground_after_reset_and_flat_world_is_unchanged():
    with World(terrain=RoughTerrain(size_m=2.0)) as w:
        r = build(quadruped(), w)
        w.step(60)
        z_rough = head_poses([r])[0][0, 2]
        remove(r)
        w.reset()
        assert w.terrain is not None and pb.getNumBodies(physicsClientId=w.client) == 1
    with World() as f:
        assert f.terrain is None
        assert pb.getCollisionShapeData(f.plane, -1, physicsClientId=f.client)[0][2] == pb.GEOM_PLANE
        r = build(quadruped(), f)
        f.step(60)
        z_flat = head_poses([r])[0][0, 2]
    # built on the flat start pad: rests as on the plane, within Bullet's contact margins (< 1 mm)
    assert z_rough == pytest.approx(z_flat, abs=1.5e-3)


@pytest.mark.parametrize("bad, match", [(dict(cell_m=0), "cell_m"), (dict(rms_m=-0.1), "rms_m"),
                                        (dict(seed=-1), "seed"), (dict(size_m=0.05), "two cells"),
                                        (dict(center=(0, float("nan"))), "center")])
def test_bad_parameters_are_refused(bad, match):
    with pytest.raises(ValueError, match=match):
        RoughTerrain(**bad)
