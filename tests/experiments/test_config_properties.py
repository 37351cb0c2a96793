"""Property tests: whatever a config file or a ``--set`` says, bad input is exit 2.

Random keys, types and bounds, for several kinds (bargain1d, negotiate, mission and the
team_mission schema): a config either validates — and is then never run here; its resolved
``config.toml`` validates again to the same config — or ``robosphere run`` exits with status 2
and one ``robosphere: error: ...`` line, no traceback, and creates nothing under ``--out``.
The CLI is called in-process (``experiments.cli.main``), so each example costs milliseconds.
"""

from __future__ import annotations

import contextlib
import datetime
import functools
import io
import json
import math
import tomllib
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from experiments.cli import _flatten, main
from experiments.config import ConfigError, load, to_toml, validate
from tests.property_settings import property_settings

KINDS = ["bargain1d", "negotiate", "mission", "team_mission"]
PROPS = property_settings()


@functools.cache
def _leaf_paths(kind: str) -> tuple[str, ...]:
    """Every key path of the kind's default config, in ``--set`` syntax (``robots.0.speed``)."""
    _, _, cfg = load(kind)
    rows = _flatten(cfg.model_dump(mode="json"))
    return tuple(k.replace("[", ".").replace("]", "") for k, _ in rows)


@functools.cache
def _table_paths(kind: str) -> tuple[str, ...]:
    """The tables of the kind's default config ("" is the top level)."""
    out = {""}
    for p in _leaf_paths(kind):
        parts = p.split(".")
        for i in range(1, len(parts)):
            if not parts[i].isdigit():  # a path ending at an index is a table of an array
                out.add(".".join(parts[:i]))
    return tuple(sorted(out))


@pytest.fixture(scope="module")
def out_root(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("props") / "out"


def _toml_inline(v) -> str:
    """A value as a TOML inline value (what ``--set KEY=VALUE`` takes)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, datetime.date):
        return f"{v.year:04d}-{v.month:02d}-{v.day:02d}"
    if isinstance(v, list):
        return "[" + ", ".join(_toml_inline(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_inline(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


_keys = st.from_regex(r"[a-z_][a-z0-9_]{0,10}", fullmatch=True)
_scalars = st.one_of(
    st.integers(),
    st.integers(min_value=-3, max_value=200_000),
    st.floats(),
    st.floats(min_value=-2.0, max_value=2.0),
    st.booleans(),
    st.text(max_size=8),
    st.sampled_from(["area", "foraging", "equilibrium", "concession", "wheeled", "survey", ""]),
    st.dates(),
)
_values = st.recursive(_scalars, lambda inner: st.lists(inner, max_size=4)
                       | st.dictionaries(_keys, inner, max_size=3), max_leaves=8)


def _run_cli(argv: list[str]) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse's own errors
            code = exc.code
    return code, err.getvalue()


def _assert_bad_input(argv: list[str], out: Path) -> str:
    code, err = _run_cli([*argv, "--out", str(out)])
    assert code == 2, err
    assert "Traceback" not in err
    assert err.startswith("robosphere: error: ") and err.endswith("\n") and err.count("\n") == 1
    assert not out.exists() or not any(out.iterdir()), "a rejected config created a run directory"
    return err


def _valid_or_rejected(config: str, sets: list[str], out: Path) -> str:
    """'valid' (checked to round-trip, never run) or 'rejected' (checked to be exit 2)."""
    try:
        _, kind, cfg = load(config, sets)
    except ConfigError:
        argv = ["run", config]
        for s in sets:
            argv += ["--set", s]
        _assert_bad_input(argv, out)
        return "rejected"
    again = validate(tomllib.loads(to_toml(cfg)), "the resolved config.toml")[1]
    assert again == cfg
    return "valid"


@PROPS
@given(kind=st.sampled_from(KINDS), data=st.data(), value=_values)
def test_any_set_value_on_a_real_key_is_valid_or_exit_2(out_root, kind, data, value):
    path = data.draw(st.sampled_from(_leaf_paths(kind)), label="path")
    _valid_or_rejected(kind, [f"{path}={_toml_inline(value)}"], out_root)


@PROPS
@given(kind=st.sampled_from(KINDS), data=st.data(), key=_keys, value=_values)
def test_an_unknown_key_is_exit_2_naming_it(out_root, kind, data, key, value):
    table = data.draw(st.sampled_from(_table_paths(kind)), label="table")
    path = f"{table}.{key}" if table else key
    if path in _leaf_paths(kind) or path in _table_paths(kind) or \
            any(p.startswith(path + ".") for p in _leaf_paths(kind)):
        return  # a real key, not an unknown one
    err = _assert_bad_input(["run", kind, "--set", f"{path}={_toml_inline(value)}"], out_root)
    assert "unknown key" in err or "bad value" in err or "not a table" in err


@PROPS
@given(kind=st.sampled_from(KINDS), sets=st.lists(st.text(max_size=24), min_size=1, max_size=3))
def test_any_set_text_is_valid_or_exit_2(out_root, kind, sets):
    _valid_or_rejected(kind, sets, out_root)


@PROPS
@given(kind=st.sampled_from(KINDS), data=st.data())
def test_several_random_overrides_at_once_are_valid_or_exit_2(out_root, kind, data):
    paths = data.draw(st.lists(st.sampled_from(_leaf_paths(kind)), min_size=2, max_size=5),
                      label="paths")
    sets = [f"{p}={_toml_inline(data.draw(_values, label=p))}" for p in paths]
    _valid_or_rejected(kind, sets, out_root)


@PROPS
@given(kind=st.sampled_from(KINDS), data=st.data())
def test_a_random_toml_file_is_valid_or_exit_2(tmp_path_factory, out_root, kind, data):
    keys = data.draw(st.lists(st.sampled_from(_leaf_paths(kind)) | _keys, max_size=5,
                              unique=True), label="keys")
    lines = [f'kind = "{kind}"'] + [f"{k} = {_toml_inline(data.draw(_values, label=k))}"
                                    for k in keys if k != "kind"]
    path = tmp_path_factory.mktemp("cfg") / f"{kind}.toml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    _valid_or_rejected(str(path), [], out_root)


@PROPS
@given(content=st.binary(max_size=200))
def test_any_bytes_as_a_config_file_are_valid_or_exit_2(tmp_path_factory, out_root, content):
    path = tmp_path_factory.mktemp("cfg") / "junk.toml"
    path.write_bytes(content)
    _valid_or_rejected(str(path), [], out_root)


@PROPS
@given(flag=st.sampled_from(["--seeds", "--seed"]), n=st.integers() | st.text(max_size=6))
def test_seed_options_are_valid_or_exit_2(out_root, flag, n):
    argv = ["run", "bargain1d", flag, str(n)]
    try:
        seeds = int(str(n))
    except ValueError:
        _assert_bad_input(argv, out_root)  # argparse refuses a non-integer
        return
    sets = [f"seeds={seeds}"] if flag == "--seeds" else [f"seeds=[{seeds}]"]
    if (flag == "--seeds" and seeds < 1) or (flag == "--seed" and seeds < 0):
        _assert_bad_input(argv, out_root)
        return
    _valid_or_rejected("bargain1d", sets, out_root)
