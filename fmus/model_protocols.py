"""What the FMU adapters and the monolithic reference need of a vehicle or track model (FMI-free).

Wheels i = 1..4 (arrays index 0..3): 1 = wheelset 1 right, 2 = wheelset 1 left, 3 = wheelset 2
right, 4 = wheelset 2 left. SI units; heights/displacements positive downward; normal forces
positive in compression. ``state`` holds the complete mutable state as numpy arrays under string
keys; ``state["x"]`` is the flat vector integrated by the monolithic reference (docs/interface.md).

Every adapter module fmus/<role>/<name>_fmu.py defines FMU_NAME, FMU_ROLE, FMU_SUMMARY,
``parameter_specs() -> dict`` (FMU parameter name -> fmus.parameters.ParameterSpec, the one
declaration), ``default_parameters() -> dict`` (name -> default, from the specs) and
``make_model(params) -> model``.
"""
from __future__ import annotations

from typing import Protocol

import numpy as np


class VehicleModel(Protocol):
    """Vehicle driven by the wheel normal forces F (N, shape 4)."""

    state: dict[str, np.ndarray]
    F_static: np.ndarray  # static wheel loads (N): the model is in equilibrium at state 0 under them

    def derivative(self, t: float, x: np.ndarray, F: np.ndarray) -> np.ndarray:
        """d state["x"]/dt at time t (s) for forces F."""

    def outputs(self, t: float, x: np.ndarray) -> dict[str, np.ndarray]:
        """'x' wheel positions along the track (m), 'z' contact point heights (m), 'vz' (m/s), 'Fz_static' (N)."""

    def advance(self, t: float, h: float, F0: np.ndarray, F1: np.ndarray) -> None:
        """Advance state from t to t + h with forces linear from F0 to F1."""


class TrackModel(Protocol):
    """Track loaded by four wheels at positions x (m) with loads F (N)."""

    state: dict[str, np.ndarray]

    def initialize(self, x: np.ndarray, F: np.ndarray) -> None:
        """Static equilibrium under loads F at positions x."""

    def derivative(self, t: float, y: np.ndarray, x: np.ndarray, F: np.ndarray) -> np.ndarray:
        """d state["x"]/dt for wheel positions x and loads F."""

    def rail(self, y: np.ndarray, x: np.ndarray, F: np.ndarray | None = None,
             v: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Rail displacement (m) and velocity (m/s) under each wheel for state vector y.

        F: the present loads, for models whose deflection has a direct (quasi-static) part; v: wheel
        speeds (m/s) for a convective rate. None means the values of the last initialize/advance.
        """

    def advance(self, t: float, h: float, x0: np.ndarray, x1: np.ndarray, F0: np.ndarray, F1: np.ndarray) -> None:
        """Advance by h (s) with positions and loads linear from (x0, F0) to (x1, F1)."""
