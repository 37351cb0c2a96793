"""Run directories: the durable log of an experiment.

Layout (DESIGN.md)::

    RUN_DIR/
      config.toml      resolved config (defaults filled in, seeds listed)
      meta.json        versions, platform, start/end, status: running|done|failed|interrupted
      metrics.jsonl    one JSON object a line, each with its ``seed``; appended and flushed
      summary.json     written atomically when the run ends
      seeds/S.json     a finished seed's figures (written atomically: the seed is done)
      partial/S.jsonl  the records of a seed still running as a Ray task (streamed and
                       flushed line by line; moved into metrics.jsonl when the seed ends)
      checkpoints/S/   a seed's last checkpoint (``state.json`` + ``arrays.npz``), for kinds
                       that resume
      plots/           PNG figures

Resume rule: a seed with ``seeds/S.json`` is done and its records are kept as they are. An
unfinished seed restarts from its checkpoint when it has one — its records past the
checkpoint's record count are dropped so nothing is duplicated — and from scratch otherwise
(all its records are dropped). A torn last line left by SIGKILL is dropped too. An unfinished
seed's records are those in metrics.jsonl followed by those in its ``partial/S.jsonl`` (a
Ray task's), so a killed Ray run resumes from its checkpoints as a local one does; a partial
file that repeats the seed's records in metrics.jsonl (a kill in the middle of a resume)
counts once.
"""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from experiments.jsonio import atomic_write_json, atomic_write_text, dumps, read_jsonl

STATUSES = ("running", "done", "failed", "interrupted")


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


class SeedLog:
    """What a kind's ``run(config, seed, log)`` writes through.

    ``record(**fields)`` appends one record (``seed`` is added); ``save_checkpoint(state)``
    stores a dict of JSON values and numpy arrays; ``load_checkpoint()`` returns the last one
    (or ``None``). ``progress(total, desc)`` is a tqdm bar, silent when stderr is not a
    terminal. ``workers``/``backend`` tell population evaluators how far they may scale out.
    """

    def __init__(
        self,
        run_dir: Path | None,
        seed: int,
        *,
        sink: Any = None,
        workers: int = 1,
        backend: str = "local",
        show_progress: bool | None = None,
    ) -> None:
        self.run_dir = Path(run_dir) if run_dir is not None else None
        self.seed = int(seed)
        self.workers = workers
        self.backend = backend
        self._sink = sink  # file object (streaming) or None (buffer in memory)
        self.records: list[dict] = []
        self.n_records = 0
        self._show_progress = show_progress

    # -- records -----------------------------------------------------------------------
    def record(self, fields: dict | None = None, /, **kw: Any) -> dict:
        """Append one record ``{"seed": seed, **fields}`` and flush it to disk."""
        rec = {"seed": self.seed}
        if fields:
            rec.update(fields)
        rec.update(kw)
        line = dumps(rec)
        if self._sink is not None:
            self._sink.write(line + "\n")
            self._sink.flush()
        else:
            self.records.append(json.loads(line))
        self.n_records += 1
        return rec

    # -- checkpoints -------------------------------------------------------------------
    @property
    def checkpoint_dir(self) -> Path | None:
        if self.run_dir is None:
            return None
        return self.run_dir / "checkpoints" / str(self.seed)

    def save_checkpoint(self, state: dict) -> None:
        """Save ``state`` (JSON values; numpy arrays go to an NPZ) atomically."""
        d = self.checkpoint_dir
        if d is None:
            return
        d.mkdir(parents=True, exist_ok=True)
        arrays = {k: v for k, v in state.items() if isinstance(v, np.ndarray)}
        plain = {k: v for k, v in state.items() if not isinstance(v, np.ndarray)}
        tmp_npz = d / ".arrays.tmp.npz"
        np.savez(tmp_npz, **arrays)
        os.replace(tmp_npz, d / "arrays.npz")
        # state.json is written last: it names the record count the arrays belong to.
        atomic_write_json(d / "state.json", {"n_records": self.n_records, "state": plain})

    def load_checkpoint(self) -> dict | None:
        """The last saved state (arrays restored), or ``None`` when there is none."""
        d = self.checkpoint_dir
        if d is None or not (d / "state.json").exists():
            return None
        meta = json.loads((d / "state.json").read_text())
        state = dict(meta["state"])
        if (d / "arrays.npz").exists():
            with np.load(d / "arrays.npz", allow_pickle=False) as z:
                state.update({k: z[k] for k in z.files})
        return state

    # -- progress ----------------------------------------------------------------------
    @contextmanager
    def progress(self, total: int | None, desc: str = "") -> Iterator[Any]:
        """A tqdm progress bar (disabled when stderr is not a terminal)."""
        from tqdm.auto import tqdm

        show = self._show_progress
        if show is None:
            show = sys.stderr.isatty()
        bar = tqdm(total=total, desc=desc, disable=not show, leave=False)
        try:
            yield bar
        finally:
            bar.close()


def library_versions() -> dict[str, str]:
    """Versions of robosphere's key libraries that are importable."""
    from importlib import metadata

    out = {}
    for name in ("robosphere", "numpy", "scipy", "shapely", "pymunk", "pybullet", "torch",
                 "gymnasium", "pettingzoo", "matplotlib", "pydantic", "ray"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return out


def git_commit() -> str | None:
    """The commit of the source tree robosphere runs from, when it is a git checkout."""
    import subprocess

    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True,
                             text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


class RunDir:
    """A run directory on disk (creation, meta updates, seed bookkeeping)."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)

    # paths
    @property
    def config_path(self) -> Path:
        return self.path / "config.toml"

    @property
    def meta_path(self) -> Path:
        return self.path / "meta.json"

    @property
    def metrics_path(self) -> Path:
        return self.path / "metrics.jsonl"

    @property
    def summary_path(self) -> Path:
        return self.path / "summary.json"

    @property
    def plots_dir(self) -> Path:
        return self.path / "plots"

    def seed_result_path(self, seed: int) -> Path:
        return self.path / "seeds" / f"{seed}.json"

    def partial_path(self, seed: int) -> Path:
        """Where a seed running as a Ray task streams its records."""
        return self.path / "partial" / f"{seed}.jsonl"

    def is_run(self) -> bool:
        return self.meta_path.exists() and self.config_path.exists()

    # creation
    @classmethod
    def create(cls, path: Path, config_toml: str, kind: str, backend: str) -> "RunDir":
        path = Path(path)
        path.mkdir(parents=True, exist_ok=False)
        rd = cls(path)
        for sub in ("plots", "checkpoints", "seeds"):
            (path / sub).mkdir()
        atomic_write_text(rd.config_path, config_toml)
        rd.metrics_path.touch()
        atomic_write_json(rd.meta_path, {
            "kind": kind,
            "status": "running",
            "robosphere_version": library_versions().get("robosphere", "unknown"),
            "git_commit": git_commit(),
            "python": sys.version.split()[0],
            "platform": platform.platform(),
            "machine": platform.machine(),
            "cpu_count": os.cpu_count(),
            "libraries": library_versions(),
            "backend": backend,
            "started": _now(),
            "ended": None,
            "pid": os.getpid(),
        })
        return rd

    # meta
    def meta(self) -> dict:
        return json.loads(self.meta_path.read_text())

    def update_meta(self, **fields: Any) -> None:
        meta = self.meta()
        meta.update(fields)
        atomic_write_json(self.meta_path, meta)

    def set_status(self, status: str, error: str | None = None) -> None:
        if status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {status!r}")
        fields: dict[str, Any] = {"status": status}
        if status != "running":
            fields["ended"] = _now()
        else:
            fields["resumed"] = _now()
            fields["ended"] = None
            fields["pid"] = os.getpid()
        if error is not None:
            fields["error"] = error
        self.update_meta(**fields)

    # seeds
    def finished_seeds(self) -> dict[int, dict]:
        out = {}
        d = self.path / "seeds"
        if d.exists():
            for p in d.glob("*.json"):
                try:
                    out[int(p.stem)] = json.loads(p.read_text())
                except (ValueError, json.JSONDecodeError):
                    continue
        return out

    def write_seed_result(self, seed: int, figures: dict) -> None:
        atomic_write_json(self.seed_result_path(seed), figures)

    def records(self) -> list[dict]:
        return read_jsonl(self.metrics_path)[0]

    def all_records(self) -> list[dict]:
        """Every record so far: metrics.jsonl's, and those of seeds still running as Ray
        tasks (their partial files, :meth:`seed_records`), so that a running Ray run can be
        shown and plotted."""
        records = self.records()
        pdir = self.path / "partial"
        if not pdir.exists():
            return records
        finished = self.finished_seeds()
        for p in sorted(pdir.glob("*.jsonl")):
            try:
                seed = int(p.stem)
            except ValueError:
                continue
            if seed not in finished:
                mine = self.seed_records(seed, records)
                records = [r for r in records if r.get("seed") != seed] + mine
        return records

    def seed_records(self, seed: int, records: list[dict] | None = None) -> list[dict]:
        """An unfinished seed's records so far: its records in metrics.jsonl (``records``:
        that file's records, already read) followed by its partial file's, torn lines
        dropped; when one of the two starts with the other (left so by a kill while they
        were being moved), the longer holds them all."""
        if records is None:
            records = self.records()
        on_file = [r for r in records if r.get("seed") == seed]
        p = self.partial_path(seed)
        partial = read_jsonl(p)[0] if p.exists() else []
        if on_file and partial[:len(on_file)] == on_file:
            return partial                 # the partial file repeats them (a kill mid-resume)
        if partial and on_file[:len(partial)] == partial:
            return on_file                 # ... or they repeat it (a kill mid-merge)
        return on_file + partial

    def prune_for_resume(self, keep: dict[int, int | None],
                         into_partial: tuple[int, ...] = ()) -> None:
        """Keep, per seed, its first ``keep[seed]`` records (see :meth:`seed_records`).

        ``keep[seed] is None`` keeps every record of that seed (a finished seed); a seed
        missing from ``keep`` loses all its records (it restarts from scratch). The kept
        records of the seeds in ``into_partial`` (about to run as Ray tasks) go to their
        partial files, the others' to metrics.jsonl, grouped by seed in seed order; partial
        files of other seeds are removed. Torn lines are dropped. Each file is rewritten
        atomically, partial files first, so a kill during resume loses nothing.
        """
        records = self.records()
        finished = [r for r in records if keep.get(r.get("seed"), 0) is None]
        unfinished = sorted(s for s, n in keep.items() if n is not None)
        kept = {s: self.seed_records(s, records)[:keep[s]] for s in unfinished}
        pdir = self.path / "partial"
        for s in into_partial:
            pdir.mkdir(exist_ok=True)
            atomic_write_text(self.partial_path(s),
                              "".join(dumps(r) + "\n" for r in kept.get(s, [])))
        atomic_write_text(self.metrics_path, "".join(
            [dumps(r) + "\n" for r in finished]
            + [dumps(r) + "\n" for s in unfinished if s not in into_partial for r in kept[s]]))
        if pdir.exists():
            for p in pdir.glob("*.jsonl"):
                if not any(p == self.partial_path(s) for s in into_partial):
                    p.unlink()


@dataclass
class RunData:
    """A finished (or partial) run loaded for plotting and showing."""

    path: Path
    kind: str
    config: dict
    meta: dict
    summary: dict | None
    records: list[dict] = field(default_factory=list)

    @property
    def label(self) -> str:
        return self.path.name

    @classmethod
    def load(cls, path: Path) -> "RunData":
        import tomllib

        rd = RunDir(path)
        if not rd.is_run():
            raise FileNotFoundError(f"{path} is not a robosphere run directory "
                                    "(no meta.json and config.toml)")
        config = tomllib.loads(rd.config_path.read_text())
        meta = rd.meta()
        summary = json.loads(rd.summary_path.read_text()) if rd.summary_path.exists() else None
        return cls(path=Path(path), kind=config.get("kind", meta.get("kind", "")), config=config,
                   meta=meta, summary=summary, records=rd.all_records())

    def records_of(self, seed: int | None = None, **match: Any) -> list[dict]:
        """Records of one seed (or all) whose fields equal ``match``."""
        out = []
        for r in self.records:
            if seed is not None and r.get("seed") != seed:
                continue
            if all(r.get(k) == v for k, v in match.items()):
                out.append(r)
        return out


def timer() -> float:
    """Monotonic seconds, for ``wall_*`` fields (excluded from determinism checks)."""
    return time.perf_counter()
