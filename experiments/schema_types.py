"""Annotated field types shared by the config schemas.

``Point2``: a point ``[x, y]`` in metres, two finite numbers (checked by
:func:`common.checks.point2`; the value stays the list the config gave, so dumps and
records read as before). Use ``Point2 | None`` for an optional point and ``list[Point2]``
for a list of points. ``docs/CONFIG.md`` shows the type as ``Point2``.

``Vec3``: a 3-vector ``[x, y, z]`` of finite numbers (a position, velocity or direction in
the kind's frame; the units are the field's).

``CameraConfig``: the ``[camera]`` table of a pinhole camera, focal length and image size in
pixels, which the ``pose`` kind uses as it is and the ``satellite`` kind extends.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import AfterValidator, Field

from common.checks import finite_rows, point2
from experiments.registry import StrictModel

__all__ = ["Point2", "POINT2", "Vec3", "VEC3", "CameraConfig"]


class _Point2Check:
    """The validator of :data:`Point2` (a class so that its repr, and so CONFIG.md, is stable)."""

    def __call__(self, v: list[float]) -> list[float]:
        point2("point", v)
        return v

    def __repr__(self) -> str:
        return "point2"


POINT2 = _Point2Check()
Point2 = Annotated[list[float], AfterValidator(POINT2)]


class _Vec3Check:
    """The validator of :data:`Vec3`."""

    def __call__(self, v: list[float]) -> list[float]:
        finite_rows("vector", [v], "[x, y, z]", width=3)
        return v

    def __repr__(self) -> str:
        return "vec3"


VEC3 = _Vec3Check()
Vec3 = Annotated[list[float], AfterValidator(VEC3)]


class CameraConfig(StrictModel):
    """A pinhole camera: focal length and image size, px."""

    focal_px: float = Field(800.0, gt=0, description="focal length, px")
    width: int = Field(640, ge=16, description="image width, px")
    height: int = Field(480, ge=16, description="image height, px")
