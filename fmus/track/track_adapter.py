"""The FMU adapter shared by every track model: the interface contract's ports over a TrackModel.

Inputs wheel[i].x (m) and wheel[i].Fz (N, compression positive); outputs rail[i].z (m, down) and
rail[i].vz (m/s) under each wheel. A concrete adapter sets ``model_factory`` (parameters ->
TrackModel) and ``model_parameter_specs`` (-> dict of fmus.parameters.ParameterSpec) and its FMI
description.
"""
from __future__ import annotations

from collections.abc import Callable

import numpy as np

from fmus.fmu_runtime import N_WHEELS, RailcosimSlave

INPUTS = (("x", 0.0, "[m] position of wheel {i} along the track"),
          ("Fz", 115e3, "[N] load of wheel {i} on the rail, compression positive"))
OUTPUTS = (("z", "[m] rail displacement under wheel {i}, positive downward"),
           ("vz", "[m/s] rate of the rail displacement under wheel {i}, positive downward"))


class TrackAdapter(RailcosimSlave):
    """Track ports over any TrackModel (fmus.model_protocols)."""

    model_factory: Callable[[dict], object]
    model_parameter_specs: Callable[[], dict]

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, spec in self.model_parameter_specs().items():
            self.add_parameter(name, spec)
        self.add_wheel_inputs(INPUTS)
        self.add_wheel_outputs(OUTPUTS, body="rail")

    def build_model(self):
        return self.model_factory(self.params)

    def _outputs(self) -> np.ndarray:
        return np.concatenate(self.model.rail(self.model.state["x"], self.u[:N_WHEELS]))

    def initial_outputs(self, u):
        self.model.initialize(u[:N_WHEELS], u[N_WHEELS:])
        return self._outputs()

    def initialize(self, u):
        return self.initial_outputs(u)

    def advance(self, t, h, u_start, u_end):
        self.model.advance(t, h, u_start[:N_WHEELS], u_end[:N_WHEELS], u_start[N_WHEELS:], u_end[N_WHEELS:])
        return self._outputs()
