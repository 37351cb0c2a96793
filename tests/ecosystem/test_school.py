import numpy as np
import pytest

from ecosystem import SandboxResult, SchoolSettings, learn_stage, school, stage_fitness
from modules import param_vector, random_genome


def test_stage_fitness_is_speed_or_approach_speed():
    r = SandboxResult(displacement=0.4, speed=0.2, start_distance=0.8, end_distance=0.5,
                      exploded=False, self_collision=False)
    assert stage_fitness("move", r, 2.0) == 0.2
    assert stage_fitness("source", r, 2.0) == pytest.approx(0.15)
    assert stage_fitness("mate", r, 2.0) == pytest.approx(0.15)
    r.exploded = True
    assert stage_fitness("move", r, 2.0) == 0.0


def test_a_stage_never_unlearns_and_uses_its_bounded_budget():
    rng = np.random.default_rng(2)
    g = random_genome(rng, max_modules=4, min_modules=3)
    cfg = SchoolSettings(generations=2, offspring=2, seconds=0.5)
    taught, rep = learn_stage(g, "move", cfg, rng, substeps=8)
    assert rep.rollouts == 1 + 2 * 2
    assert rep.after >= rep.before
    assert taught.num_modules == g.num_modules        # the body is not changed by school
    # the reported fitness is what the taught brain really does
    again, rep0 = learn_stage(taught, "move", SchoolSettings(generations=0, seconds=0.5), rng,
                              substeps=8)
    assert rep0.before == pytest.approx(rep.after)
    assert np.array_equal(param_vector(again), param_vector(taught))


def test_school_runs_the_configured_stages_in_order():
    rng = np.random.default_rng(1)
    g = random_genome(rng, max_modules=3, min_modules=2)
    cfg = SchoolSettings(stages=("mate", "move"), generations=1, offspring=1, seconds=0.3)
    _, reps = school(g, cfg, rng, substeps=8)
    assert [r.stage for r in reps] == ["mate", "move"]


def test_bad_school_settings_are_refused():
    with pytest.raises(ValueError, match=r"stages.1\n  Input should be 'move', 'source' or "
                                         "'mate'"):
        SchoolSettings(stages=("move", "dance"))
    with pytest.raises(ValueError, match="school.stages must be distinct"):
        SchoolSettings(stages=("move", "move"))
    with pytest.raises(ValueError, match=r"offspring\n  Input should be greater than or equal"):
        SchoolSettings(offspring=0)
