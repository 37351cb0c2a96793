"""Fixtures shared across test folders."""

from pathlib import Path

import pytest

#: the evolved walker of the bundled team_mission config (experiments/data)
WALKER = Path(__file__).resolve().parents[1] / "experiments" / "data" / "team_mission_walker.json"


@pytest.fixture(scope="session")
def walker():
    """The committed evolved walker's genome."""
    from modules import Genome

    return Genome.from_json(WALKER.read_text())


@pytest.fixture(scope="session")
def walker_gaits(walker):
    """The walker's measured gait: 3 s on flat ground, and 3 s on rough ground pooled over
    terrain seeds 0, 1, 2 (:func:`modules.measure_gait`)."""
    from modules import measure_gait

    return (measure_gait(walker, 3.0), measure_gait(walker, 3.0, terrain="rough", rough_seeds=(0, 1, 2)))
