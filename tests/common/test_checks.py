"""The shared value checks: what each accepts, and that its error names the argument, the
value and what is allowed."""

import math

import numpy as np
import pytest

from common.checks import NotANumber, bool_for_number, finite, finite_rows, nonempty_text, number, point2, positive


def test_positive_accepts_and_converts():
    assert positive("x", 2) == 2.0 and isinstance(positive("x", 2), float)
    assert positive("x", np.float32(0.5)) == 0.5
    assert positive("x", 0, zero=True) == 0.0
    assert positive("x", math.inf, inf=True) == math.inf


@pytest.mark.parametrize("value, kw, allowed", [
    (0.0, {}, "a positive finite number"), (-1.0, {}, "a positive finite number"),
    (math.nan, {"inf": True}, r"a positive number \(or inf\)"), (math.inf, {}, "a positive finite number"),
    (-0.5, {"zero": True}, "a non-negative finite number"),
    (-1.0, {"zero": True, "inf": True}, r"a non-negative number \(or inf\)"),
])
def test_positive_refuses_with_name_value_and_range(value, kw, allowed):
    with pytest.raises(ValueError, match=rf"robot 'a' speed must be {allowed}, got {value!r}"):
        positive("robot 'a' speed", value, **kw)


@pytest.mark.parametrize("value", ["1.0", None, True, [1.0]])
def test_non_numbers_are_type_and_value_errors(value):
    for check in (number, finite, positive):
        with pytest.raises(NotANumber, match=r"w must be a number, got"):
            check("w", value)
    assert issubclass(NotANumber, TypeError) and issubclass(NotANumber, ValueError)


def test_finite_and_number():
    assert number("n", math.nan) != number("n", math.nan)     # NaN passes number()
    with pytest.raises(ValueError, match=r"t must be a finite number, in s, got inf"):
        finite("t", math.inf, unit="s")
    assert finite("t", -3) == -3.0


def test_point2():
    assert point2("p", [1, 2]) == (1.0, 2.0)
    assert point2("p", np.array([0.5, -1.0])) == (0.5, -1.0)
    for bad in ([1.0], [1.0, 2.0, 3.0], [1.0, math.nan], "ab", None, [[1, 2]]):
        with pytest.raises(ValueError, match=r"position must be \[x, y\] with two finite numbers"):
            point2("position", bad)


def test_finite_rows():
    a = finite_rows("relays", [[0, 0, 1, 2]], "[x, y, z, r]", width=4)
    assert a.shape == (1, 4) and a.dtype == float
    with pytest.raises(ValueError, match=r"curve must be >= 3 finite rows \[x, y\], got shape \(2, 2\)"):
        finite_rows("curve", [[0, 0], [1, 1]], "[x, y]", width=2, min_rows=3)
    with pytest.raises(ValueError, match="of numbers"):
        finite_rows("points", [["a", 1]], "[x, y]", width=2)


def test_bool_for_number():
    assert bool_for_number(float, True) and not bool_for_number(float, 1.0)
    assert bool_for_number(list[float], [1.0, True]) and bool_for_number(float | None, False)
    assert not bool_for_number(bool | None, True) and not bool_for_number(str, True)
    assert bool_for_number(dict[str, int], {"a": True})


def test_nonempty_text():
    assert nonempty_text("robot name", "a") == "a"
    for bad in ("", None, 3, b"a"):
        with pytest.raises(ValueError, match=r"robot name must be a non-empty string, got"):
            nonempty_text("robot name", bad)
