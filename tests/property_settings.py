"""Hypothesis settings shared by the property tests: small and reproducible in CI.

CI runs a fixed, derandomised set of examples per test (fast, and a failure reproduces).
To hunt, set ``ROBOSPHERE_PROPERTY_EXAMPLES=2000`` (say): more examples, freshly random.
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings


def property_settings(ci_examples: int = 60) -> settings:
    hunt = int(os.environ.get("ROBOSPHERE_PROPERTY_EXAMPLES", "0") or 0)
    return settings(max_examples=hunt or ci_examples, deadline=None, derandomize=not hunt,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
