"""An evolved body's measured gait as a team member's negotiation record (ecosystem.capabilities)."""

import pytest

from ecosystem import walker_capabilities


def test_record_carries_measured_flat_and_rough_figures(walker, walker_gaits):
    flat, rough = walker_gaits
    cap = walker_capabilities("w", (1.0, 2.0), walker, {"hash": walker.hash()})
    assert cap.name == "w" and cap.position == (1.0, 2.0)
    assert cap.speed == pytest.approx(flat["speed"]) and cap.energy_per_m == pytest.approx(flat["energy_per_m"])
    assert cap.power == pytest.approx(flat["speed"] * flat["energy_per_m"])
    assert cap.rough_speed == pytest.approx(rough["speed"]) and cap.terrain == {"flat", "rough"}
    assert cap.rough_energy_per_m == pytest.approx(rough["energy_per_m"])
    origin = dict(cap.origin)
    assert list(origin)[0] == "hash" and origin["hash"] == walker.hash()      # the caller's origin leads
    assert origin["rough_terrain_seeds"] == "0,1,2" and origin["modules"] == str(walker.num_modules)


def test_flat_only_record_has_no_rough_figures(walker):
    only_flat = walker_capabilities("w", (0, 0), walker, terrain=("flat",))
    assert only_flat.rough_speed is None and only_flat.terrain == {"flat"}
    assert "measured_rough_speed" not in dict(only_flat.origin)


def _stub_gait(monkeypatch, flat_speed, rough_speed):
    """measure_gait as seen by ecosystem.capabilities, replaced by fixed figures (m/s, J/m)."""
    import ecosystem.capabilities as ec
    from modules import GaitFigures

    def fake(genome, seconds=3.0, *, terrain="flat", rough_seeds=(0,), **kw):
        v = flat_speed if terrain == "flat" else rough_speed
        out = GaitFigures(speed=v, energy_per_m=10.0 if v > 0 else float("inf"), terrain=terrain)
        if terrain == "rough":
            out["terrain_seeds"] = list(rough_seeds)
        return out
    monkeypatch.setattr(ec, "measure_gait", fake)


def test_a_body_that_does_not_walk_forward_is_refused(monkeypatch, walker):
    _stub_gait(monkeypatch, 0.0, 0.1)
    with pytest.raises(ValueError, match=r"evolved robot 'w' \(genome .*\) does not walk forward"):
        walker_capabilities("w", (0, 0), walker)


def test_no_headway_on_rough_ground_loses_rough_terrain(monkeypatch, walker):
    _stub_gait(monkeypatch, 0.2, -0.01)
    cap = walker_capabilities("w", (0, 0), walker, rough_seeds=(4, 5))
    assert cap.speed == 0.2 and cap.energy_per_m == pytest.approx(10.0)
    assert cap.terrain == {"flat"} and cap.rough_speed is None
    origin = dict(cap.origin)
    assert origin["rough_terrain_seeds"] == "4,5" and "cannot cross rough terrain" in origin["rough"]
