"""The FMU adapter shared by the vehicle models: contract ports over a VehicleModel.

A concrete adapter sets ``inputs`` (rows key, start, description with {i}: wheel[i].key inputs, in
the order the model's ``advance`` takes them), ``outputs`` (rows key, description: keys of the
model's ``outputs`` dict), ``model_factory`` (parameters, wheel count -> VehicleModel), ``model_parameter_specs``
(-> dict of fmus.parameters.ParameterSpec) and its FMI description. The model starts at state 0, its static equilibrium.
"""
from __future__ import annotations

from collections.abc import Callable

import numpy as np

from fmus.fmu_runtime import DEFAULT_WHEELS, RailcosimSlave

CONTRACT_OUTPUTS = (("x", "[m] position of wheel {i} along the track"),
                    ("z", "[m] height of wheel {i}'s contact point from static equilibrium, positive downward"),
                    ("vz", "[m/s] vertical velocity of wheel {i}'s contact point, positive downward"),
                    ("Fz_static", "[N] static load of wheel {i}, used to initialise the contact"))
NORMAL_FORCE_INPUT = ("Fz", 115e3, "[N] normal contact force on wheel {i}, compression positive (pushes the wheel up)",
                      1e5)


def bogie_wheel_count_problem(n_wheels: int) -> str | None:
    """Why a single bogie cannot have ``n_wheels`` wheels (None for its 4)."""
    return None if n_wheels == DEFAULT_WHEELS else f"a bogie has {DEFAULT_WHEELS} wheels, not {n_wheels}"


def require_wheel_count(problem: Callable[[int], str | None], n_wheels: int) -> None:
    """Raise ValueError with the problem's text if a model cannot have ``n_wheels`` wheels."""
    text = problem(n_wheels)
    if text is not None:
        raise ValueError(text)


class VehicleAdapter(RailcosimSlave):
    """Vehicle ports over any VehicleModel (fmus.model_protocols)."""

    inputs: tuple = (NORMAL_FORCE_INPUT,)
    outputs: tuple = CONTRACT_OUTPUTS
    model_factory: Callable[[dict, int], object]
    model_parameter_specs: Callable[[], dict]

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, spec in self.model_parameter_specs().items():
            self.add_parameter(name, spec)
        self.add_wheel_inputs(self.inputs)
        self.add_wheel_outputs(self.outputs)  # states and parameters only: no direct feedthrough

    def build_model(self):
        return self.model_factory(self.params, self.n_wheels)

    def _outputs(self) -> np.ndarray:
        out = self.model.outputs(self.time, self.model.state["x"])
        return np.concatenate([out[key] for key, _ in self.outputs])

    def initial_outputs(self, u):
        return self._outputs()

    def initialize(self, u):
        self.model.state["x"][:] = 0.0
        return self._outputs()

    def advance(self, t, h, u_start, u_end):
        self.model.advance(t, h, u_start, u_end)
        self.time = t + h
        return self._outputs()
