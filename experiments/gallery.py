"""Regenerate the README gallery: run every bundled config and copy its plots.

``python -m experiments.gallery [NAME ...] [--dest docs/gallery]`` (or ``make gallery``) runs
each named bundled config (default: all) with its own seeds into a temporary directory and
copies ``plots/*.png`` (and any ``*.gif`` a config asks for) to ``DEST/<config>__<figure>`` (the run directory's name, which
holds a timestamp, is taken out of figure names so that a rerun replaces the same files).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

from experiments import runner
from experiments.config import bundled_configs, load


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Run bundled configs and collect their plots.")
    ap.add_argument("names", nargs="*", help="bundled config names (default: all)")
    ap.add_argument("--dest", type=Path, default=Path("docs/gallery"))
    args = ap.parse_args(argv)
    names = args.names or list(bundled_configs())
    args.dest.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            src, kind, cfg = load(name)
            path = runner.start(kind, cfg, src.name, out_root=Path(tmp))
            for png in sorted([*(path / "plots").glob("*.png"), *(path / "plots").glob("*.gif")]):
                figure = png.name.replace(f"{path.name}_", "").replace(f"_{path.name}", "")
                target = args.dest / f"{name}__{figure}"
                shutil.copyfile(png, target)
                print(target)
    return 0


if __name__ == "__main__":
    sys.exit(main())
