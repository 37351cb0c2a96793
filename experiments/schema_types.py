"""Annotated field types shared by the config schemas.

``Point2``: a point ``[x, y]`` in metres, two finite numbers (checked by
:func:`common.checks.point2`; the value stays the list the config gave, so dumps and
records read as before). Use ``Point2 | None`` for an optional point and ``list[Point2]``
for a list of points. ``docs/CONFIG.md`` shows the type as ``Point2``.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import AfterValidator

from common.checks import point2

__all__ = ["Point2", "POINT2"]


class _Point2Check:
    """The validator of :data:`Point2` (a class so that its repr, and so CONFIG.md, is stable)."""

    def __call__(self, v: list[float]) -> list[float]:
        point2("point", v)
        return v

    def __repr__(self) -> str:
        return "point2"


POINT2 = _Point2Check()
Point2 = Annotated[list[float], AfterValidator(POINT2)]
