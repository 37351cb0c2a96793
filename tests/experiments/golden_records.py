"""Reference records of a few kinds, kept so that a refactor can show it changed nothing.

``CASES`` names a bundled config and ``--set`` overrides small enough for the test suite.
``python -m tests.experiments.golden_records`` rewrites ``data/golden_records.json`` from the
current code; do that only for a change that is meant to change records, and say so in the
commit. ``tests/experiments/test_golden_records.py`` runs the same cases and compares.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from experiments.config import load
from experiments.runlog import SeedLog

GOLDEN = Path(__file__).resolve().parent / "data" / "golden_records.json"

CASES: dict[str, tuple[str, list[str]]] = {
    "bargain1d": ("bargain1d", []),
    "negotiate": ("negotiate", ["max_rounds=40"]),
    "mission": ("mission", ["max_time_s=40.0", "map.random_obstacles=1"]),
    "satellite": ("satellite", ["mission.max_time_s=40.0",
                                "methods=['evopose', 'ground_truth']", "budget=2000",
                                "frame_budget=300"]),
    "ecosystem": ("ecosystem", ["ticks=150", "record_every=30", "checkpoint_every=150"]),
    "team_mission": ("team_mission", ["methods=['negotiation', 'auction']", "gif=false"]),
    "pose": ("pose", ["static.models=['cube']", "static.missing_rate=[0.0]",
                      "static.false_positive_rate=[0.0]", "static.distance=[3.0, 3.5]",
                      "methods=['evopose', 'solvepnp_known_correspondences']",
                      "budget=3000", "tracking.frames=3", "tracking.frame_budget=300",
                      "tracking.methods=['evopose']"]),
}


class _Collect(SeedLog):
    """A seed log that keeps the records in memory instead of a run directory."""

    def __init__(self) -> None:
        super().__init__(None, 0)
        self.rows: list[dict] = []

    def record(self, *args: Any, **kw: Any) -> Any:
        self.rows.append({**(args[0] if args else {}), **kw})
        return super().record(*args, **kw)


def _strip(value: Any) -> Any:
    """JSON round trip without wall-clock fields (they differ between runs by design)."""
    if isinstance(value, dict):
        return {k: _strip(v) for k, v in value.items()
                if not (k.startswith("wall") or k.endswith("wall_s") or k == "compute_s")}
    if isinstance(value, (list, tuple)):
        return [_strip(v) for v in value]
    return value


def run_case(name: str) -> dict:
    """Run one case's seed 0 in memory: ``{"records": [...], "summary": {...}}``."""
    config, sets = CASES[name]
    _, kind, cfg = load(config, sets)
    log = _Collect()
    summary = kind.run(cfg, 0, log)
    return json.loads(json.dumps(_strip({"records": log.rows, "summary": summary}),
                                 default=str))


def differences(a: Any, b: Any, where: str = "", rel: float = 1e-7) -> list[str]:
    """Paths where ``a`` and ``b`` differ; floats compare to a relative ``rel``."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = [f"{where}.{k}: only in one" for k in sorted(set(a) ^ set(b))]
        for k in sorted(set(a) & set(b)):
            out += differences(a[k], b[k], f"{where}.{k}", rel)
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{where}: {len(a)} items against {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in differences(x, y, f"{where}[{i}]", rel)]
    if isinstance(a, float) or isinstance(b, float):
        if isinstance(a, (int, float)) and isinstance(b, (int, float)) and (
                math.isclose(a, b, rel_tol=rel, abs_tol=1e-9) or (math.isnan(a) and math.isnan(b))):
            return []
    elif a == b:
        return []
    return [f"{where}: {a!r} against {b!r}"]


if __name__ == "__main__":
    GOLDEN.write_text(json.dumps({n: run_case(n) for n in CASES}, indent=None,
                                 sort_keys=True) + "\n")
    print(f"wrote {GOLDEN}")
