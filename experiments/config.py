"""Loading, overriding and validating experiment configs.

A config is a TOML file with a top-level ``kind``; the kind's pydantic schema types every key.
Errors are raised as :class:`ConfigError` with one message that names the key path, the bad
value and what is allowed — the CLI prints it and exits with status 2. Nothing is created
on disk before a config has validated.

``--set a.b=VALUE`` overrides take VALUE in TOML syntax (``3``, ``0.5``, ``[1, 2]``,
``"text"``); a bare word that is not valid TOML is taken as a string, so
``--set mode=equilibrium`` works. A numeric path element indexes an array of tables
(``robots.0.speed=2``).
"""

from __future__ import annotations

import difflib
import tomllib
import typing
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import tomli_w
from pydantic import BaseModel, ValidationError

from experiments.registry import ExperimentConfig, Kind, get_kind, kind_names

QUICKSTART = "bargain1d"


class ConfigError(ValueError):
    """A config that cannot run: the message says what is wrong and what is allowed."""


@dataclass
class ConfigSource:
    name: str  # the bundled name or the file stem
    path: Path | None  # None for a bundled config read from package data
    text: str


def bundled_configs() -> dict[str, tuple[Path, str]]:
    """Bundled config name -> (path, one-line description from its first comment)."""
    out = {}
    root = resources.files("experiments") / "configs"
    for entry in sorted(root.iterdir(), key=lambda p: p.name):
        if entry.name.endswith(".toml"):
            text = entry.read_text(encoding="utf-8")
            first = text.splitlines()[0] if text else ""
            desc = first.lstrip("#").strip() if first.startswith("#") else ""
            out[entry.name[:-5]] = (Path(str(entry)), desc)
    return out


def find_config(arg: str | None) -> ConfigSource:
    """Resolve CONFIG: a path to a TOML file, the name of a bundled config, or a kind's name
    (its defaults)."""
    if arg is None:
        arg = QUICKSTART
    p = Path(arg)
    if p.is_file():
        return ConfigSource(p.stem, p, _read_config_file(p))
    bundled = bundled_configs()
    if arg in bundled:
        path, _ = bundled[arg]
        return ConfigSource(arg, path, path.read_text(encoding="utf-8"))
    if arg in kind_names():  # a kind with no bundled config of its name: its defaults
        return ConfigSource(arg, None, f'kind = "{arg}"\n')
    if p.exists():
        raise ConfigError(f"config {arg!r} is not a file")
    close = difflib.get_close_matches(arg, list(bundled), n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    raise ConfigError(f"config file not found: {arg!r}{hint}; give a path to a .toml file or "
                      f"one of the bundled configs: {', '.join(bundled)}")


def _read_config_file(p: Path) -> str:
    try:
        return p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"config file {str(p)!r} is not UTF-8 text (TOML is UTF-8): byte "
                          f"{exc.start} is {exc.object[exc.start:exc.start + 1]!r}") from None
    except OSError as exc:
        raise ConfigError(f"cannot read config file {str(p)!r}: {exc.strerror or exc}") from None


def parse_toml(text: str, where: str) -> dict:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:  # message carries "(at line L, column C)"
        raise ConfigError(f"malformed TOML in {where}: {exc}") from None


def _parse_value(raw: str) -> Any:
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        if raw and all(ch.isalnum() or ch in "_-./" for ch in raw):
            return raw
        raise ConfigError(f"--set value {raw!r} is not valid TOML (quote strings: \"text\")") \
            from None


def apply_overrides(data: dict, sets: list[str]) -> dict:
    """Apply ``KEY=VALUE`` overrides (dotted keys) to a parsed config, in order."""
    for item in sets:
        if "=" not in item:
            raise ConfigError(f"--set expects KEY=VALUE, got {item!r}")
        key, raw = item.split("=", 1)
        key = key.strip()
        parts = key.split(".")
        if not key or any(not part for part in parts):
            raise ConfigError(f"--set key {key!r} is not a dotted key like a.b.c")
        value = _parse_value(raw.strip())
        node: Any = data
        for i, part in enumerate(parts[:-1]):
            path = ".".join(parts[: i + 1])
            if isinstance(node, list):
                node = _index(node, part, path)
            else:
                if part not in node:
                    node[part] = {}
                node = node[part]
            if not isinstance(node, (dict, list)):
                raise ConfigError(f"--set {key}: {path} is a value, not a table")
        last = parts[-1]
        if isinstance(node, list):
            idx = _index_number(node, last, key)
            node[idx] = value
        else:
            node[last] = value
    return data


def _index_number(seq: list, part: str, path: str) -> int:
    if not part.isdigit() or int(part) >= len(seq):
        raise ConfigError(f"--set {path}: index {part!r} out of range for an array of "
                          f"{len(seq)} entries (allowed 0..{len(seq) - 1})")
    return int(part)


def _index(seq: list, part: str, path: str) -> Any:
    return seq[_index_number(seq, part, path)]


# -- validation -------------------------------------------------------------------------------

def _submodel(annotation: Any) -> type[BaseModel] | None:
    """The pydantic model inside an annotation (``Model``, ``list[Model]``, ``Model | None``)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in typing.get_args(annotation):
        found = _submodel(arg)
        if found is not None:
            return found
    return None


def _model_at(schema: type[BaseModel], loc: tuple) -> type[BaseModel] | None:
    model: type[BaseModel] | None = schema
    for part in loc:
        if model is None:
            return None
        if isinstance(part, int):
            continue
        field = model.model_fields.get(str(part))
        if field is None:
            return None
        model = _submodel(field.annotation)
    return model


def _format_loc(loc: tuple) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "(top level)"


def format_validation_error(exc: ValidationError, schema: type[BaseModel], where: str) -> str:
    """One message per error: key path, bad value, what is allowed."""
    lines = []
    for err in exc.errors():
        loc = tuple(p for p in err["loc"] if not (isinstance(p, str) and p.startswith("function")))
        path = _format_loc(loc)
        value = err.get("input")
        if err["type"] == "extra_forbidden":
            parent = _model_at(schema, loc[:-1])
            allowed = sorted(parent.model_fields) if parent is not None else []
            close = difflib.get_close_matches(str(loc[-1]), allowed, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            lines.append(f"unknown key {path!r} in {where}; allowed keys here: "
                         f"{', '.join(allowed)}{hint}")
        elif err["type"] == "missing":
            lines.append(f"missing key {path!r} in {where}")
        else:
            msg = err["msg"].removeprefix("Value error, ")
            shown = repr(value)
            if len(shown) > 80:
                shown = shown[:77] + "..."
            lines.append(f"bad value for {path!r} in {where}: {shown} ({msg})")
    return "; ".join(lines[:5]) + (f"; and {len(lines) - 5} more" if len(lines) > 5 else "")


def validate(data: dict, where: str) -> tuple[Kind, ExperimentConfig]:
    """Validate a parsed config against its kind's schema."""
    kinds = kind_names()
    if not isinstance(data, dict) or "kind" not in data:
        raise ConfigError(f"{where} has no top-level 'kind'; known kinds: {', '.join(kinds)}")
    name = data["kind"]
    if not isinstance(name, str) or name not in kinds:
        close = difflib.get_close_matches(str(name), list(kinds), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ConfigError(f"unknown kind {name!r} in {where}{hint}; known kinds: "
                          f"{', '.join(kinds)}")
    kind = get_kind(name)
    try:
        cfg = kind.schema.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, kind.schema, where)) from None
    return kind, cfg


def load(arg: str | None, sets: list[str] | tuple[str, ...] = ()) -> tuple[ConfigSource, Kind,
                                                                         ExperimentConfig]:
    """Find, parse, override and validate a config: everything before a run starts."""
    src = find_config(arg)
    where = str(src.path) if src.path is not None else src.name
    data = parse_toml(src.text, where)
    data = apply_overrides(data, list(sets))
    kind, cfg = validate(data, where)
    return src, kind, cfg


def to_toml(cfg: ExperimentConfig) -> str:
    """The resolved config (defaults filled in) as TOML text."""
    data = cfg.model_dump(mode="json", exclude_none=True)
    head = {"kind": data.pop("kind")}
    head.update(data)
    return tomli_w.dumps(head)
