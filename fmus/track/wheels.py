"""The wheel count of the track models (FMI-free): how many wheels load the rails, and on which rail.

Wheels i = 1..n (array index i - 1) come in pairs per wheelset from the front: odd i on the right
rail (rail 0), even i on the left rail (rail 1). n is a structural parameter of every track model
(its constructor's ``n_wheels``); the interface contract's default is a bogie's four wheels.
"""
from __future__ import annotations

import numpy as np

DEFAULT_WHEELS = 4  # the contract's default (fmus.fmu_runtime.DEFAULT_WHEELS), here without the FMI runtime


def wheel_count(n_wheels, model: str) -> int:
    """``n_wheels`` as an int (>= 1); ValueError naming the model otherwise."""
    if isinstance(n_wheels, bool) or not isinstance(n_wheels, (int, np.integer)) or n_wheels < 1:
        raise ValueError(f"{model}: n_wheels must be a whole number >= 1, got {n_wheels!r}")
    return int(n_wheels)


def wheel_rails(n: int) -> np.ndarray:
    """Rail (0 right, 1 left) of each of the first n array positions: wheel i on rail (i - 1) % 2."""
    return np.arange(n) % 2


def require_wheel_arrays(model: str, n_wheels: int, **arrays) -> None:
    """ValueError naming the model and the argument unless every array has one value per wheel."""
    for name, a in arrays.items():
        if np.shape(a) != (n_wheels,):
            raise ValueError(f"{model}: {name} must have one value per wheel, shape ({n_wheels},), got shape {np.shape(a)}")
