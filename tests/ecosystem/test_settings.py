import numpy as np
import pytest

from ecosystem import Ecosystem, Settings, settings_from_dict


def test_tick_length_and_durations_in_ticks():
    s = Settings(substeps=8)
    assert s.tick_dt == pytest.approx(8 / 240)
    assert s.to_ticks(1.0) == 30 and s.to_ticks(0.0) == 1
    fast = Settings(substeps=4, physics={"time_step": 1 / 120})
    assert fast.tick_dt == pytest.approx(1 / 30) and fast.to_ticks(2.0) == 60


def test_assignments_are_validated_too():
    s = Settings()
    with pytest.raises(ValueError, match="max_individuals"):
        s.max_individuals = 0


def test_feeding_fraction_against_a_direct_count():
    # one source of radius 1 m in the middle of a 4 m floor: pi / 16 of it
    from ecosystem.settings import feeding_fraction
    assert feeding_fraction(4.0, 1, 1.0, [[0.0, 0.0]]) == pytest.approx(np.pi / 16, abs=0.003)
    # two overlapping discs count the overlap once; the bound does not
    both = feeding_fraction(4.0, 2, 1.0, [[0.0, 0.0], [0.0, 0.0]])
    assert both == pytest.approx(np.pi / 16, abs=0.003)
    assert feeding_fraction(4.0, 2, 1.0, None) == pytest.approx(2 * np.pi / 16)


@pytest.mark.parametrize("d, match", [
    ({"colour": 1}, r"colour\n  Extra inputs are not permitted"),
    ({"arena": {"width": 3}}, r"arena.width\n  Extra inputs are not permitted"),
    ({"arena": {"size": 0.5}}, r"arena.size\n  Input should be greater than or equal to 1"),
    ({"arena": {"size": True}}, r"arena.size\n  .*a number is required here, not a boolean"),
    ({"arena": {"size": float("nan")}}, r"arena.size\n  Input should be a finite number"),
    ({"bank": {"wheel": 3}}, "unknown module type 'wheel'"),
    ({"initial_population": 20}, r"needs as many heads in the bank \(bank.head = 12\)"),
    ({"initial_population": 4, "bank": {"head": 4, "joint": 2}},
     r"bank.joint \(2\) cannot give each of the 4 initial robots a joint"),
    ({"sources": {"count": 0}}, "sources.count is 0: a world without energy sources cannot "
                                "support a population"),
    ({"energy": {"initial": 200.0}}, "must be <= energy.maximum"),
    ({"mating": {"energy_share": 1.5}}, r"mating.energy_share\n  Input should be less than or "
                                        "equal to 1"),
    ({"faults": {"generations": 0}}, r"faults.generations\n  Input should be greater than or "
                                     "equal to 1"),
    ({"physics": {"time_step": 0.5}}, r"physics.time_step\n  Input should be less than"),
    ({"selection": {"mode": "sexual"}}, r"selection.mode\n  Input should be 'natural' or "
                                        "'random'"),
])
def test_bad_settings_name_the_key_and_what_is_allowed(d, match):
    with pytest.raises(ValueError, match=match):
        settings_from_dict(d)


def test_ecosystem_needs_settings():
    with pytest.raises(TypeError, match="settings must be ecosystem.Settings"):
        Ecosystem({"arena": {}}, 0)
