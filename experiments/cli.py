"""The ``robosphere`` command line.

``robosphere run [CONFIG] [--set KEY=VALUE]... [--seeds N | --seed S] [--out DIR]
[--backend local|ray] [--workers N] [--ray-address ADDR]``, ``robosphere resume RUN_DIR
[--backend local|ray] [--workers N] [--ray-address ADDR]``, ``robosphere plot RUN_DIR...
[--out DIR]``, ``robosphere show RUN_DIR``, ``robosphere list``.

Bad input exits with status 2 and one message on stderr, no traceback; Ctrl-C (or SIGTERM)
marks the run ``interrupted`` and exits with 130. :func:`main` installs its own SIGINT and
SIGTERM handlers before it reads the config, whatever the process inherited: a shell that
starts a background job (``make test &``, nohup, some CI runners) hands it SIGINT *ignored*,
and Python keeps an inherited "ignore", so without this Ctrl-C would be lost. A run
directory's ``meta.json`` with status ``running`` therefore means the handlers are in place.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
from pathlib import Path
from typing import Sequence

from experiments.config import ConfigError, bundled_configs, load
from experiments.runlog import RunData

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, status 2
        self.exit(EXIT_BAD_INPUT, f"robosphere: error: {message} (see '{self.prog} --help')\n")


def _build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="robosphere", description="Negotiating robot teams and evolving modular "
                "robots: run experiments, resume, plot and inspect their run directories.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    r = sub.add_parser("run", help="run an experiment config (default: the quick-start)",
                       description="Run CONFIG (a .toml path or a bundled config name; "
                       "default: the quick-start 'bargain1d') and write a run directory.")
    r.add_argument("config", nargs="?", default=None, help="config file or bundled name")
    r.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config key (dotted path, value in TOML syntax); repeatable")
    seeds = r.add_mutually_exclusive_group()
    seeds.add_argument("--seeds", type=int, metavar="N", help="run seeds 0..N-1")
    seeds.add_argument("--seed", type=int, metavar="S", help="run the single seed S")
    r.add_argument("--out", type=Path, default=Path("runs"), metavar="DIR",
                   help="output root; the run directory is created inside (default: runs/)")
    r.add_argument("--backend", default="local", choices=["local", "ray"],
                   help="run seeds in this process or as Ray tasks")
    r.add_argument("--workers", type=int, default=1, metavar="N",
                   help="CPUs for Ray / population evaluation (default 1)")
    r.add_argument("--ray-address", default=None, metavar="ADDR",
                   help="connect to an existing Ray cluster instead of starting one")

    s = sub.add_parser("resume", help="continue an interrupted run",
                       description="Finish a run that was interrupted, killed or failed.")
    s.add_argument("run_dir", type=Path)
    s.add_argument("--backend", default=None, help="local or ray (default: the run's own)")
    s.add_argument("--workers", type=int, default=None, metavar="N",
                   help="CPUs for Ray / population evaluation (default: the run's own)")
    s.add_argument("--ray-address", default=None, metavar="ADDR",
                   help="connect to an existing Ray cluster instead of starting one")

    pl = sub.add_parser("plot", help="write the default figures of runs as PNG",
                        description="Plot one run, or overlay several runs of the same kind.")
    pl.add_argument("run_dirs", type=Path, nargs="+")
    pl.add_argument("--out", type=Path, default=None, metavar="DIR",
                    help="where PNGs go (default: the first run's plots/)")

    sh = sub.add_parser("show", help="print a run's config, status and summary")
    sh.add_argument("run_dir", type=Path)

    sub.add_parser("list", help="list bundled configs, experiment kinds and environments")
    return p


def _flatten(value, prefix: str = "") -> list[tuple[str, str]]:
    if isinstance(value, dict) and value:
        out = []
        for k, v in value.items():
            out.extend(_flatten(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    if isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
        out = []
        for i, v in enumerate(value):
            out.extend(_flatten(v, f"{prefix}[{i}]"))
        return out
    text = json.dumps(value) if not isinstance(value, str) else value
    if len(text) > 100:
        text = text[:97] + "..."
    return [(prefix, text)]


def _table(title: str, rows: list[tuple[str, str]]) -> str:
    if not rows:
        return f"{title}\n  (none)\n"
    width = min(max(len(k) for k, _ in rows), 48)
    lines = [title] + [f"  {k:<{width}}  {v}" for k, v in rows]
    return "\n".join(lines) + "\n"


def _print_summary_line(path: Path) -> None:
    run_ = RunData.load(path)
    figs = {k: v for k, v in (run_.summary or {}).items() if k not in ("per_seed", "ci95")}
    brief = ", ".join(f"{k}={json.dumps(v)}" for k, v in list(figs.items())[:6]
                      if not isinstance(v, (dict, list)) or len(json.dumps(v)) < 40)
    print(f"run directory: {path}")
    if brief:
        print(f"summary: {brief}")
    plots = sorted((path / "plots").glob("*.png"))
    if plots:
        print("plots: " + ", ".join(str(p) for p in plots))
    if run_.meta.get("plot_error"):
        print(f"warning: plotting failed: {run_.meta['plot_error']}", file=sys.stderr)


def cmd_run(args: argparse.Namespace) -> int:
    from experiments import runner

    sets = list(args.sets)
    if args.seeds is not None:
        if args.seeds < 1:
            raise ConfigError(f"--seeds must be >= 1, got {args.seeds}")
        sets.append(f"seeds={args.seeds}")
    if args.seed is not None:
        if args.seed < 0:
            raise ConfigError(f"--seed must be >= 0, got {args.seed}")
        sets.append(f"seeds=[{args.seed}]")
    src, kind, cfg = load(args.config, sets)
    path = runner.start(kind, cfg, src.name, out_root=args.out, backend=args.backend,
                        workers=args.workers, ray_address=args.ray_address)
    _print_summary_line(path)
    return 0


def cmd_resume(args: argparse.Namespace) -> int:
    from experiments import runner
    from experiments.runlog import RunDir

    rd = RunDir(args.run_dir)
    if rd.is_run() and rd.meta().get("status") == "done":
        print(f"{rd.path}: nothing to resume (status done)")
    else:
        path, todo = runner.resume(args.run_dir, backend=args.backend, workers=args.workers,
                                   ray_address=args.ray_address)
        print(f"resumed seeds {todo}" if todo else f"{path}: summary and plots completed")
    _print_summary_line(rd.path)
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from experiments.registry import get_kind

    runs = []
    for d in args.run_dirs:
        try:
            runs.append(RunData.load(d))
        except FileNotFoundError as exc:
            raise ConfigError(str(exc)) from None
    kinds = {r.kind for r in runs}
    if len(kinds) != 1:
        raise ConfigError(f"runs of different kinds cannot be overlaid: {sorted(kinds)}")
    for r in runs:
        if not r.records and not r.summary:
            raise ConfigError(f"{r.path} has no records yet (status "
                              f"{r.meta.get('status')}); nothing to plot")
    kind = get_kind(kinds.pop())
    if kind.plot is None:
        raise ConfigError(f"kind {kind.name!r} has no default plots")
    out = args.out if args.out is not None else runs[0].path / "plots"
    paths = kind.plot(runs, out)
    for p in paths:
        print(p)
    return 0


def cmd_show(args: argparse.Namespace) -> int:
    try:
        run_ = RunData.load(args.run_dir)
    except FileNotFoundError as exc:
        raise ConfigError(str(exc)) from None
    meta = run_.meta
    status_rows = [(k, str(meta.get(k))) for k in ("kind", "status", "started", "ended",
                                                    "backend", "robosphere_version",
                                                    "git_commit", "error") if meta.get(k)]
    status_rows.append(("records", str(len(run_.records))))
    print(_table(f"run {run_.path}", status_rows))
    print(_table("config", _flatten(run_.config)))
    summary = dict(run_.summary or {})
    summary.pop("per_seed", None)
    ci = summary.pop("ci95", {})
    rows = _flatten(summary)
    rows = [(k, f"{v}   (95% CI {ci[k][0]:.4g} .. {ci[k][1]:.4g})" if k in ci else v)
            for k, v in rows]
    print(_table("summary" if run_.summary else "summary (none yet)", rows))
    return 0


def cmd_list(args: argparse.Namespace) -> int:
    from envs.registration import available_envs
    from experiments.registry import load_kinds

    configs = bundled_configs()
    print(_table("bundled configs (robosphere run NAME)",
                 [(name, desc) for name, (_, desc) in configs.items()]))
    print(_table("experiment kinds", [(k.name, k.description)
                                      for k in sorted(load_kinds().values(),
                                                      key=lambda k: k.name)]))
    envs = available_envs()
    rows = [(i, "gymnasium") for i in envs["gymnasium"]] + \
           [(i, "pettingzoo") for i in envs["pettingzoo"]]
    print(_table("environments", rows))
    return 0


COMMANDS = {"run": cmd_run, "resume": cmd_resume, "plot": cmd_plot, "show": cmd_show,
            "list": cmd_list}


def _interrupt(signum, frame):  # pragma: no cover - exercised through subprocess tests
    raise KeyboardInterrupt


def _install_handlers() -> dict[int, object]:
    """SIGINT and SIGTERM raise KeyboardInterrupt from now on; returns the previous handlers.

    Only possible in the main thread (``signal.signal`` refuses elsewhere): a CLI called from
    another thread keeps the handlers it has."""
    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            previous[sig] = signal.signal(sig, _interrupt)
        except ValueError:  # not the main thread
            break
    return previous


def main(argv: Sequence[str] | None = None) -> int:
    args = _build_parser().parse_args(argv)
    previous = _install_handlers()
    try:
        return COMMANDS[args.command](args)
    except ConfigError as exc:
        print(f"robosphere: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("robosphere: interrupted; continue with 'robosphere resume RUN_DIR'",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
