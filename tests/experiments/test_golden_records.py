"""The same configs give the same records before and after a refactor.

Each case in ``golden_records.CASES`` is run and compared, record by record, with the
reference kept in ``data/golden_records.json``.
"""

import json

import pytest

from tests.experiments.golden_records import CASES, GOLDEN, differences, run_case


@pytest.fixture(scope="module")
def golden() -> dict:
    return json.loads(GOLDEN.read_text())


@pytest.mark.parametrize("name", sorted(CASES))
def test_records_match_the_reference(name, golden):
    got = run_case(name)
    assert got["records"], "the case wrote no records, so the comparison would say nothing"
    diffs = differences(got, golden[name])
    assert not diffs, f"{len(diffs)} differences, first: " + "; ".join(diffs[:5])


def test_the_comparison_sees_a_changed_value(golden):
    case = json.loads(json.dumps(golden["bargain1d"]))
    rec = next(r for r in case["records"] if any(isinstance(v, float) for v in r.values()))
    key = next(k for k, v in rec.items() if isinstance(v, float))
    rec[key] = rec[key] * 1.001 + 1e-6
    assert differences(case, golden["bargain1d"])
