"""The task error Delta x of any package: x - x_d, or for a pose task (x ends in a
rotation vector, x_dot in an angular velocity) the package plant's own
``task_error`` (log(R R_d^T) and its exact derivative, docs/controllers.md "Pose task").
The task words themselves are the contract's (``contract.task``)."""

from __future__ import annotations

from types import ModuleType

import numpy as np

from contract.task import is_pose


def task_error(plant: ModuleType, x, x_dot, x_d, x_dot_d) -> tuple[np.ndarray, np.ndarray]:
    """(Delta x, Delta x_dot), batched over leading axes like plant.py."""
    if is_pose(plant.TASK_NAMES):
        return plant.task_error(x, x_dot, x_d, x_dot_d)
    return np.asarray(x, float) - x_d, np.asarray(x_dot, float) - x_dot_d


def pose_error(plant: ModuleType, x, x_d) -> np.ndarray:
    """Delta x alone (x_dot not needed)."""
    x = np.asarray(x, float)
    zero = np.zeros_like(x)
    return task_error(plant, x, zero, x_d, zero)[0]
