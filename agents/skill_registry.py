"""Skills by name, and their measured figures (success rate, time per use) read from runs.

A *skill* is something a robot carries that a task part may need (pose estimation for an
inspection, bin picking for a pick). What a skill is worth to the robot that carries it is
*measured*, never typed in: each registered skill names the experiment kind that measures it
and a function that reads its two figures — success rate and time per use — from that
kind's ``summary.json``. A config names skills; a new skill plugs in with
:func:`register_skill` (a name, the measuring kind, a reader of its summary) and the
negotiation code never changes: tasks ask for skills by name and the utility
(:func:`agents.utility.evaluate_part`) prices ``uses × time_per_use / success_rate``.

Where the figures come from:

- a run directory of the measuring kind (``summary.json``, written by the runner: either one
  seed's figures or ``{"seeds": {...}}``/``{"per_seed": [...]}`` aggregates; the reader finds
  the per-seed summaries and averages success rate and time over seeds);
- a figures file (JSON) that bundles figures read that way, with where each came from:
  ``{"skills": {"<skill>": {"<variant>": {"success_rate", "time_per_use_s", "trials",
  "source": {...}}}}}``. The bundled file ``agents/data/skill_figures.json`` was produced by
  running the skills' own kinds (its ``"produced_by"`` key holds the commands; see
  README.md, "Where the figures come from"). Variants let one skill carry several measured set-ups (the
  ``binpick`` kind with full vs coarse vision, for example).

Choices: ``time_per_use_s`` is the measured mean time of one attempt (s; wall clock for the
vision part, plus simulated arm motion for bin picking); a use succeeds with probability
``success_rate``, attempts are independent, so one success costs ``1 / success_rate``
attempts on average (geometric). Figures are rounded to 6 significant digits when bundled so
that the file is stable text.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

__all__ = ["MissingRunError", "SkillFigure", "SkillSpec", "SKILLS", "register_skill", "skill_spec", "figure_from_summary",
           "figure_from_run", "load_figures_file", "bundled_figures", "BUNDLED_FIGURES", "resolve_figure"]

#: the committed figures file (produced by running the skills' kinds; see its "produced_by")
BUNDLED_FIGURES = Path(__file__).resolve().parent / "data" / "skill_figures.json"


class MissingRunError(FileNotFoundError, ValueError):
    """A run directory, its summary or a figures file that should exist does not (a
    ``ValueError`` too, so configs that name it fail like any bad value)."""


@dataclass(frozen=True)
class SkillFigure:
    """Measured figures of one skill on one robot: ``success_rate`` in [0, 1] per attempt,
    ``time_per_use_s`` (s) per attempt, over ``trials`` attempts; ``source`` says where they
    were read (run directory, kind, variant) as a tuple of (key, value) pairs.

    ``compute_s`` (s) is the compute wall time of one attempt without any simulated motion
    (bin picking: capture + pre-processing + matching + planning, not the arm's trajectory;
    pose estimation: the solve itself); ``None`` means ``time_per_use_s``. ``ci95`` is the
    Wilson 95 % interval ``(lo, hi)`` of the success rate, or ``None`` when not measured.
    Neither takes part in equality (like ``source``), so figures compare as before."""

    name: str
    success_rate: float
    time_per_use_s: float
    trials: int = 0
    source: tuple[tuple[str, str], ...] = field(default=(), compare=False)
    compute_s: float | None = field(default=None, compare=False)
    ci95: tuple[float, float] | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"skill name must be a non-empty string, got {self.name!r}")
        object.__setattr__(self, "name", self.name.lower())
        for what in ("success_rate", "time_per_use_s"):
            v = getattr(self, what)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(float(v)):
                raise TypeError(f"skill {self.name!r}: {what} must be a number, got {v!r}")
            object.__setattr__(self, what, float(v))
        if not 0.0 <= self.success_rate <= 1.0:
            raise ValueError(f"skill {self.name!r}: success_rate must be in [0, 1], got {self.success_rate}")
        if not (0.0 <= self.time_per_use_s < math.inf):
            raise ValueError(f"skill {self.name!r}: time_per_use_s must be finite and >= 0, got {self.time_per_use_s}")
        if int(self.trials) < 0:
            raise ValueError(f"skill {self.name!r}: trials must be >= 0, got {self.trials}")
        object.__setattr__(self, "trials", int(self.trials))
        c = self.time_per_use_s if self.compute_s is None else self.compute_s
        if isinstance(c, bool) or not isinstance(c, (int, float)) or not 0.0 <= float(c) < math.inf:
            raise ValueError(f"skill {self.name!r}: compute_s must be finite and >= 0, got {c!r}")
        object.__setattr__(self, "compute_s", float(c))
        if self.ci95 is not None:
            try:
                lo, hi = (float(x) for x in self.ci95)
            except (TypeError, ValueError):
                raise ValueError(f"skill {self.name!r}: ci95 must be a pair [lo, hi], got {self.ci95!r}") from None
            if not 0.0 <= lo <= hi <= 1.0:
                raise ValueError(f"skill {self.name!r}: ci95 must satisfy 0 <= lo <= hi <= 1, got {self.ci95!r}")
            object.__setattr__(self, "ci95", (lo, hi))
        src = self.source
        if isinstance(src, Mapping):
            src = tuple((str(k), str(v)) for k, v in src.items())
        object.__setattr__(self, "source", tuple(src))

    def expected_attempts(self) -> float:
        """Attempts per success, 1 / success_rate (geometric); ``inf`` when it never succeeds."""
        return 1.0 / self.success_rate if self.success_rate > 0 else math.inf

    def expected_time_s(self, uses: float = 1.0) -> float:
        """Expected time (s) for ``uses`` successful uses: uses * time_per_use / success_rate."""
        return uses * self.time_per_use_s * self.expected_attempts() if uses else 0.0

    def to_dict(self) -> dict:
        return {"name": self.name, "success_rate": self.success_rate, "time_per_use_s": self.time_per_use_s,
                "trials": self.trials, "source": dict(self.source), "compute_s": self.compute_s,
                "ci95": None if self.ci95 is None else list(self.ci95)}


@dataclass(frozen=True)
class SkillSpec:
    """A registered skill: ``name``, the experiment ``kind`` whose runs measure it, a
    ``reader(summary) -> (success_rate, time_per_use_s, trials)`` of one seed's summary, and a
    one-line ``description``."""

    name: str
    kind: str
    reader: Callable[[Mapping[str, Any]], tuple[float, float, int]]
    description: str = ""


def _pose_reader(s: Mapping[str, Any]) -> tuple[float, float, int]:
    """``pose`` kind: EvoPose's static benchmark (``static.evopose``): success rate over all
    solves and mean wall time per solve (one frame)."""
    try:
        e = s["static"]["evopose"]
        return float(e["success_rate"]), float(e["wall_s"]), int(e["n"])
    except (KeyError, TypeError):
        raise ValueError("pose summary has no static.evopose figures (run the pose kind with "
                         "'evopose' among its methods)") from None


def _binpick_reader(s: Mapping[str, Any]) -> tuple[float, float, int]:
    """``binpick`` kind: the skill's own record (``skill``: attempts, successes, mean_pick_s)."""
    try:
        k = s["skill"]
        if not k["attempts"]:
            raise ValueError("binpick summary has no attempts")
        return float(k["successes"]) / float(k["attempts"]), float(k["mean_pick_s"]), int(k["attempts"])
    except (KeyError, TypeError):
        raise ValueError("binpick summary has no skill figures (skill.attempts/successes/mean_pick_s)") from None


SKILLS: dict[str, SkillSpec] = {}


def register_skill(spec: SkillSpec, *, replace: bool = False) -> SkillSpec:
    """Add a skill to the registry (a config may then name it); ``replace`` to override."""
    if not isinstance(spec, SkillSpec):
        raise TypeError(f"register_skill needs a SkillSpec, got {type(spec).__name__}")
    name = spec.name.lower()
    if name in SKILLS and not replace:
        raise ValueError(f"skill {name!r} is already registered")
    SKILLS[name] = spec
    return spec


register_skill(SkillSpec("pose_estimation", "pose", _pose_reader,
                         "EvoPose model-based pose estimation; one use = one frame solved"))
register_skill(SkillSpec("bin_picking", "binpick", _binpick_reader,
                         "PPF pose + grasp from a bin with the 5-DOF arm; one use = one pick"))


def skill_spec(name: str) -> SkillSpec:
    """The registered skill ``name``; a clear error naming the registered skills otherwise."""
    if not isinstance(name, str):
        raise TypeError(f"skill name must be a string, got {name!r}")
    try:
        return SKILLS[name.lower()]
    except KeyError:
        raise ValueError(f"unknown skill {name!r}; registered skills: {sorted(SKILLS)}") from None


def _seed_summaries(summary: Mapping[str, Any]) -> list[Mapping[str, Any]]:
    """The per-seed summaries inside a run's summary.json (or the summary itself)."""
    for key in ("per_seed", "seeds"):
        v = summary.get(key) if isinstance(summary, Mapping) else None
        if isinstance(v, list) and v and all(isinstance(x, Mapping) for x in v):
            return list(v)
        if isinstance(v, Mapping) and v and all(isinstance(x, Mapping) for x in v.values()):
            return list(v.values())
    return [summary]


def figure_from_summary(name: str, summary: Mapping[str, Any], source: Mapping[str, str] | None = None) -> SkillFigure:
    """Read skill ``name``'s figures from a summary of its measuring kind (success rate and
    time averaged over seeds, weighted by trials)."""
    spec = skill_spec(name)
    rows = [spec.reader(s) for s in _seed_summaries(summary)]
    n = sum(r[2] for r in rows)
    w = [r[2] / n if n else 1.0 / len(rows) for r in rows]
    sr = sum(wi * r[0] for wi, r in zip(w, rows))
    t = sum(wi * r[1] for wi, r in zip(w, rows))
    compute = None
    stages = [s.get("stage_s") for s in _seed_summaries(summary)]
    if spec.kind == "binpick" and all(isinstance(x, Mapping) and "motion" in x for x in stages):
        # the vision host's compute per pick: every stage but the simulated arm motion
        compute = max(0.0, t - sum(wi * float(x["motion"]) for wi, x in zip(w, stages)))
    return SkillFigure(spec.name, min(max(sr, 0.0), 1.0), t, n, tuple((source or {}).items()),
                       compute_s=compute)


def figure_from_run(name: str, run_dir: str | Path) -> SkillFigure:
    """Skill ``name``'s figures from a run directory of its measuring kind (``summary.json``;
    the kind in ``config.toml`` must be the skill's)."""
    import tomllib

    spec = skill_spec(name)
    d = Path(run_dir)
    if not d.is_dir():
        raise MissingRunError(f"skill {spec.name!r}: run directory {str(d)!r} does not exist")
    sp = d / "summary.json"
    if not sp.is_file():
        raise MissingRunError(f"skill {spec.name!r}: {str(sp)!r} is missing (is the run finished?)")
    cp = d / "config.toml"
    if cp.is_file():
        kind = tomllib.loads(cp.read_text()).get("kind")
        if kind != spec.kind:
            raise ValueError(f"skill {spec.name!r} is measured by kind {spec.kind!r}, but {str(d)!r} "
                             f"is a {kind!r} run")
    try:
        summary = json.loads(sp.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{str(sp)!r} is not valid JSON: {e}") from None
    return figure_from_summary(spec.name, summary, {"run": str(d), "kind": spec.kind})


def load_figures_file(path: str | Path) -> dict[str, dict[str, SkillFigure]]:
    """Figures file -> {skill: {variant: SkillFigure}} (see module docstring for the format)."""
    p = Path(path)
    if not p.is_file():
        raise MissingRunError(f"skill figures file {str(p)!r} does not exist")
    data = json.loads(p.read_text())
    skills = data.get("skills") if isinstance(data, Mapping) else None
    if not isinstance(skills, Mapping):
        raise ValueError(f"{str(p)!r}: expected a top-level 'skills' table")
    out: dict[str, dict[str, SkillFigure]] = {}
    for name, variants in skills.items():
        skill_spec(name)
        if not isinstance(variants, Mapping) or not variants:
            raise ValueError(f"{str(p)!r}: skills.{name} must map variant names to figures")
        out[name.lower()] = {}
        for var, f in variants.items():
            try:
                src = {"file": p.name, "variant": var, **{k: str(v) for k, v in f.get("source", {}).items()}}
                ci = f.get("ci95")
                out[name.lower()][var] = SkillFigure(name, f["success_rate"], f["time_per_use_s"],
                                                     f.get("trials", 0), tuple(src.items()),
                                                     compute_s=f.get("compute_s"),
                                                     ci95=None if ci is None else tuple(ci))
            except (KeyError, AttributeError):
                raise ValueError(f"{str(p)!r}: skills.{name}.{var} needs success_rate and time_per_use_s") from None
    return out


_BUNDLED: dict[str, dict[str, SkillFigure]] | None = None


def bundled_figures() -> dict[str, dict[str, SkillFigure]]:
    """The committed figures (:data:`BUNDLED_FIGURES`), read once."""
    global _BUNDLED
    if _BUNDLED is None:
        _BUNDLED = load_figures_file(BUNDLED_FIGURES)
    return _BUNDLED


def resolve_figure(name: str, source: str | Mapping[str, Any] | None = None,
                   figures: Mapping[str, Mapping[str, SkillFigure]] | None = None) -> SkillFigure:
    """The measured figure of skill ``name`` from ``source``:

    - ``None`` or ``"default"``: the ``default`` variant of the figures (bundled unless given);
    - another string: that variant of the figures;
    - ``{"run": DIR}``: read from that run directory of the skill's measuring kind;
    - ``{"file": PATH, "variant": V}``: variant V (default ``"default"``) of a figures file.
    """
    spec = skill_spec(name)
    if isinstance(source, Mapping):
        unknown = set(source) - {"run", "file", "variant"}
        if unknown:
            raise ValueError(f"skill {spec.name!r} source: unknown key(s) {sorted(unknown)}; allowed: run, file, variant")
        if "run" in source:
            return figure_from_run(spec.name, source["run"])
        if "file" in source:
            figures = load_figures_file(source["file"])
            source = source.get("variant", "default")
        else:
            source = source.get("variant", "default")
    if source is None:
        source = "default"
    if not isinstance(source, str):
        raise TypeError(f"skill {spec.name!r} source must be a variant name or a table, got {source!r}")
    table = bundled_figures() if figures is None else figures
    variants = table.get(spec.name)
    if not variants:
        raise ValueError(f"no measured figures for skill {spec.name!r} (measure it with the "
                         f"{spec.kind!r} kind and name its run: {{run = \"DIR\"}})")
    if source not in variants:
        raise ValueError(f"skill {spec.name!r} has no measured variant {source!r}; available: {sorted(variants)}")
    return variants[source]


def write_figures_file(path: str | Path, runs: Mapping[tuple[str, str], str | Path],
                       produced_by: list[str] | None = None) -> dict:
    """Read ``{(skill, variant): run_dir}`` from their run directories and write a figures file
    (rounded to 6 significant digits; each entry keeps its run's kind, config and git commit)."""
    import tomllib

    out: dict[str, Any] = {"produced_by": list(produced_by or []), "skills": {}}
    for (skill, variant), run in runs.items():
        f = figure_from_run(skill, run)
        meta_p = Path(run) / "meta.json"
        meta = json.loads(meta_p.read_text()) if meta_p.is_file() else {}
        cfg = tomllib.loads((Path(run) / "config.toml").read_text())
        src = {"kind": skill_spec(skill).kind, "run": Path(run).name,
               "config": json.dumps(cfg, sort_keys=True, separators=(",", ":")),
               **{k: str(meta[k]) for k in ("git_commit", "commit", "started", "start") if k in meta}}
        out["skills"].setdefault(f.name, {})[variant] = {
            "success_rate": float(f"{f.success_rate:.6g}"), "time_per_use_s": float(f"{f.time_per_use_s:.6g}"),
            "trials": f.trials, "source": src}
    Path(path).write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")
    return out


def _main(argv: list[str] | None = None) -> int:
    """``python -m agents.skill_registry OUT.json SKILL:VARIANT=RUN_DIR ...``: bundle figures."""
    import sys

    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) < 2:
        print("usage: python -m agents.skill_registry OUT.json SKILL:VARIANT=RUN_DIR ...", file=sys.stderr)
        return 2
    runs = {}
    for a in args[1:]:
        key, _, run = a.partition("=")
        skill, _, variant = key.partition(":")
        runs[(skill, variant or "default")] = run
    write_figures_file(args[0], runs, produced_by=[" ".join(["python -m agents.skill_registry", *args])])
    print(f"wrote {args[0]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(_main())
