"""FMU adapter of the discrete-continuous freight bogie (vehicle model ``flexible_bogie``).

Ports (i = 1..4, signs in :mod:`fmus.vehicle.flexible_bogie_model`): inputs ``wheel[i].Fz`` (start
115 kN), ``wheel[i].Fx``, ``wheel[i].Fy``, ``wheel[i].Mz`` (start 0); outputs ``wheel[i].x``,
``.z``, ``.vz``, ``.Fz_static`` (as rigid_bogie, so the two are interchangeable in a scenario) and
the creepage kinematics ``.vx_slip``, ``.vy``, ``.omega_z``, ``.V``. Parameters: the String
``parameter_set`` ("default", "manchester", "worn_wheels") plus every numeric model parameter.
"""
from __future__ import annotations

import numpy as np

from fmus.fmu_runtime import RailcosimSlave
from fmus.vehicle.flexible_bogie_model import (
    N_WHEELS, PARAMETER_SETS, FlexibleBogie, flexible_bogie_parameters, resolve_parameters,
)

INPUTS = (("Fz", 115e3, "[N] normal contact force on wheel {i}, compression positive (pushes the wheel up)"),
          ("Fx", 0.0, "[N] longitudinal tangential force of the rail on wheel {i}, along the direction of travel"),
          ("Fy", 0.0, "[N] lateral tangential force of the rail on wheel {i}, positive to the right"),
          ("Mz", 0.0, "[N m] spin moment of the rail on wheel {i} about the downward contact normal"))
OUTPUTS = (("x", "[m] position of wheel {i} along the track"),
           ("z", "[m] height of wheel {i}'s contact point from static equilibrium, positive downward"),
           ("vz", "[m/s] vertical velocity of wheel {i}'s contact point, positive downward"),
           ("Fz_static", "[N] static load of wheel {i}, used to initialise the contact"),
           ("vx_slip", "[m/s] longitudinal velocity of wheel {i}'s material at the contact relative to the rail (creepage xi = vx_slip/V)"),
           ("vy", "[m/s] lateral velocity of wheel {i}'s material at the contact relative to the rail, to the right (eta = vy/V)"),
           ("omega_z", "[rad/s] spin of wheel {i} about the downward contact normal (spin creepage = omega_z/V)"),
           ("V", "[m/s] running speed"))

FMU_NAME = "flexible_bogie"
FMU_ROLE = "vehicle"
FMU_SUMMARY = "discrete-continuous freight bogie: flexible rotating wheelsets (FE, modal), wheel rings, 6-DOF frame"


def default_parameters() -> dict:
    return flexible_bogie_parameters()


def make_model(params: dict) -> FlexibleBogie:
    defaults = flexible_bogie_parameters()
    return FlexibleBogie(resolve_parameters({k: v for k, v in params.items() if k in defaults}))


class FlexibleBogieVehicle(RailcosimSlave):
    """Flexible-wheelset freight bogie, four wheels with normal and tangential contact loads."""

    description = "railcosim flexible_bogie: discrete-continuous freight bogie with flexible rotating wheelsets"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, value in default_parameters().items():
            text = (f"parameter set: one of {', '.join(PARAMETER_SETS)}; numeric parameters that differ from the "
                    "default set override it") if name == "parameter_set" else f"flexible bogie parameter {name}"
            self.add_parameter(name, value, text)
        for key, start, text in INPUTS:
            for i in range(1, N_WHEELS + 1):
                self.add_input(f"wheel[{i}].{key}", start, text.format(i=i))
        for key, text in OUTPUTS:
            for i in range(1, N_WHEELS + 1):
                self.add_output(f"wheel[{i}].{key}", text.format(i=i))

    def build_model(self):
        return make_model(self.params)

    def _outputs(self) -> np.ndarray:
        out = self.model.outputs(self.time, self.model.state["x"])
        return np.concatenate([out[key] for key, _ in OUTPUTS])

    def initial_outputs(self, u):
        return self._outputs()

    def initialize(self, u):
        self.model.state["x"][:] = 0.0
        return self._outputs()

    def advance(self, t, h, u_start, u_end):
        self.model.advance(t, h, u_start, u_end)
        self.time = t + h
        return self._outputs()
