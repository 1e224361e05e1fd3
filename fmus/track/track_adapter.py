"""The FMU adapter shared by every track model: the interface contract's ports over a TrackModel.

Inputs wheel[i].x (m) and wheel[i].Fz (N, compression positive); outputs rail[i].z (m, down) and
rail[i].vz (m/s) under each wheel. A concrete adapter sets ``model_factory`` (parameters ->
TrackModel), ``model_parameter_specs`` (-> dict of fmus.parameters.ParameterSpec), its FMI
description and ``direct_feedthrough``: True for models whose rail deflection has a quasi-static
part in the present loads (the beam tracks' static correction), so the outputs depend directly on
every wheel's position and load.
"""
from __future__ import annotations

from collections.abc import Callable

import numpy as np

from fmus.fmu_runtime import N_WHEELS, RailcosimSlave

INPUTS = (("x", 0.0, "[m] position of wheel {i} along the track"),
          ("Fz", 115e3, "[N] load of wheel {i} on the rail, compression positive", 1e5))
OUTPUTS = (("z", "[m] rail displacement under wheel {i}, positive downward"),
           ("vz", "[m/s] rate of the rail displacement under wheel {i}, positive downward"))


class TrackAdapter(RailcosimSlave):
    """Track ports over any TrackModel (fmus.model_protocols)."""

    model_factory: Callable[[dict], object]
    model_parameter_specs: Callable[[], dict]
    direct_feedthrough: bool = False

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, spec in self.model_parameter_specs().items():
            self.add_parameter(name, spec)
        self.add_wheel_inputs(INPUTS)
        every_wheel = [f"wheel[{j}].{key}" for key, *_ in INPUTS for j in range(1, N_WHEELS + 1)]
        self.add_wheel_outputs(OUTPUTS, body="rail", initial_dependencies=lambda i: every_wheel,
                               step_dependencies=(lambda i: every_wheel) if self.direct_feedthrough else None)

    def build_model(self):
        return self.model_factory(self.params)

    def _outputs(self) -> np.ndarray:
        return np.concatenate(self.model.rail(self.model.state["x"], self.u[:N_WHEELS]))

    def initial_outputs(self, u):
        self.model.initialize(u[:N_WHEELS], u[N_WHEELS:])
        return self._outputs()

    def initialize(self, u):
        return self.initial_outputs(u)

    def current_outputs(self, u):
        return np.concatenate(self.model.rail(self.model.state["x"], u[:N_WHEELS], u[N_WHEELS:]))

    def advance(self, t, h, u_start, u_end):
        self.model.advance(t, h, u_start[:N_WHEELS], u_end[:N_WHEELS], u_start[N_WHEELS:], u_end[N_WHEELS:])
        return self._outputs()
