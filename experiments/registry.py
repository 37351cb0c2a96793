"""The experiment-kind registry.

A *kind* is a typed config schema (a pydantic model derived from :class:`ExperimentConfig`)
plus a ``run(config, seed, log) -> figures`` function, and optionally ``resume`` support
(through ``log.save_checkpoint`` / ``log.load_checkpoint``) and a default ``plot``.

Adding a kind touches one new module in ``experiments/kinds/``: the module builds a
:class:`Kind` and calls :func:`register` at import time; :func:`load_kinds` imports every
module of that package. Kinds that live outside robosphere (a researcher's own experiment)
are loaded from the modules named in the ``ROBOSPHERE_PLUGINS`` environment variable
(comma-separated import paths), so they run through the same CLI and run directories.
"""

from __future__ import annotations

import importlib
import os
import pkgutil
import sys
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterator

from pydantic import BaseModel, ConfigDict, Field, field_validator

from common.checks import no_bool_numbers

if TYPE_CHECKING:  # pragma: no cover
    from experiments.runlog import RunData, SeedLog


#: most seeds one run may cover, and the largest seed (a 32-bit unsigned integer, which every
#: random-number library robosphere uses accepts)
MAX_SEEDS = 100_000
MAX_SEED = 2**32 - 1


class _ConfigModel(BaseModel):
    """What every config table shares: unknown keys are errors, numbers are finite, and a
    boolean is not a number."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    _no_bool_numbers = field_validator("*", mode="before")(classmethod(no_bool_numbers))


class ExperimentConfig(_ConfigModel):
    """Keys every config has. Kinds subclass this and add their own typed fields.

    ``seeds`` is the list of seeds the run covers; a bare integer ``N`` in TOML means
    ``[0, ..., N-1]``; at most :data:`MAX_SEEDS` seeds, each in ``0..MAX_SEED``. Unknown keys
    are rejected (``extra="forbid"``), at every nesting level for sub-models that derive from
    :class:`StrictModel`; so are NaN and infinite numbers, and booleans given for numbers.
    """

    model_config = ConfigDict(extra="forbid", frozen=False, validate_assignment=True,
                              allow_inf_nan=False)

    kind: str = Field(description="the experiment kind (see `robosphere list`)")
    description: str = Field("", description="free text, kept in the run's config.toml")
    seeds: list[int] = Field(default_factory=lambda: [0],
                             description="seeds to run; a count N means 0..N-1")

    @field_validator("seeds", mode="before")
    @classmethod
    def _count_to_list(cls, v: Any) -> Any:
        if isinstance(v, int) and not isinstance(v, bool):
            if not 1 <= v <= MAX_SEEDS:
                raise ValueError(f"seeds as a count must be in 1..{MAX_SEEDS}, got {v}")
            return list(range(v))
        return v

    @field_validator("seeds")
    @classmethod
    def _seeds_valid(cls, v: list[int]) -> list[int]:
        if not v:
            raise ValueError("seeds must not be empty")
        if len(set(v)) != len(v):
            raise ValueError(f"seeds must be distinct, got {v}")
        if len(v) > MAX_SEEDS:
            raise ValueError(f"at most {MAX_SEEDS} seeds, got {len(v)}")
        if any(s < 0 or s > MAX_SEED for s in v):
            raise ValueError(f"seeds must be in 0..{MAX_SEED}, got {_short(v)}")
        return v


def _short(v: list) -> str:
    text = str(v)
    return text if len(text) <= 80 else text[:77] + "..."


class StrictModel(_ConfigModel):
    """Base for nested config tables: unknown keys are errors, numbers are finite."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


def list_field(default: list, description: str, **kw: Any) -> Any:
    """A list-valued config field whose default is a fresh copy of ``default`` (a
    ``default_factory``, so no two configs share one list)."""
    return Field(default_factory=lambda: list(default), description=description, **kw)


RunFn = Callable[[Any, int, "SeedLog"], dict]
PlotFn = Callable[[list["RunData"], Path], list[Path]]
AggregateFn = Callable[[Any, dict[int, dict]], dict]


@dataclass(frozen=True)
class Kind:
    """One experiment kind.

    ``run(config, seed, log)`` runs one seed, writes records with ``log.record(...)`` and
    returns the seed's summary figures (a JSON-able dict). ``resumable`` kinds save
    checkpoints with ``log.save_checkpoint`` and call ``log.load_checkpoint`` at start.
    ``plot(runs, out_dir)`` writes PNGs and returns their paths. ``aggregate(config,
    per_seed)`` (optional) returns cross-seed figures of the kind's own (medians, percentiles,
    counts by group) that the runner adds to ``summary.json`` next to the generic means.
    """

    name: str
    schema: type[ExperimentConfig]
    run: RunFn
    description: str
    plot: PlotFn | None = None
    resumable: bool = False
    aggregate: AggregateFn | None = None


_KINDS: dict[str, Kind] = {}
_LOADED = False


def register(kind: Kind) -> Kind:
    """Add ``kind`` to the registry (idempotent for the same object)."""
    existing = _KINDS.get(kind.name)
    if existing is not None and existing is not kind and existing.run is not kind.run:
        raise ValueError(f"experiment kind {kind.name!r} is registered twice")
    _KINDS[kind.name] = kind
    return kind


@contextmanager
def _quiet_banners() -> Iterator[None]:
    """Swallow the banner pybullet prints from C at import time, keep all other output.

    File descriptors 1 and 2 go to a temporary file while kind modules import; afterwards
    every line but pybullet's "build time" banner is written back where it was going.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    saved = {fd: os.dup(fd) for fd in (1, 2)}
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        try:
            for fd in (1, 2):
                os.dup2(tmp.fileno(), fd)
            yield
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            for fd, dup in saved.items():
                os.dup2(dup, fd)
                os.close(dup)
            tmp.seek(0)
            kept = [ln for ln in tmp.read().decode(errors="replace").splitlines(keepends=True)
                    if not ln.startswith("pybullet build time")]
            if kept:
                sys.stderr.write("".join(kept))


def _import_kind_module(module: str) -> None:
    with _quiet_banners():
        importlib.import_module(module)


def _plugin_modules() -> list[str]:
    return [m.strip() for m in os.environ.get("ROBOSPHERE_PLUGINS", "").split(",") if m.strip()]


def bundled_kind_modules() -> list[str]:
    """Names of the modules in ``experiments.kinds`` (each defines the kind of its name)."""
    import experiments.kinds as pkg

    return sorted(info.name for info in pkgutil.iter_modules(pkg.__path__)
                  if not info.name.startswith("_"))


def kind_names() -> list[str]:
    """Every kind's name, without importing the bundled kinds' modules (plugins are imported)."""
    for module in _plugin_modules():
        _import_kind_module(module)
    return sorted(set(bundled_kind_modules()) | set(_KINDS))


def load_kinds() -> dict[str, Kind]:
    """Import every kind module (bundled and plugins) and return the registry."""
    global _LOADED
    if not _LOADED:
        for name in bundled_kind_modules():
            _import_kind_module(f"experiments.kinds.{name}")
        for module in _plugin_modules():
            _import_kind_module(module)
        _LOADED = True
    return dict(_KINDS)


def get_kind(name: str) -> Kind:
    """The kind called ``name``, importing only its own module; ``KeyError`` if unknown.

    A bundled kind lives in ``experiments/kinds/<name>.py``; heavy libraries (torch,
    pybullet) are imported only for the kinds that run.
    """
    if name not in _KINDS and name in bundled_kind_modules():
        _import_kind_module(f"experiments.kinds.{name}")
    if name not in _KINDS:
        for module in _plugin_modules():
            _import_kind_module(module)
    if name not in _KINDS:
        raise KeyError(name)
    return _KINDS[name]
