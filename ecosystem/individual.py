"""An individual of the ecosystem: genome, body, brain, energy, age, parents, birth tick, id.

Two genomes are kept (choice): ``genotype`` is what the robot inherited (body and brain as
born, before school), and ``body`` is what it is now: the body as built in the world (a
module that fell off is gone from it) with the brain parameters it learned in school and in
self-repair. Module paths (``"root/front/left"``) are stable when a subtree is removed, so
:meth:`Individual.learned` can carry learned parameters back onto the full genotype for
Lamarckian heredity.

``phase`` holds the CPG phases between batch rebuilds (``None``: start from the genome's
phases). ``velocity`` and ``track`` are exponential moving averages (time constant
:data:`EMA_TAU` s) of the head's horizontal velocity (m/s, a 2-vector, so that a body that
only jiggles in place averages to about zero) and of the mean joint tracking error
|target - angle| (rad); ``speed`` is the norm of ``velocity``, the robot's locomotion speed; ``expected_speed``/``expected_track`` are what the brain expects *in free
space*: an EMA of the same figures over the robot's healthy, unobstructed detection windows
since its release or its last repair (None until it has had one; see :mod:`ecosystem.repair`).
The detector's own state is kept at the end of the record: ``suspicion`` (abnormal windows in a
row), ``known_locked`` (the DOF the robot knows are locked, from its last repair), ``window``
(what it gathered over its current window, :class:`ecosystem.repair.Window`), ``expected_up``
(its head's expected up vector) and ``learnt_windows`` (how many windows the expectation holds).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ecosystem.inworld import Learner
from ecosystem.organ_bank import module_counts
from ecosystem.repair import Window
from modules.genome import Genome, layout
from modules.phenotype import Robot

__all__ = ["Individual", "EMA_TAU", "learned_genome"]

EMA_TAU = 1.5


def learned_genome(genotype: Genome, body: Genome) -> Genome:
    """``genotype``'s body with the parameters of ``body`` where its modules still exist and
    ``body``'s brain globals (Lamarckian inheritance)."""
    out = genotype.copy()
    out.brain = body.brain.copy()
    have = {p.path: p.node for p in layout(body)}
    for p in layout(out):
        src = have.get(p.path)
        if src is not None and src.type == p.node.type:
            p.node.params = tuple(src.params)
    return out


@dataclass
class Individual:
    id: int
    genotype: Genome
    body: Genome
    parents: tuple[int, ...]
    birth_tick: int
    energy: float
    phase: np.ndarray | None = None
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(2))
    track: float = 0.0
    expected_speed: float | None = None
    expected_track: float | None = None
    calibrate_at: int = 0
    next_check: int = 0
    suspect: bool = False
    last_mating: int = -(10 ** 9)
    locked: set = field(default_factory=set)
    fault: dict | None = None
    children: int = 0
    gathered: float = 0.0
    prev_xy: np.ndarray = field(default_factory=lambda: np.zeros(2))
    robot: Robot | None = None
    fresh_brain: bool = False       # brain changed since the batch was built (not saved)
    suspicion: int = 0              # abnormal detection windows in a row
    known_locked: set = field(default_factory=set)
    window: Window = field(default_factory=Window)
    expected_up: list | None = None  # expected head up vector in free space
    learnt_windows: int = 0          # healthy free windows in the expectation
    learner: Learner | None = None   # in-world learning (:mod:`ecosystem.inworld`)
    _counted: tuple = field(default=(None, 0), repr=False, compare=False)

    @property
    def num_modules(self) -> int:
        """Modules of the body as it is now (counted once per body: bodies are replaced,
        never changed in place)."""
        body, n = self._counted
        if body is not self.body:
            n = self.body.num_modules
            self._counted = (self.body, n)
        return n

    @property
    def speed(self) -> float:
        """Locomotion speed, m/s (norm of the velocity EMA)."""
        return float(np.hypot(self.velocity[0], self.velocity[1]))

    def age(self, tick: int) -> int:
        """Age in ticks."""
        return tick - self.birth_tick

    @property
    def modules(self) -> dict[str, int]:
        """Modules of the body as it is now, by type."""
        return module_counts(self.body)

    def learned(self) -> Genome:
        return learned_genome(self.genotype, self.body)

    def to_state(self) -> dict[str, Any]:
        """JSON-able state (physics state of the body is saved separately)."""
        return {"id": self.id, "genotype": self.genotype.to_json(None),
                "body": self.body.to_json(None), "parents": list(self.parents),
                "birth_tick": self.birth_tick, "energy": self.energy,
                "phase": None if self.phase is None else [float(v) for v in self.phase],
                "velocity": [float(v) for v in self.velocity], "track": self.track,
                "expected_speed": self.expected_speed, "expected_track": self.expected_track,
                "calibrate_at": self.calibrate_at, "next_check": self.next_check,
                "suspect": self.suspect,
                "last_mating": self.last_mating,
                "locked": sorted([list(k) for k in self.locked]),
                "fault": None if self.fault is None else json.loads(json.dumps(self.fault)),
                "children": self.children, "gathered": self.gathered,
                "prev_xy": [float(v) for v in self.prev_xy],
                "suspicion": self.suspicion,
                "known_locked": sorted([list(k) for k in self.known_locked]),
                "window": self.window.to_state(), "expected_up": self.expected_up,
                "learnt_windows": self.learnt_windows,
                "learner": None if self.learner is None else self.learner.to_state()}

    @classmethod
    def from_state(cls, d: dict[str, Any]) -> "Individual":
        return cls(id=int(d["id"]), genotype=Genome.from_json(d["genotype"]),
                   body=Genome.from_json(d["body"]), parents=tuple(d["parents"]),
                   birth_tick=int(d["birth_tick"]), energy=float(d["energy"]),
                   phase=None if d["phase"] is None else np.asarray(d["phase"], dtype=float),
                   velocity=np.asarray(d["velocity"], dtype=float), track=float(d["track"]),
                   expected_speed=d["expected_speed"], expected_track=d["expected_track"],
                   calibrate_at=int(d["calibrate_at"]), next_check=int(d["next_check"]),
                   suspect=bool(d["suspect"]),
                   last_mating=int(d["last_mating"]),
                   locked={(str(p), int(k)) for p, k in d["locked"]}, fault=d["fault"],
                   children=int(d["children"]), gathered=float(d["gathered"]),
                   prev_xy=np.asarray(d["prev_xy"], dtype=float),
                   suspicion=int(d.get("suspicion", int(bool(d["suspect"])))),
                   known_locked={(str(p), int(k)) for p, k in d.get("known_locked", [])},
                   window=Window.from_state(d.get("window")),
                   expected_up=d.get("expected_up"),
                   learnt_windows=int(d.get("learnt_windows",
                                            0 if d["expected_speed"] is None else 2)),
                   learner=Learner.from_state(d.get("learner")))
