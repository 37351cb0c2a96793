import numpy as np
import pytest

from ecosystem import (Individual, MatingSettings, accepts, child_genome, heritable,
                       learned_genome, mating_pairs, willing)
from modules import param_vector, random_genome, validate, with_params
from modules.genome import Genome, Node

DT = 1 / 30


def _ind(i, energy=50.0, speed=0.1, birth=0, last=-(10 ** 9), g=None):
    g = g or Genome(Node("head", 0, (), {"front": Node("joint", 0, (0.5,) * 6)}))
    return Individual(id=i, genotype=g, body=g.copy(), parents=(), birth_tick=birth,
                      energy=energy, velocity=np.array([0.6 * speed, 0.8 * speed]),
                      last_mating=last)


def test_willing_needs_energy_age_and_cooldown():
    cfg = MatingSettings(min_energy=30.0, min_age=1.0, cooldown=2.0)
    t = 100
    assert willing(_ind(0, energy=30.0, birth=t - 30), t, cfg, DT)
    assert not willing(_ind(0, energy=29.9, birth=t - 30), t, cfg, DT)
    assert not willing(_ind(0, birth=t - 29), t, cfg, DT)            # 29 ticks < 1 s
    assert not willing(_ind(0, birth=0, last=t - 59), t, cfg, DT)     # 59 ticks < 2 s
    assert willing(_ind(0, birth=0, last=t - 60), t, cfg, DT)


def test_choice_by_observed_speed():
    cfg = MatingSettings(choosiness=0.5)
    fast, slow = _ind(0, speed=0.2), _ind(1, speed=0.09)
    assert fast.speed == pytest.approx(0.2)
    assert accepts(slow, fast, cfg) and not accepts(fast, slow, cfg)


def test_pairs_in_range_greedy_by_distance_each_robot_once():
    cfg = MatingSettings(range=1.0, min_energy=0, min_age=0, cooldown=0, choosiness=0)
    inds = [_ind(i) for i in range(4)]
    heads = np.array([[0.0, 0.0], [0.3, 0.0], [0.5, 0.0], [5.0, 0.0]])
    # distances: (1,2) 0.2 < (0,1) 0.3 < (0,2) 0.5; robot 3 is out of range
    assert mating_pairs(inds, heads, 0, cfg, DT) == [(1, 2)]
    inds[2].energy = -1.0
    cfg2 = MatingSettings(range=1.0, min_energy=1.0, min_age=0, cooldown=0, choosiness=0)
    assert mating_pairs(inds, heads, 0, cfg2, DT) == [(0, 1)]


def test_child_genomes_are_valid_and_depend_on_the_seed():
    rng = np.random.default_rng(0)
    for _ in range(30):
        a, b = random_genome(rng, max_modules=6), random_genome(rng, max_modules=6)
        c = child_genome(a, b, rng)
        validate(c)
        assert c.num_modules <= 6
    a, b = random_genome(rng, max_modules=6), random_genome(rng, max_modules=6)
    assert child_genome(a, b, np.random.default_rng(1)) == child_genome(a, b,
                                                                        np.random.default_rng(1))


def test_lamarckian_passes_learned_parameters_darwinian_does_not():
    rng = np.random.default_rng(3)
    g = random_genome(rng, max_modules=5, min_modules=3)
    learned = with_params(g, param_vector(g) * 0.9)
    ind = _ind(0, g=g)
    ind.body = learned
    lam = heritable(ind, MatingSettings(inheritance="lamarckian"))
    dar = heritable(ind, MatingSettings(inheritance="darwinian"))
    assert np.array_equal(param_vector(lam), param_vector(learned))
    assert np.array_equal(param_vector(dar), param_vector(g))


def test_learned_genome_keeps_the_full_body_when_a_module_fell_off():
    g = Genome(Node("head", 0, (), {"front": Node("joint", 0, (0.5,) * 6),
                                    "left": Node("brick")}))
    body = g.copy()
    del body.root.children["left"]
    body.root.children["front"].params = (0.25,) * 6
    out = learned_genome(g, body)
    assert out.num_modules == 3
    assert out.root.children["front"].params == (0.25,) * 6


def test_bad_inheritance_is_refused():
    with pytest.raises(ValueError, match="inheritance\n  Input should be 'lamarckian' or 'darwinian'"):
        MatingSettings(inheritance="epigenetic")
