"""The runner: from a validated config to a finished run directory.

Seeds run one after another in this process (``backend="local"``) or as Ray tasks
(``backend="ray"``), one task per seed, on a local Ray started with ``workers`` CPUs or on
the cluster at ``ray_address``. Records reach ``metrics.jsonl`` in seed order on both
backends: streamed line by line locally; with Ray, each task streams its seed's records to
``partial/S.jsonl`` and the driver moves them into metrics.jsonl when the seed's task returns,
in seed order, so the same config and seeds give the same file either way, and a killed Ray
run resumes from its checkpoints like a local one. Ray tasks write checkpoints and partial
records straight into the run directory, which assumes the workers share its file system
(true for a local Ray; mount it on a cluster).

``workers`` and ``backend`` are also handed to each seed's :class:`SeedLog`, so kinds that
evaluate populations can scale out their evaluations (``evolution.evaluators``).
"""

from __future__ import annotations

import json
import os
import shutil
import time
import tomllib
from pathlib import Path
from typing import Any

from experiments.config import ConfigError, to_toml, validate
from experiments.jsonio import atomic_write_json
from experiments.registry import ExperimentConfig, Kind, get_kind
from experiments.runlog import RunData, RunDir, SeedLog
from experiments.summary import summarise

BACKENDS = ("local", "ray")


def new_run_path(out_root: Path, name: str) -> Path:
    """A fresh directory name ``OUT/NAME-YYYYmmdd-HHMMSS[-n]`` that does not exist yet."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = Path(out_root) / f"{name}-{stamp}"
    path, n = base, 1
    while path.exists():
        n += 1
        path = base.with_name(f"{base.name}-{n}")
    return path


def _check_backend(backend: str, workers: int) -> None:
    if backend not in BACKENDS:
        raise ConfigError(f"--backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers}")
    if backend == "ray":
        try:
            import ray  # noqa: F401
        except ImportError:
            raise ConfigError("--backend ray needs Ray, which is not installed; install the "
                              "extra: pip install 'robosphere[ray]'") from None


def start(kind: Kind, cfg: ExperimentConfig, name: str, *, out_root: Path = Path("runs"),
          backend: str = "local", workers: int = 1, ray_address: str | None = None,
          run_path: Path | None = None) -> Path:
    """Create the run directory for a validated config and run every seed."""
    _check_backend(backend, workers)
    path = run_path if run_path is not None else new_run_path(out_root, name)
    text = to_toml(cfg)
    try:
        rd = RunDir.create(path, text, kind.name, backend)
        rd.update_meta(workers=workers, ray_address=ray_address, config_name=name)
        _execute(rd, kind, cfg, list(cfg.seeds), {}, backend, workers, ray_address)
    except KeyboardInterrupt:  # also a Ctrl-C between creating the directory and the first seed
        rd = RunDir(path)
        if rd.meta_path.exists() and rd.meta().get("status") == "running":
            rd.set_status("interrupted")
        raise
    return path


def _pid_alive(pid: Any) -> bool:
    if not isinstance(pid, int) or pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def load_run_config(rd: RunDir) -> tuple[Kind, ExperimentConfig]:
    try:
        data = tomllib.loads(rd.config_path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{rd.config_path} is not valid TOML: {exc}") from None
    return validate(data, str(rd.config_path))


def resume(path: Path, *, backend: str | None = None, workers: int | None = None,
           ray_address: str | None = None) -> tuple[Path, list[int]]:
    """Finish an interrupted, failed or killed run; returns (path, the seeds that were run).

    Finished seeds keep their records. Unfinished seeds continue from their checkpoint (for
    resumable kinds), keeping the records the checkpoint covers (in metrics.jsonl, or in the
    partial files of a killed Ray run: :meth:`RunDir.seed_records`), or restart from scratch
    when some of those records are missing. A run may be resumed on the other backend.
    """
    rd = RunDir(Path(path))
    if not rd.is_run():
        raise ConfigError(f"{path} is not a robosphere run directory (no meta.json and "
                          "config.toml)")
    meta = rd.meta()
    if meta.get("status") == "done":
        return rd.path, []
    if meta.get("status") == "running" and _pid_alive(meta.get("pid")):
        raise ConfigError(f"{path} is still running (pid {meta['pid']}); stop it first")
    kind, cfg = load_run_config(rd)
    backend = backend if backend is not None else meta.get("backend", "local")
    workers = workers if workers is not None else int(meta.get("workers", 1))
    _check_backend(backend, workers)
    finished = rd.finished_seeds()
    keep: dict[int, int | None] = {s: None for s in finished}
    todo = [s for s in cfg.seeds if s not in finished]
    records = rd.records()
    for s in todo:
        if kind.resumable:
            ckpt = SeedLog(rd.path, s).checkpoint_dir
            state = ckpt / "state.json"
            if state.exists():
                n = int(json.loads(state.read_text())["n_records"])
                if len(rd.seed_records(s, records)) >= n:
                    keep[s] = n
                else:
                    # The checkpoint covers records that were lost (a Ray run from before
                    # partial files, or files edited by hand): continuing from it would
                    # lose them, so the seed restarts from scratch.
                    shutil.rmtree(ckpt)
    rd.prune_for_resume(keep, into_partial=tuple(todo) if backend == "ray" else ())
    rd.set_status("running")
    rd.update_meta(backend=backend, workers=workers)
    _execute(rd, kind, cfg, todo, {s: n for s, n in keep.items() if n is not None and s in todo},
             backend, workers, ray_address)
    return rd.path, todo


def _run_seed_streamed(kind_name: str, cfg_data: dict, seed: int, run_dir: str,
                       n_kept: int, workers: int, backend: str) -> dict:
    """One seed in a worker process: records are streamed to the seed's partial file, which
    already holds the ``n_kept`` records its checkpoint covers; returns the figures."""
    kind = get_kind(kind_name)
    cfg = kind.schema.model_validate(cfg_data)
    rd = RunDir(Path(run_dir))
    path = rd.partial_path(seed)
    path.parent.mkdir(exist_ok=True)
    with open(path, "a", encoding="utf-8") as sink:
        log = SeedLog(rd.path, seed, sink=sink, workers=workers, backend=backend,
                      show_progress=False)
        log.n_records = n_kept
        return kind.run(cfg, seed, log)


def _execute(rd: RunDir, kind: Kind, cfg: ExperimentConfig, seeds: list[int],
             kept_counts: dict[int, int], backend: str, workers: int,
             ray_address: str | None) -> None:
    try:
        if backend == "ray":
            _execute_ray(rd, kind, cfg, seeds, kept_counts, workers, ray_address)
        else:
            with open(rd.metrics_path, "a", encoding="utf-8") as sink:
                for seed in seeds:
                    log = SeedLog(rd.path, seed, sink=sink, workers=workers, backend=backend)
                    log.n_records = kept_counts.get(seed, 0)
                    figures = kind.run(cfg, seed, log)
                    rd.write_seed_result(seed, figures)
        finished = rd.finished_seeds()
        per_seed = {s: finished[s] for s in cfg.seeds}
        summary = summarise(per_seed)
        if kind.aggregate is not None:
            summary.update(kind.aggregate(cfg, per_seed))
        atomic_write_json(rd.summary_path, summary)
    except KeyboardInterrupt:
        rd.set_status("interrupted")
        raise
    except BaseException as exc:
        rd.set_status("failed", error=f"{type(exc).__name__}: {exc}")
        raise
    plot_error = None
    if kind.plot is not None:
        try:
            kind.plot([RunData.load(rd.path)], rd.plots_dir)
        except Exception as exc:  # a figure that fails must not fail the run's data
            plot_error = f"{type(exc).__name__}: {exc}"
    rd.set_status("done")
    if plot_error:
        rd.update_meta(plot_error=plot_error)


def _execute_ray(rd: RunDir, kind: Kind, cfg: ExperimentConfig, seeds: list[int],
                 kept_counts: dict[int, int], workers: int, ray_address: str | None) -> None:
    import ray

    from experiments.jsonio import dumps, read_jsonl

    started_here = False
    if not ray.is_initialized():
        if ray_address:
            ray.init(address=ray_address, log_to_driver=False)
        else:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False,
                     configure_logging=False)
        started_here = True
    try:
        # No retries: a retried task would append to the partial file again; a seed whose
        # worker died fails the run instead, and resume continues it from its checkpoint.
        task = ray.remote(max_retries=0)(_run_seed_streamed)
        cfg_data = cfg.model_dump(mode="json")
        refs = {s: task.remote(kind.name, cfg_data, s, str(rd.path), kept_counts.get(s, 0),
                               workers, "ray") for s in seeds}
        with open(rd.metrics_path, "a", encoding="utf-8") as sink:
            for s in seeds:  # seed order, whatever order the tasks finish in
                figures = ray.get(refs[s])
                records = read_jsonl(rd.partial_path(s))[0]
                sink.write("".join(dumps(r) + "\n" for r in records))
                sink.flush()
                os.fsync(sink.fileno())
                rd.write_seed_result(s, figures)
                rd.partial_path(s).unlink()
    finally:
        if started_here:
            ray.shutdown()
