"""One validator per kind of value: numbers, positive numbers, 2-D points, rows of numbers.

Every library record (``agents.Robot`` and its builder ``agents.capabilities``,
``envs.task_world.RobotSpec``, ``modules.RoughTerrain``, the negotiation tasks ...) checks its arguments with these functions,
so that one value is checked one way and its error reads the same everywhere: the argument's
name, the value given and what is allowed, e.g. ``robot 'a' speed must be a positive finite
number, got -1.0``.

Errors: a value of the wrong type (a string, ``None``, a boolean where a number is wanted)
raises :class:`NotANumber`, which is both a ``TypeError`` and a ``ValueError`` (callers that
catch either keep working); a number outside what is allowed raises ``ValueError``. Booleans
are never numbers here (``True`` is not 1 m/s).

:func:`bool_for_number` is the same rule for typed config schemas: it tells whether a value
holds a boolean where an annotation wants a number (the pydantic tables of ``experiments`` and
``ecosystem`` call it from a ``mode="before"`` validator).
"""

from __future__ import annotations

import math
import types
import typing
from typing import Any

import numpy as np

__all__ = ["NotANumber", "number", "finite", "positive", "point2", "finite_rows", "bool_for_number",
           "no_bool_numbers", "nonempty_text"]


class NotANumber(TypeError, ValueError):
    """A value that should be a number is not one (a string, None, a boolean, a list)."""


def _real(name: str, value: Any) -> float:
    if isinstance(value, (bool, np.bool_, str, bytes)):
        raise NotANumber(f"{name} must be a number, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise NotANumber(f"{name} must be a number, got {value!r}") from None


def number(name: str, value: Any) -> float:
    """``value`` as a float; any real number, NaN and inf included (booleans and strings refused)."""
    return _real(name, value)


def finite(name: str, value: Any, *, unit: str = "") -> float:
    """``value`` as a finite float (NaN and inf refused). ``unit`` (e.g. ``"m"``) goes into the
    error message."""
    f = _real(name, value)
    if not math.isfinite(f):
        raise ValueError(f"{name} must be a finite number{_unit(unit)}, got {value!r}")
    return f


def positive(name: str, value: Any, *, zero: bool = False, inf: bool = False, unit: str = "") -> float:
    """``value`` as a float ``> 0`` (``>= 0`` with ``zero=True``), finite unless ``inf=True``.

    NaN is always refused. The message names what is allowed: "a positive finite number",
    "a non-negative finite number", "a positive number (or inf)", "a non-negative number (or inf)".
    """
    f = _real(name, value)
    if math.isnan(f) or f < 0 or (f == 0 and not zero) or (math.isinf(f) and not inf):
        sign = "a non-negative" if zero else "a positive"
        raise ValueError(f"{name} must be {sign} {'number (or inf)' if inf else 'finite number'}"
                         f"{_unit(unit)}, got {value!r}")
    return f


def nonempty_text(name: str, value: Any) -> str:
    """``value`` if it is a non-empty string (a robot's or a skill's name)."""
    if not isinstance(value, str) or not value:
        raise ValueError(f"{name} must be a non-empty string, got {value!r}")
    return value


def point2(name: str, value: Any) -> tuple[float, float]:
    """``value`` (a pair of numbers: list, tuple or array) as ``(x, y)`` finite floats."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        a = None
    if a is None or a.shape != (2,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be [x, y] with two finite numbers (m), got {value!r}")
    return float(a[0]), float(a[1])


def finite_rows(name: str, value: Any, columns: str, *, width: int, min_rows: int = 1) -> np.ndarray:
    """``value`` as a float array of shape ``(n, width)``, ``n >= min_rows``, every entry finite.

    ``columns`` names a row's entries for the message (``"[x, y]"``, ``"[x, y, z, r]"``)."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be rows {columns} of numbers, got {_short(value)}") from None
    if a.ndim != 2 or a.shape[1] != width or len(a) < min_rows or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be >= {min_rows} finite rows {columns}, got shape {a.shape}")
    return a


def bool_for_number(annotation: Any, value: Any) -> bool:
    """True when ``value`` holds a boolean where ``annotation`` wants a number.

    pydantic's lax mode reads ``true`` as 1 for ``int`` and ``float`` fields; a config that
    says ``steps = true`` is a wrong type, not one step. Looks into lists, tuples, dicts and
    optionals; a field whose annotation allows ``bool`` itself is left alone.
    """
    if annotation in (int, float):
        return isinstance(value, bool)
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is typing.Annotated:
        return bool_for_number(args[0], value)
    if origin in (typing.Union, types.UnionType):
        if isinstance(value, bool):
            return bool not in args and any(a in (int, float) for a in args)
        return any(bool_for_number(a, value) for a in args
                   if typing.get_origin(a) in (list, tuple, set, frozenset, dict))
    if origin in (list, set, frozenset) and isinstance(value, (list, tuple)) and args:
        return any(bool_for_number(args[0], v) for v in value)
    if origin is tuple and isinstance(value, (list, tuple)) and args:
        if len(args) == 2 and args[1] is Ellipsis:
            return any(bool_for_number(args[0], v) for v in value)
        return any(bool_for_number(a, v) for a, v in zip(args, value))
    if origin is dict and isinstance(value, dict) and len(args) == 2:
        return any(bool_for_number(args[1], v) for v in value.values())
    return False


def no_bool_numbers(cls: Any, v: Any, info: Any) -> Any:
    """The body of a pydantic ``field_validator("*", mode="before")`` that refuses a boolean
    where the field's annotation wants a number (:func:`bool_for_number`); the config tables of
    ``experiments`` and ``ecosystem`` attach it with
    ``field_validator("*", mode="before")(classmethod(no_bool_numbers))``."""
    field = cls.model_fields.get(info.field_name or "")
    if field is not None and bool_for_number(field.annotation, v):
        raise ValueError("a number is required here, not a boolean (true/false)")
    return v


def _unit(unit: str) -> str:
    return f", in {unit}" if unit else ""


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."
