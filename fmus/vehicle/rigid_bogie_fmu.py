"""FMU adapter of the rigid freight bogie (vehicle model ``rigid_bogie``)."""
from __future__ import annotations

import numpy as np

from fmus.fmu_runtime import RailcosimSlave
from fmus.vehicle.rigid_bogie_model import N_WHEELS, RigidBogie, freight_bogie_rigid_parameters

OUTPUTS = (("x", "[m] position of wheel {i} along the track"),
           ("z", "[m] height of wheel {i}'s contact point from static equilibrium, positive downward"),
           ("vz", "[m/s] vertical velocity of wheel {i}'s contact point, positive downward"),
           ("Fz_static", "[N] static load of wheel {i}, used to initialise the contact"))


FMU_NAME = "rigid_bogie"
FMU_ROLE = "vehicle"
FMU_SUMMARY = "rigid two-axle freight bogie, vertical"


def default_parameters() -> dict:
    return freight_bogie_rigid_parameters()


def make_model(params: dict) -> RigidBogie:
    return RigidBogie({k: float(v) for k, v in params.items() if k in freight_bogie_rigid_parameters()})


class RigidBogieVehicle(RailcosimSlave):
    """Rigid two-axle freight bogie: frame bounce/pitch/roll, wheelset bounce/roll, 4 wheels."""

    description = "railcosim rigid_bogie: rigid two-axle freight bogie, vertical dynamics"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, value in default_parameters().items():
            self.add_parameter(name, value, f"rigid bogie parameter {name}")
        for i in range(1, N_WHEELS + 1):
            self.add_input(f"wheel[{i}].Fz", 115e3, f"[N] normal contact force on wheel {i}, compression positive")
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
