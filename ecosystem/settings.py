"""Settings of an ecosystem run: one typed, validated source of truth.

Every table is a pydantic model (unknown keys, NaN or infinite numbers and booleans given for
numbers are errors naming the key path and what is allowed); the experiment kinds embed these
very models in their config schemas (``experiments/kinds/ecosystem``), and the PettingZoo env
and the benchmarks build them directly or from a dict (:func:`settings_from_dict`). A bad value
raises pydantic's ``ValidationError``, which is a ``ValueError``.

Units: lengths m, time s, energy J, power W. A *tick* is one control step of the world:
``substeps`` physics steps of ``physics.time_step`` s (default 8 of 1/240 s, so a tick is
1/30 s); ages, cooldowns and windows are given in seconds and converted to ticks with
:attr:`Settings.tick_dt`.

Defaults are those of the small demonstration world (8 robots of at most 6 modules in a 3 m
arena); the ``ecosystem_evolution`` config sets a larger world where energy must be found, real
school budgets and faster physics.
"""

from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from common.checks import no_bool_numbers

__all__ = ["ArenaSettings", "SourceSettings", "EnergySettings", "MatingSettings",
           "ViabilitySettings", "SchoolSettings", "FaultSettings", "PhysicsSettings",
           "SelectionSettings", "Settings", "settings_from_dict", "INHERITANCE", "STAGES",
           "SELECTION"]

INHERITANCE = ("lamarckian", "darwinian")
STAGES = ("move", "source", "mate")
SELECTION = ("natural", "random")


class _Table(BaseModel):
    """A settings table: unknown keys are errors, numbers are finite and not booleans,
    assignments are validated too."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, validate_assignment=True)

    _no_bool_numbers = field_validator("*", mode="before")(classmethod(no_bool_numbers))


class ArenaSettings(_Table):
    """The arena: a square of side ``size`` with walls and box obstacles; rough ground either
    as ``rubble`` (flat static tiles of random height up to ``rubble_height``) or as a
    heightfield of ``rough_rms`` m RMS bumps (:class:`modules.terrain.RoughTerrain`)."""

    size: float = Field(3.0, ge=1.0, le=50.0, description="side of the square arena, m")
    wall_height: float = Field(0.25, gt=0, le=2.0, description="wall height, m")
    obstacles: int = Field(2, ge=0, le=200, description="box obstacles")
    obstacle_size: float = Field(0.3, gt=0, le=2.0, description="side of an obstacle, m")
    rubble: int = Field(0, ge=0, le=2000, description="rough terrain: flat static tiles")
    rubble_height: float = Field(0.02, gt=0, le=0.1, description="tallest rubble tile, m")
    rough_rms: float = Field(0.0, ge=0, le=0.05, description="rough terrain as a heightfield: "
                             "RMS height of the bumps, m (0: flat floor)")
    friction: float = Field(1.0, gt=0, le=5.0, description="ground and module friction")


class SourceSettings(_Table):
    """Energy sources: ``count`` posts, each holding up to ``capacity`` J that regrows at
    ``regrow`` J/s; a robot whose head is within ``radius`` of a post eats ``feed_rate`` J/s
    (shared when the stock runs short)."""

    count: int = Field(4, ge=0, le=200, description="energy sources (posts)")
    capacity: float = Field(80.0, gt=0, description="energy a source holds when full, J")
    regrow: float = Field(2.5, ge=0, description="regrowth of each source, J/s")
    feed_rate: float = Field(10.0, gt=0, description="what one robot eats at a source, J/s")
    radius: float = Field(0.8, gt=0, le=5.0, description="feeding range around a post, m")


class EnergySettings(_Table):
    """Energy of a robot: starts at ``initial`` J, at most ``maximum`` J (the head's battery);
    living costs ``living_cost`` W per module; actuation costs ``actuation_cost`` J per J of
    mechanical work (|torque x joint speed|)."""

    initial: float = Field(60.0, gt=0, description="energy of the initial robots, J")
    maximum: float = Field(100.0, gt=0, description="battery capacity, J")
    living_cost: float = Field(0.1, ge=0, description="cost of living per module, W")
    actuation_cost: float = Field(1.0, ge=0, description="J per J of mechanical work")

    @model_validator(mode="after")
    def _initial_fits(self) -> "EnergySettings":
        if self.initial > self.maximum:
            raise ValueError(f"energy.initial ({self.initial}) must be <= energy.maximum "
                             f"({self.maximum})")
        return self


class MatingSettings(_Table):
    """Who mates: two robots whose heads are within ``range`` m, both with energy >=
    ``min_energy`` J, age >= ``min_age`` s and ``cooldown`` s since their last mating, and each
    accepting the other: a robot accepts a partner whose observed speed is at least
    ``choosiness`` times its own. Each parent gives ``energy_share`` of its energy to the child.
    ``inheritance``: "lamarckian" (the child inherits the parents' learned brain parameters)
    or "darwinian" (only their genotypes). ``birthplace``: a child is released within 1 m of
    where its parents met ("parents") or on a free spot drawn anywhere on the floor
    ("anywhere"). Near the parents, a child inherits their place as well as their genes:
    parents met where they had eaten, so the child starts near a source; "anywhere" removes
    that inheritance of place, so that finding energy is left to the child's own sensing and
    movement."""

    range: float = Field(1.5, gt=0, le=10.0, description="heads closer than this meet, m")
    min_energy: float = Field(20.0, ge=0, description="energy needed to be willing, J")
    min_age: float = Field(4.0, ge=0, description="age needed to be willing, s")
    cooldown: float = Field(5.0, ge=0, description="time between two matings of a robot, s")
    choosiness: float = Field(0.3, ge=0, le=10.0, description="a partner is accepted when its "
                              "speed is at least this times the chooser's")
    energy_share: float = Field(0.35, ge=0, le=1, description="share of each parent's energy "
                                "given to the child")
    inheritance: Literal["lamarckian", "darwinian"] = Field(
        "lamarckian", description="child brains inherit learned parameters or only genotypes")
    mutation: bool = Field(True, description="mutate the child after crossover")
    birthplace: Literal["parents", "anywhere"] = Field(
        "parents", description="a child is released near where its parents met, or anywhere")


class ViabilitySettings(_Table):
    """The sandbox test before birth: ``settle`` s with its brain running, then ``seconds``
    s measured (:mod:`ecosystem.sandbox`: a body built in its rest pose may fall over first,
    and that fall is not locomotion); a child slower than
    ``min_speed`` m/s cannot move; links of non-adjacent modules closer than
    ``-penetration`` m (i.e. overlapping by more than it) collide with each other. The
    child's speed in this test, with the brain it inherited and before school, is its
    *newborn speed* (the standard test of the evolution figures)."""

    seconds: float = Field(1.5, gt=0, le=30.0, description="the test's measured window, s")
    settle: float = Field(1.5, ge=0, le=30.0, description="the brain runs this long before "
                          "the test's window starts, so a body's first fall is not its "
                          "speed, s")
    min_speed: float = Field(0.01, ge=0, description="slower than this cannot move, m/s")
    penetration: float = Field(0.03, ge=0, le=0.1,
                               description="module overlap that counts as self-collision, m")


class SchoolSettings(_Table):
    """Robot school: for each stage in ``stages`` a (1 + lambda)-ES on the brain parameters
    with ``offspring`` children per generation for ``generations`` generations, each child one
    sandbox rollout of ``settle + seconds`` s measured over its last ``seconds`` s (``1 +
    generations * offspring`` rollouts a stage); mutation
    step ``sigma`` (fraction of each parameter's range). ``target_distance``: how far the source
    or mate stands in stages 2 and 3, m."""

    stages: tuple[Literal["move", "source", "mate"], ...] = Field(
        STAGES, description="school stages in order")
    generations: int = Field(2, ge=0, le=1000, description="ES generations per stage")
    offspring: int = Field(3, ge=1, le=256, description="ES children per generation")
    seconds: float = Field(1.2, gt=0, le=30.0, description="one school rollout's measured "
                           "window, s")
    settle: float = Field(1.5, ge=0, le=30.0, description="each rollout runs the brain this "
                          "long before its window starts, s")
    sigma: float = Field(0.08, gt=0, le=1.0, description="ES step, fraction of each range")
    target_distance: float = Field(0.8, gt=0, le=5.0,
                                   description="distance of the source or mate in school, m")

    @field_validator("stages")
    @classmethod
    def _distinct(cls, v: tuple) -> tuple:
        if len(set(v)) != len(v):
            raise ValueError(f"school.stages must be distinct names from {STAGES}, got {list(v)}")
        return tuple(v)


class FaultSettings(_Table):
    """Fault injection and self-repair: each healthy robot suffers a fault with probability
    ``rate`` per second; a fault is a locked joint with probability ``p_lock``, else a leaf
    module detaches. Detection (see :mod:`ecosystem.repair`): every ``window`` s a robot judges
    its motion against its own free-space expectation, by its own senses (touch, range sensors,
    joint encoders); ``confirm`` abnormal windows in a row are a fault. Re-learning is a school
    "move" stage of ``generations``."""

    rate: float = Field(0.0, ge=0, le=10.0, description="faults per healthy robot per s")
    p_lock: float = Field(0.5, ge=0, le=1, description="share of faults that lock a joint "
                          "(the rest detach a leaf module)")
    window: float = Field(3.0, gt=0, le=60.0, description="fault detection window, s")
    speed_ratio: float = Field(0.4, ge=0, le=1, description="slower than this share of the "
                               "expected free-space speed, in free space, is a fault")
    track_error: float = Field(0.25, gt=0, description="a joint commanded through more than "
                               "this over a window that did not move is locked, rad")
    clearance: float = Field(0.15, ge=0, le=2.0, description="a range reading under this "
                             "is an obstruction ahead, m (0: only touch counts)")
    obstructed_share: float = Field(0.1, ge=0, le=1, description="a window with more of its "
                                    "ticks touching something sideways or with something "
                                    "within the clearance is obstructed (no speed verdict)")
    learn_rate: float = Field(0.3, gt=0, le=1, description="weight of a healthy free window "
                              "in the expected speed and tracking error (an EMA)")
    confirm: int = Field(2, ge=1, le=20, description="abnormal windows in a row that "
                         "declare a fault")
    generations: int = Field(3, ge=1, le=1000, description="re-learning ES generations")


class PhysicsSettings(_Table):
    """The physics engine's step (s) and constraint-solver iterations, in the world and in
    every sandbox. The default is :mod:`modules.phenotype`'s (1/240 s, 50 iterations); the
    ``ecosystem_evolution`` config uses 1/120 s and 20 iterations (about 2.1x faster for 30
    robots: 5.5 against 2.6 simulated s per CPU s, ``benchmarks/ecosystem.py``; gaits measured
    in both agree, see ``tests/ecosystem/test_physics.py``)."""

    time_step: float = Field(1.0 / 240.0, ge=1.0 / 1000.0, le=1.0 / 60.0,
                             description="physics step, s")
    solver_iterations: int = Field(50, ge=4, le=500, description="constraint-solver iterations")


class InWorldSettings(_Table):
    """In-world learning (:mod:`ecosystem.inworld`): with ``enabled``, every living robot
    runs a (1+1)-ES on its brain over consecutive windows of ``window`` s of its life,
    alternating the incumbent (re-measured) and a trial (Gaussian step ``sigma`` of each
    parameter's range); ``fitness`` of a window: ``"displacement"`` (net head displacement /
    window, m/s) or ``"intake"`` (energy eaten / window, J/s). Off by default."""

    enabled: bool = Field(False, description="robots go on learning in the world")
    window: float = Field(10.0, gt=0, le=600.0, description="length of a learning window, s")
    sigma: float = Field(0.05, gt=0, le=1.0, description="mutation step of a trial, "
                         "fraction of each parameter's range")
    fitness: Literal["displacement", "intake"] = Field(
        "displacement", description="what a window scores: displacement or intake")


class SelectionSettings(_Table):
    """Who reproduces. ``mode = "natural"``: robots that meet, are willing and accept each
    other mate (:mod:`ecosystem.mating`), and robots die of hunger or age. ``mode =
    "random"`` (the control): selection is removed — pairs of living robots drawn uniformly at
    random mate at ``birth_rate`` births per simulated second (a Poisson process), whatever
    their energy, position or speed; hunger does not kill (energy is kept at >= 0), only age;
    when the organ bank cannot supply a child, uniformly drawn robots other than its parents are
    recycled until it can."""

    mode: Literal["natural", "random"] = Field("natural", description="natural or random "
                                              "(control) selection")
    birth_rate: float = Field(0.05, gt=0, le=100.0, description="births per simulated s in "
                              "random mode")


class Settings(_Table):
    """All settings of one ecosystem. ``bank``: the initial provision of modules by type (all
    of them, in robots or in the bank; constant for the run); ``initial_population`` robots of
    at most ``max_modules`` modules and tree depth ``max_depth`` are drawn at the start;
    ``max_age`` s; ``substeps`` physics steps per tick; ``max_individuals`` caps the number of
    individuals ever born (None: no cap; the PettingZoo env uses it). ``gestation``: seconds
    between conception and release (0: born at once); during gestation the newborn's school
    runs on ``school_workers`` worker processes (0: in this process), and the records do not
    depend on the number of workers."""

    arena: ArenaSettings = Field(default_factory=ArenaSettings)
    sources: SourceSettings = Field(default_factory=SourceSettings)
    energy: EnergySettings = Field(default_factory=EnergySettings)
    mating: MatingSettings = Field(default_factory=MatingSettings)
    viability: ViabilitySettings = Field(default_factory=ViabilitySettings)
    school: SchoolSettings = Field(default_factory=SchoolSettings)
    faults: FaultSettings = Field(default_factory=FaultSettings)
    physics: PhysicsSettings = Field(default_factory=PhysicsSettings)
    selection: SelectionSettings = Field(default_factory=SelectionSettings)
    inworld: InWorldSettings = Field(default_factory=InWorldSettings)
    bank: dict[str, int] = Field(default_factory=lambda: {"head": 12, "joint": 40, "brick": 16},
                                 description="modules of each type in the initial provision")
    initial_population: int = Field(8, ge=0, le=1000, description="robots at the start")
    max_modules: int = Field(6, ge=1, le=16, description="module limit of a body")
    max_depth: int = Field(3, ge=0, le=16, description="tree depth limit of a body")
    max_age: float = Field(60.0, gt=0, description="age at which a robot dies, s")
    substeps: int = Field(8, ge=1, le=240, description="physics steps per tick")
    max_individuals: int | None = Field(None, ge=1, description="cap on individuals ever born")
    gestation: float = Field(0.0, ge=0, le=600.0, description="conception to release, s")
    school_workers: int = Field(0, ge=0, le=64, description="worker processes for school "
                                "during gestation (0: in this process)")

    @field_validator("bank")
    @classmethod
    def _bank(cls, v: dict) -> dict:
        from modules.parts import MODULE_TYPES

        for k, n in v.items():
            if k not in MODULE_TYPES:
                raise ValueError(f"bank: unknown module type {k!r}; known: {sorted(MODULE_TYPES)}")
            if n < 0:
                raise ValueError(f"bank.{k} must be >= 0, got {n!r}")
        return {t: int(v.get(t, 0)) for t in sorted(MODULE_TYPES)}

    @model_validator(mode="after")
    def _supports_population(self) -> "Settings":
        if self.initial_population > self.bank["head"]:
            raise ValueError(f"initial_population ({self.initial_population}) needs as many "
                             f"heads in the bank (bank.head = {self.bank['head']})")
        if self.initial_population and self.bank["joint"] < self.initial_population:
            raise ValueError(f"bank.joint ({self.bank['joint']}) cannot give each of the "
                             f"{self.initial_population} initial robots a joint; a world needs "
                             "at least one joint module per initial robot")
        if self.initial_population and self.sources.count == 0:
            raise ValueError("sources.count is 0: a world without energy sources cannot "
                             "support a population (set sources.count >= 1, or "
                             "initial_population = 0)")
        return self

    @property
    def tick_dt(self) -> float:
        """Simulated seconds per tick."""
        return self.substeps * self.physics.time_step

    def to_ticks(self, seconds: float) -> int:
        """A duration in s as a whole number of ticks (at least 1)."""
        return max(1, int(round(seconds / self.tick_dt)))

    def feeding_fraction(self) -> float:
        """Share of the arena's floor within feeding range of a source (discs clipped to
        the arena, overlaps counted once; estimated on a 200 x 200 grid)."""
        return feeding_fraction(self.arena.size, self.sources.count, self.sources.radius, None)

    def to_dict(self) -> dict:
        return self.model_dump(mode="json")


def feeding_fraction(size: float, count: int, radius: float,
                     positions: Any | None) -> float:
    """Share of a ``size`` m square floor within ``radius`` m of a source. With
    ``positions`` (``(count, 2)`` m) the exact layout on a 200 x 200 grid; without, the
    upper bound ``count * pi * radius**2 / size**2`` (no overlap, no clipping), at most 1."""
    if positions is None:
        return min(1.0, count * math.pi * radius ** 2 / size ** 2)
    import numpy as np

    p = np.asarray(positions, dtype=float).reshape(-1, 2)
    if not len(p):
        return 0.0
    g = (np.arange(200) + 0.5) / 200 * size - size / 2
    xx, yy = np.meshgrid(g, g)
    pts = np.stack([xx.ravel(), yy.ravel()], axis=1)
    d = np.linalg.norm(pts[:, None, :] - p[None, :, :], axis=2).min(axis=1)
    return float((d <= radius).mean())


def settings_from_dict(d: dict) -> Settings:
    """:class:`Settings` from a plain dict (nested tables as dicts); an unknown key or a bad
    value is a ``ValueError`` (pydantic's ``ValidationError``) naming the key path and what is
    allowed."""
    if not isinstance(d, dict):
        raise TypeError(f"settings must be a dict, got {type(d).__name__}")
    return Settings.model_validate(d)
