"""Argument checks shared by the trajectories: each names the bad value and what was expected."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from lab.errors import LabError


def finite_array(value: ArrayLike, name: str, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """``value`` as a read-only float array (a copy), checked finite and, if given, of ``shape``.

    Raises:
        LabError: naming ``name`` and the bad shape or values.
    """
    array = np.array(value, dtype=float)
    if shape is not None and array.shape != shape:
        raise LabError(f"{name} must have shape {shape}, got {array.shape}: {value!r}")
    if not np.all(np.isfinite(array)):
        raise LabError(f"{name} must be finite, got {array.tolist()}")
    array.flags.writeable = False
    return array


def joint_vector(value: ArrayLike, name: str) -> np.ndarray:
    """A finite read-only array of shape (n,), n ≥ 1 (one value per joint)."""
    array = finite_array(value, name)
    if array.ndim != 1 or array.size == 0:
        raise LabError(f"{name} must have shape (n,), got {array.shape}")
    return array


def positive_number(value: float, name: str) -> float:
    """``value`` as a float, checked finite and > 0 (else a LabError naming it)."""
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise LabError(f"{name} must be a finite number > 0, got {value!r}")
    return float(value)


def finite_number(value: float, name: str) -> float:
    """``value`` as a float, checked finite (else a LabError naming it)."""
    if not (isinstance(value, (int, float)) and math.isfinite(value)):
        raise LabError(f"{name} must be a finite number, got {value!r}")
    return float(value)
