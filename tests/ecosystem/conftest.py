import pytest

from ecosystem import settings_from_dict


def tiny(**over):
    """A tiny, fast world: 3 robots of at most 4 modules, minimal school and tests."""
    d = {"arena": {"size": 2.0, "obstacles": 1}, "sources": {"count": 2},
         "school": {"generations": 1, "offspring": 2, "seconds": 0.4, "settle": 0.2},
         "viability": {"seconds": 0.5, "settle": 0.2}, "faults": {"rate": 0.0, "window": 1.0},
         "bank": {"head": 5, "joint": 12, "brick": 6}, "initial_population": 3,
         "max_modules": 4, "max_depth": 2, "max_age": 20.0}
    for k, v in over.items():
        if isinstance(v, dict):
            d.setdefault(k, {}).update(v)
        else:
            d[k] = v
    return settings_from_dict(d)


def tick_events(eco, ticks: int) -> list[dict]:
    """Tick ``eco`` ``ticks`` times and return the events it logged, in order."""
    events = []
    for _ in range(ticks):
        eco.tick()
        events += eco.drain_events()
    return events


@pytest.fixture
def tiny_settings():
    return tiny
