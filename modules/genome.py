"""The tree genome of a modular robot (seed 000, slides 3.3: "Encoding: tree").

A :class:`Node` is a module type, its rotation on the parent's face (quarter turns about the
face normal) and its per-module parameters (the CPG parameters of its DOF, see
:mod:`modules.parts`); its children hang on its faces, one child per face (a dict keyed by
face). The root is always the head. A :class:`Genome` is the tree plus the brain's global
parameters (:class:`BrainParams`: CPG frequency and coupling, and the weights of the small
modulating network) and the limits it must respect (``max_modules``, ``max_depth``).

Nodes are named by their *path*: ``"root"`` for the head, then the faces taken from the
root, e.g. ``"root/front/left"``. Error messages of :func:`validate` use these names.

Constraints (checked by :func:`validate`, kept by construction in :mod:`modules.operators`):
the root is a head and no other node is; each node's type is known and its faces are ones that
type has; rotations are 0..3; parameters have the right count and lie in their bounds; the
tree has at most ``max_modules`` nodes and depth at most ``max_depth`` (root depth 0); no two
modules occupy the same lattice cell (the body in its rest pose, all joints at 0).

JSON form (readable, stable): ``{"format": "robosphere.genome", "version": 1, "max_modules":
.., "max_depth": .., "brain": {"frequency": .., "coupling": .., "weights": [...]}, "body":
{"type": "head", "rotation": 0, "params": [], "children": {"front": {...}}}}``; children are
written in :data:`~modules.parts.FACES` order. :meth:`Genome.hash` is the SHA-256 of the
canonical JSON (sorted keys, no spaces), so equal genomes have equal hashes across runs and
machines.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from common.checks import NotANumber, number
from modules.parts import (ATTACH_FACE, FACE_DIRS, FACES, MODULE_TYPES, face_rotation,
                           module_type)

__all__ = ["Node", "BrainParams", "Genome", "InvalidGenome", "Placed", "layout", "validate",
           "NET_IN", "NET_HIDDEN", "NET_OUT", "N_NET_WEIGHTS", "FREQ_BOUNDS",
           "COUPLING_BOUNDS", "WEIGHT_BOUNDS", "HARD_MAX_MODULES", "HARD_MAX_DEPTH"]

FORMAT = "robosphere.genome"
VERSION = 1

#: Sizes of the modulating network: inputs (2 ranges, head tilt x/y), hidden, outputs
#: (amplitude scale, frequency scale, steering bias).
NET_IN, NET_HIDDEN, NET_OUT = 4, 6, 3
N_NET_WEIGHTS = NET_IN * NET_HIDDEN + NET_HIDDEN + NET_HIDDEN * NET_OUT + NET_OUT
FREQ_BOUNDS = (0.25, 3.0)        # Hz
COUPLING_BOUNDS = (0.0, 4.0)     # 1/s
WEIGHT_BOUNDS = (-2.0, 2.0)
HARD_MAX_MODULES = 64
HARD_MAX_DEPTH = 16


class InvalidGenome(ValueError):
    """A genome breaks a constraint, or a text is not a genome; the message says which node,
    which face and what is allowed."""


@dataclass
class Node:
    """One module in the tree: ``type`` name, ``rotation`` (0..3 quarter turns on the parent
    face), ``params`` (CPG parameters, see :mod:`modules.parts`) and ``children`` by face."""

    type: str
    rotation: int = 0
    params: tuple[float, ...] = ()
    children: dict[str, "Node"] = field(default_factory=dict)

    def copy(self) -> "Node":
        return Node(self.type, self.rotation, tuple(self.params),
                    {f: c.copy() for f, c in self.children.items()})

    def size(self) -> int:
        return 1 + sum(c.size() for c in self.children.values())

    def height(self) -> int:
        """Depth of the deepest descendant below this node (0 for a leaf)."""
        return 0 if not self.children else 1 + max(c.height() for c in self.children.values())

    def to_dict(self) -> dict:
        return {"type": self.type, "rotation": int(self.rotation),
                "params": [float(p) for p in self.params],
                "children": {f: self.children[f].to_dict() for f in FACES
                             if f in self.children}}


@dataclass
class BrainParams:
    """Global brain parameters: CPG ``frequency`` (Hz), oscillator ``coupling`` (1/s) and the
    flat ``weights`` of the modulating network (:data:`N_NET_WEIGHTS` values)."""

    frequency: float = 1.0
    coupling: float = 1.0
    weights: tuple[float, ...] = field(default_factory=lambda: (0.0,) * N_NET_WEIGHTS)

    def copy(self) -> "BrainParams":
        return BrainParams(self.frequency, self.coupling, tuple(self.weights))

    def to_dict(self) -> dict:
        return {"frequency": float(self.frequency), "coupling": float(self.coupling),
                "weights": [float(w) for w in self.weights]}


@dataclass(frozen=True)
class Placed:
    """A node placed on the lattice: its path, node, parent path (None for the root), the
    parent face, depth, integer cell and integer rotation matrix (module frame -> body)."""

    path: str
    node: Node
    parent: str | None
    face: str | None
    depth: int
    cell: tuple[int, int, int]
    rot: np.ndarray


@dataclass
class Genome:
    """A robot's genome: the body tree (``root``), the brain's global parameters and limits."""

    root: Node
    brain: BrainParams = field(default_factory=BrainParams)
    max_modules: int = 20
    max_depth: int = 6

    # -- structure ---------------------------------------------------------------------
    @property
    def num_modules(self) -> int:
        """Number of modules (nodes) in the body, head included."""
        return self.root.size()

    @property
    def num_dof(self) -> int:
        """Number of actuated DOF (2 per joint module)."""
        return sum(module_type(p.node.type).dof for p in layout(self)
                   if p.node.type in MODULE_TYPES)

    def copy(self) -> "Genome":
        return Genome(self.root.copy(), self.brain.copy(), self.max_modules, self.max_depth)

    def nodes(self) -> list[Placed]:
        """Every node with its lattice placement, in depth-first face order."""
        return layout(self)

    # -- serialisation -----------------------------------------------------------------
    def to_dict(self) -> dict:
        return {"format": FORMAT, "version": VERSION, "max_modules": int(self.max_modules),
                "max_depth": int(self.max_depth), "brain": self.brain.to_dict(),
                "body": self.root.to_dict()}

    def to_json(self, indent: int | None = 1) -> str:
        """The genome as readable JSON text (see the module docstring for the layout)."""
        return json.dumps(self.to_dict(), indent=indent)

    @classmethod
    def from_dict(cls, d: Any) -> "Genome":
        """A genome from its dict form; :class:`InvalidGenome` when it is not one."""
        if not isinstance(d, dict):
            raise InvalidGenome(f"a genome must be a JSON object, got {type(d).__name__}")
        if d.get("format") != FORMAT:
            raise InvalidGenome(f"not a genome: 'format' must be {FORMAT!r}, "
                                f"got {d.get('format')!r}")
        if d.get("version") != VERSION:
            raise InvalidGenome(f"unsupported genome version {d.get('version')!r}; "
                                f"this robosphere reads version {VERSION}")
        allowed = {"format", "version", "max_modules", "max_depth", "brain", "body"}
        extra = set(d) - allowed
        if extra:
            raise InvalidGenome(f"unknown genome keys {sorted(extra)}; allowed: {sorted(allowed)}")
        for k in ("brain", "body"):
            if k not in d:
                raise InvalidGenome(f"genome is missing {k!r}")
        b = d["brain"]
        if not isinstance(b, dict) or set(b) != {"frequency", "coupling", "weights"}:
            raise InvalidGenome("'brain' must be an object with exactly the keys "
                                "'frequency', 'coupling', 'weights'")
        try:
            brain = BrainParams(_num(b["frequency"], "brain.frequency"),
                                _num(b["coupling"], "brain.coupling"),
                                tuple(_num(w, "brain.weights") for w in _list(b["weights"],
                                                                              "brain.weights")))
        except InvalidGenome:
            raise
        g = cls(root=_node_from_dict(d["body"], "root"), brain=brain,
                max_modules=_int(d.get("max_modules", 20), "max_modules"),
                max_depth=_int(d.get("max_depth", 6), "max_depth"))
        validate(g)
        return g

    @classmethod
    def from_json(cls, text: str | bytes) -> "Genome":
        """Parse and validate a genome from JSON text; :class:`InvalidGenome` (a
        ``ValueError``) says why when the text is not valid JSON or not a valid genome."""
        if not isinstance(text, (str, bytes, bytearray)):
            raise TypeError(f"Genome.from_json takes JSON text, got {type(text).__name__}")
        try:
            d = json.loads(text, object_pairs_hook=_no_duplicate_keys)
            return cls.from_dict(d)
        except json.JSONDecodeError as e:
            raise InvalidGenome(f"genome text is not valid JSON: {e}") from None
        except RecursionError:
            raise InvalidGenome("genome is nested too deeply to be a genome (the depth limit is "
                                "far smaller)") from None

    @classmethod
    def load(cls, path: str | Path) -> "Genome":
        """Read a genome JSON file; :class:`InvalidGenome` names the file and the fault."""
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            raise InvalidGenome(f"{path}: not a genome file (not UTF-8 text)") from None
        try:
            return cls.from_json(text)
        except InvalidGenome as e:
            raise InvalidGenome(f"{path}: {e}") from None

    def save(self, path: str | Path) -> Path:
        """Write the genome's JSON to ``path``."""
        path = Path(path)
        path.write_text(self.to_json() + "\n", encoding="utf-8")
        return path

    def hash(self) -> str:
        """Stable SHA-256 hex digest of the canonical JSON (equal genomes, equal hash)."""
        canon = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(canon.encode()).hexdigest()

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Genome) and self.to_dict() == other.to_dict()

    __hash__ = None  # mutable; use .hash() for a stable digest


def _no_duplicate_keys(pairs: list[tuple[str, Any]]) -> dict:
    d: dict = {}
    for k, v in pairs:
        if k in d:
            if k in FACES:
                raise InvalidGenome(f"face {k!r} holds two children (a face holds one child)")
            raise InvalidGenome(f"duplicate key {k!r} in genome JSON")
        d[k] = v
    return d


def _num(v: Any, what: str) -> float:
    try:
        return number(what, v)
    except NotANumber as e:
        raise InvalidGenome(str(e)) from None


def _int(v: Any, what: str) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise InvalidGenome(f"{what} must be an integer, got {v!r}")
    return v


def _list(v: Any, what: str) -> list:
    if not isinstance(v, list):
        raise InvalidGenome(f"{what} must be a list, got {type(v).__name__}")
    return v


def _node_from_dict(d: Any, path: str) -> Node:
    if not isinstance(d, dict):
        raise InvalidGenome(f"node {path!r} must be an object, got {type(d).__name__}")
    extra = set(d) - {"type", "rotation", "params", "children"}
    if extra:
        raise InvalidGenome(f"node {path!r} has unknown keys {sorted(extra)}; allowed: "
                            "type, rotation, params, children")
    if "type" not in d:
        raise InvalidGenome(f"node {path!r} has no 'type'")
    t = d["type"]
    if not isinstance(t, str):
        raise InvalidGenome(f"node {path!r}: type must be a string, got {t!r}")
    rot = _int(d.get("rotation", 0), f"node {path!r} rotation")
    params = tuple(_num(p, f"node {path!r} params") for p in _list(d.get("params", []),
                                                                     f"node {path!r} params"))
    ch = d.get("children", {})
    if not isinstance(ch, dict):
        raise InvalidGenome(f"node {path!r}: children must be an object keyed by face")
    children = {}
    for f, c in ch.items():
        if f not in FACES:
            raise InvalidGenome(f"node {path!r}: unknown face {f!r}; faces are {list(FACES)}")
        children[f] = _node_from_dict(c, f"{path}/{f}")
    return Node(t, rot, params, children)


def _walk(root: Node) -> Iterator[tuple[str, Node, str | None, str | None, int]]:
    stack: list[tuple[str, Node, str | None, str | None, int]] = [("root", root, None, None, 0)]
    while stack:
        path, node, parent, face, depth = stack.pop()
        yield path, node, parent, face, depth
        for f in reversed(FACES):
            if f in node.children:
                stack.append((f"{path}/{f}", node.children[f], path, f, depth + 1))


#: cells and frames of body skeletons seen before (see :func:`layout`)
_SKELETONS: dict[tuple, list[tuple[tuple[int, int, int], np.ndarray]]] = {}
_SKELETON_CACHE_SIZE = 4096


def layout(genome: Genome | Node) -> list[Placed]:
    """Place every node on the lattice (rest pose): depth-first, faces in FACES order.

    The head sits in cell (0, 0, 0) with the identity frame; a child on face ``f`` of a node
    with frame ``R`` in cell ``c`` sits in cell ``c + R @ dir(f)`` with frame
    ``R @ face_rotation(f, rotation)``. Does not check constraints (see :func:`validate`).
    Cells and frames depend only on the skeleton (paths and quarter turns), so they are
    computed once per skeleton and shared: the frames are read-only arrays.
    """
    root = genome.root if isinstance(genome, Genome) else genome
    walk = list(_walk(root))
    key = tuple((path, int(node.rotation) % 4) for path, node, _, _, _ in walk)
    placed = _SKELETONS.get(key)
    if placed is None:
        placed = []
        frames: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        for path, node, parent, face, depth in walk:
            if parent is None:
                cell, rot = np.zeros(3, dtype=int), np.eye(3, dtype=int)
            else:
                pc, pr = frames[parent]
                cell = pc + pr @ np.asarray(FACE_DIRS[face], dtype=int)
                rot = pr @ face_rotation(face, int(node.rotation) % 4)
            rot.flags.writeable = False
            frames[path] = (cell, rot)
            placed.append((tuple(int(v) for v in cell), rot))
        if len(_SKELETONS) >= _SKELETON_CACHE_SIZE:
            _SKELETONS.clear()
        _SKELETONS[key] = placed
    return [Placed(path, node, parent, face, depth, cell, rot)
            for (path, node, parent, face, depth), (cell, rot) in zip(walk, placed)]


def validate(genome: Genome) -> Genome:
    """Check every constraint of ``genome``; return it, or raise :class:`InvalidGenome` whose
    message names the offending node (by path), the face and what is allowed."""
    if not isinstance(genome, Genome):
        raise TypeError(f"validate takes a modules.Genome, got {type(genome).__name__}")
    if not (1 <= genome.max_modules <= HARD_MAX_MODULES):
        raise InvalidGenome(f"max_modules must be in [1, {HARD_MAX_MODULES}], "
                            f"got {genome.max_modules}")
    if not (0 <= genome.max_depth <= HARD_MAX_DEPTH):
        raise InvalidGenome(f"max_depth must be in [0, {HARD_MAX_DEPTH}], got {genome.max_depth}")
    _validate_brain(genome.brain)
    occupied: dict[tuple[int, int, int], str] = {}
    count = 0
    for p in layout(genome):
        n, where = p.node, f"node {p.path!r}"
        on = f" on face {p.face!r} of {p.parent!r}" if p.parent is not None else ""
        if not isinstance(n, Node):
            raise InvalidGenome(f"{where}{on} is not a Node")
        if n.type not in MODULE_TYPES:
            raise InvalidGenome(f"{where}{on}: unknown module type {n.type!r}; "
                                f"known: {sorted(MODULE_TYPES)}")
        mt = MODULE_TYPES[n.type]
        if p.parent is None and not mt.is_root:
            raise InvalidGenome(f"{where}: the root must be a head, got {n.type!r}")
        if p.parent is not None and mt.is_root:
            raise InvalidGenome(f"{where}{on}: only the root may be a {n.type!r}")
        if isinstance(n.rotation, bool) or not isinstance(n.rotation, (int, np.integer)) \
                or not 0 <= n.rotation <= 3:
            raise InvalidGenome(f"{where}{on}: rotation must be 0, 1, 2 or 3 quarter turns, "
                                f"got {n.rotation!r}")
        if len(n.params) != mt.n_params:
            raise InvalidGenome(f"{where}{on}: a {n.type} has {mt.n_params} parameters, "
                                f"got {len(n.params)}")
        if mt.n_params:
            v = np.asarray(n.params, dtype=float)
            b = mt.param_bounds()
            bad = np.flatnonzero(~np.isfinite(v) | (v < b[:, 0]) | (v > b[:, 1]))
            if bad.size:
                i = int(bad[0])
                raise InvalidGenome(f"{where}{on}: parameter {i} = {float(v[i])!r} is outside "
                                    f"[{b[i, 0]:.4g}, {b[i, 1]:.4g}]")
        for f in n.children:
            if f not in mt.faces:
                why = (f" ({f!r} is where a {n.type} hangs from its parent)"
                       if f == ATTACH_FACE and not mt.is_root else "")
                raise InvalidGenome(f"{where}: face {f!r} cannot hold a child{why}; a "
                                    f"{n.type} has faces {list(mt.faces)}")
        if p.depth > genome.max_depth:
            raise InvalidGenome(f"{where}{on}: depth {p.depth} exceeds max_depth "
                                f"{genome.max_depth}")
        if p.cell in occupied:
            raise InvalidGenome(f"{where}{on} overlaps node {occupied[p.cell]!r}: both in "
                                f"lattice cell {p.cell}")
        occupied[p.cell] = p.path
        count += 1
        if count > genome.max_modules:
            raise InvalidGenome(f"{where}{on}: the body has more than max_modules = "
                                f"{genome.max_modules} modules")
    return genome


def _validate_brain(b: BrainParams) -> None:
    def inside(v: float, lo: float, hi: float) -> bool:
        return isinstance(v, (int, float)) and math.isfinite(v) and lo <= v <= hi

    if not inside(b.frequency, *FREQ_BOUNDS):
        raise InvalidGenome(f"brain frequency must be in {list(FREQ_BOUNDS)} Hz, "
                            f"got {b.frequency!r}")
    if not inside(b.coupling, *COUPLING_BOUNDS):
        raise InvalidGenome(f"brain coupling must be in {list(COUPLING_BOUNDS)}, "
                            f"got {b.coupling!r}")
    if len(b.weights) != N_NET_WEIGHTS:
        raise InvalidGenome(f"brain weights must have {N_NET_WEIGHTS} values, "
                            f"got {len(b.weights)}")
    w = np.asarray(b.weights, dtype=float)
    if not np.all(np.isfinite(w)) or w.min() < WEIGHT_BOUNDS[0] or w.max() > WEIGHT_BOUNDS[1]:
        raise InvalidGenome(f"brain weights must be finite and in {list(WEIGHT_BOUNDS)}")
