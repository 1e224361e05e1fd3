"""The FMU adapter shared by every track model: the interface contract's ports over a TrackModel.

Inputs wheel[i].x (m) and wheel[i].Fz (N, compression positive); outputs rail[i].z (m, down) and
rail[i].vz (m/s) under each wheel. A concrete adapter sets ``model_factory`` (parameters ->
TrackModel), ``model_parameter_specs`` (-> dict of fmus.parameters.ParameterSpec), its FMI
description and ``direct_feedthrough``: True for models whose rail deflection has a quasi-static
part in the present loads (the beam tracks' static correction), so the outputs depend directly on
every wheel's position and load.

A track with lateral dynamics also sets ``lateral_factory`` (parameters -> the lateral TrackModel,
fmus/track/lateral_track.py): it gains the input wheel[i].Fy (N, the lateral force of the rail on
the wheel, positive to the right; 0 when left unconnected) and the outputs rail[i].y, rail[i].vy
(m, m/s, to the right), and its model is the vertical and the lateral one side by side.
"""
from __future__ import annotations

from collections.abc import Callable

import numpy as np

from fmus.fmu_runtime import DEFAULT_WHEELS, RailcosimSlave
from fmus.track.lateral_track import TrackWithLateral

INPUTS = (("x", 0.0, "[m] position of wheel {i} along the track"),
          ("Fz", 115e3, "[N] load of wheel {i} on the rail, compression positive", 1e5))
OUTPUTS = (("z", "[m] rail displacement under wheel {i}, positive downward"),
           ("vz", "[m/s] rate of the rail displacement under wheel {i}, positive downward"))
LATERAL_INPUTS = (("Fy", 0.0, "[N] lateral force of the rail on wheel {i}, positive to the right (the rail carries -Fy)",
                   1e4),)
LATERAL_OUTPUTS = (("y", "[m] lateral rail head displacement under wheel {i}, positive to the right"),
                   ("vy", "[m/s] lateral rail head velocity under wheel {i}, positive to the right"))


def port_tables(adapter: type) -> tuple[tuple, tuple]:
    """(input rows, output rows) of a track adapter class, in the order of its u and y vectors."""
    if getattr(adapter, "lateral_factory", None) is None:
        return INPUTS, OUTPUTS
    return INPUTS + LATERAL_INPUTS, OUTPUTS + LATERAL_OUTPUTS


def require_default_wheels(n_wheels: int) -> None:
    """Until the track models take any wheel count: ValueError unless ``n_wheels`` is the default."""
    if n_wheels != DEFAULT_WHEELS:
        raise ValueError(f"track models serve {DEFAULT_WHEELS} wheels, not {n_wheels}")


def build_track_model(adapter: type, params: dict, n_wheels: int = DEFAULT_WHEELS):
    """The adapter's model for ``n_wheels`` wheels: its vertical TrackModel, composed with the lateral one if it
    has one."""
    require_default_wheels(n_wheels)
    vertical = adapter.model_factory(params)
    if getattr(adapter, "lateral_factory", None) is None:
        return vertical
    return TrackWithLateral(vertical, adapter.lateral_factory(params))


class TrackAdapter(RailcosimSlave):
    """Track ports over any TrackModel (fmus.model_protocols)."""

    model_factory: Callable[[dict], object]
    model_parameter_specs: Callable[[], dict]
    lateral_factory: Callable[[dict], object] | None = None
    direct_feedthrough: bool = False

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, spec in self.model_parameter_specs().items():
            self.add_parameter(name, spec)
        inputs, _ = port_tables(type(self))
        self.add_wheel_inputs(inputs)
        planes = [(INPUTS, OUTPUTS)]
        if self.lateral_factory is not None:  # lateral outputs follow the positions and the lateral forces
            planes.append((INPUTS[:1] + LATERAL_INPUTS, LATERAL_OUTPUTS))
        for plane_inputs, plane_outputs in planes:
            every_wheel = [f"wheel[{j}].{key}" for key, *_ in plane_inputs for j in range(1, self.n_wheels + 1)]
            self.add_wheel_outputs(plane_outputs, body="rail", initial_dependencies=lambda i, d=every_wheel: d,
                                   step_dependencies=(lambda i, d=every_wheel: d) if self.direct_feedthrough else None)

    def build_model(self):
        return build_track_model(type(self), self.params, self.n_wheels)

    def _outputs(self) -> np.ndarray:
        return np.concatenate(self.model.rail(self.model.state["x"], self.u[:self.n_wheels]))

    def initial_outputs(self, u):
        n = self.n_wheels
        self.model.initialize(u[:n], u[n:])
        return self._outputs()

    def initialize(self, u):
        return self.initial_outputs(u)

    def current_outputs(self, u):
        n = self.n_wheels
        return np.concatenate(self.model.rail(self.model.state["x"], u[:n], u[n:]))

    def advance(self, t, h, u_start, u_end):
        n = self.n_wheels
        self.model.advance(t, h, u_start[:n], u_end[:n], u_start[n:], u_end[n:])
        return self._outputs()
