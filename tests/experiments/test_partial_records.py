"""An unfinished seed's records across metrics.jsonl and its Ray partial file
(:meth:`experiments.runlog.RunDir.seed_records` and ``prune_for_resume``), including the
states a kill in the middle of moving them leaves behind."""

import json

from experiments.runlog import RunData, RunDir


def _run(tmp_path, metrics, partials):
    rd = RunDir.create(tmp_path / "run", "kind = 'x'\n", "x", "ray")
    rd.metrics_path.write_text("".join(json.dumps(r) + "\n" for r in metrics))
    for s, recs in partials.items():
        rd.partial_path(s).parent.mkdir(exist_ok=True)
        rd.partial_path(s).write_text("".join(json.dumps(r) + "\n" for r in recs))
    return rd


def _recs(seed, a, b):
    return [{"seed": seed, "step": i} for i in range(a, b)]


def test_records_on_file_then_partial(tmp_path):
    rd = _run(tmp_path, _recs(0, 0, 3) + _recs(1, 0, 2), {1: _recs(1, 2, 5)})
    assert rd.seed_records(1) == _recs(1, 0, 5)
    assert rd.seed_records(0) == _recs(0, 0, 3)


def test_a_partial_file_that_repeats_the_file_counts_once(tmp_path):
    # killed after a resume wrote the partial file, before it rewrote metrics.jsonl
    rd = _run(tmp_path, _recs(1, 0, 4), {1: _recs(1, 0, 3)})
    assert rd.seed_records(1) == _recs(1, 0, 4)
    rd = _run(tmp_path / "b", _recs(1, 0, 2), {1: _recs(1, 0, 5)})
    assert rd.seed_records(1) == _recs(1, 0, 5)


def test_torn_last_line_of_a_partial_file_is_dropped(tmp_path):
    rd = _run(tmp_path, [], {2: _recs(2, 0, 3)})
    with open(rd.partial_path(2), "a") as f:
        f.write('{"seed": 2, "st')
    assert rd.seed_records(2) == _recs(2, 0, 3)


def test_prune_moves_kept_records_to_the_backend_that_runs_next(tmp_path):
    metrics = _recs(0, 0, 3) + _recs(1, 0, 2)
    rd = _run(tmp_path, metrics, {1: _recs(1, 2, 6), 2: _recs(2, 0, 4)})
    # seed 0 finished, seed 1 resumes from a checkpoint covering 5 records, seed 2 restarts
    rd.prune_for_resume({0: None, 1: 5}, into_partial=(1, 2))
    assert rd.records() == _recs(0, 0, 3)
    assert rd.seed_records(1) == _recs(1, 0, 5)
    assert rd.partial_path(1).exists() and rd.partial_path(2).read_text() == ""
    # and resumed locally instead: everything back in metrics.jsonl, grouped by seed
    rd = _run(tmp_path / "b", metrics, {1: _recs(1, 2, 6), 2: _recs(2, 0, 4)})
    rd.prune_for_resume({0: None, 1: 5, 2: 4})
    assert rd.records() == _recs(0, 0, 3) + _recs(1, 0, 5) + _recs(2, 0, 4)
    assert not list((rd.path / "partial").glob("*.jsonl"))


def test_a_running_ray_run_loads_with_its_partial_records(tmp_path):
    rd = _run(tmp_path, _recs(0, 0, 3), {1: _recs(1, 0, 2), 2: _recs(2, 0, 4)})
    rd.write_seed_result(2, {"done": True})      # seed 2 finished: its partial is stale
    assert RunData.load(rd.path).records == _recs(0, 0, 3) + _recs(1, 0, 2)
