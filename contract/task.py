"""The task vocabulary: the words a spec's ``task:`` list, the manifest's ``task`` and a
scenario's trajectory use for task coordinates, and which rows of x they are.

A planar arm's task is drawn from ``PLANAR_TASK`` (x, y and the tool angle phi), a
spatial arm's from ``SPATIAL_TASK``; the orientation of a pose task is one rotation
vector, its three words together and last (docs/pose.md).
"""

from __future__ import annotations

from collections.abc import Sequence

POSITION = ("x", "y", "z")  # metres
PLANAR_ANGLE = "phi"  # the planar tool angle, rad
ORIENTATION = ("rx", "ry", "rz")  # one rotation vector, rad
PLANAR_TASK = ("x", "y", PLANAR_ANGLE)
SPATIAL_TASK = POSITION + ORIENTATION


def is_pose(task: Sequence[str]) -> bool:
    """The task ends in the tool's rotation vector."""
    return tuple(task[-3:]) == ORIENTATION


def position_axes(task: Sequence[str]) -> list[int]:
    """Rows of x that are positions (x, y, z), as opposed to angles."""
    return [i for i, t in enumerate(task) if t in POSITION]


def orientation_rows(task: Sequence[str]) -> list[int]:
    """Rows of x that are the rotation vector (none for a position task)."""
    return [i for i, t in enumerate(task) if t in ORIENTATION]


def unit(word: str) -> str:
    """The unit of a task coordinate: m for a position, rad for an angle."""
    return "m" if word in POSITION else "rad"
