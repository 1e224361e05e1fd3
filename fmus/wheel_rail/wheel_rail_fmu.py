"""FMU adapter of the wheel-rail interface (model ``hertz``): normal contact with irregularities."""
from __future__ import annotations

import numpy as np

from contact_model.normal_contact import N_WHEELS
from fmus.fmu_runtime import RailcosimSlave
from fmus.wheel_rail.contact_parameters import default_parameters, make_model

INPUTS = (("wheel", "z", 0.0, "[m] wheel {i} contact point height, positive downward"),
          ("wheel", "vz", 0.0, "[m/s] wheel {i} contact point velocity, positive downward"),
          ("rail", "z", 0.0, "[m] rail displacement under wheel {i}, positive downward"),
          ("rail", "vz", 0.0, "[m/s] rail velocity under wheel {i}, positive downward"),
          ("wheel", "x", 0.0, "[m] position of wheel {i} along the track"),
          ("wheel", "Fz_static", 115e3, "[N] static load of wheel {i}: sets the initial contact closure"))
OUTPUTS = (("Fz", "[N] normal contact force on wheel {i}, compression positive"),
           ("penetration", "[m] wheel {i} penetration (negative: no contact)"),
           ("a", "[m] contact patch semi-axis along the track, wheel {i}"),
           ("b", "[m] contact patch lateral semi-axis, wheel {i}"),
           ("p0", "[Pa] peak contact pressure, wheel {i}"),
           ("irregularity", "[m] rail irregularity depth under wheel {i}, positive downward"))


FMU_NAME = "hertz"
FMU_ROLE = "wheel_rail"
FMU_SUMMARY = "Hertz normal contact with rail irregularities"


class WheelRailInterface(RailcosimSlave):
    """Hertz normal contact of four wheels on two rails, each rail with its own irregularity."""

    description = "railcosim wheel_rail hertz: Hertz normal contact with rail irregularities"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, value in default_parameters().items():
            self.add_parameter(name, value, f"wheel-rail contact parameter {name}")
        for body, key, start, text in INPUTS:
            for i in range(1, N_WHEELS + 1):
                self.add_input(f"{body}[{i}].{key}", start, text.format(i=i))
        for key, text in OUTPUTS:
            for i in range(1, N_WHEELS + 1):
                self.add_output(f"wheel[{i}].{key}", text.format(i=i))

    def build_model(self):
        return make_model(self.params)

    @staticmethod
    def _split(u: np.ndarray) -> list[np.ndarray]:
        return [u[k * N_WHEELS:(k + 1) * N_WHEELS] for k in range(len(INPUTS))]

    def _outputs(self, u: np.ndarray, speed: np.ndarray) -> np.ndarray:
        zw, vw, zr, vr, x, _ = self._split(u)
        res = self.model.evaluate(zw, vw, zr, vr, x, speed)
        return np.concatenate([res.force, res.penetration, res.a, res.b, res.p0, self.model.irregularity(x)])

    def initial_outputs(self, u):
        F_static = self._split(u)[5]
        out = np.zeros(len(OUTPUTS) * N_WHEELS)
        out[:N_WHEELS] = F_static  # the wheels rest with their static loads
        return out

    def initialize(self, u):
        zw, _, zr, _, x, F_static = self._split(u)
        self.model.initialize(zw, zr, x, F_static)
        return self._outputs(u, np.zeros(N_WHEELS))

    def advance(self, t, h, u_start, u_end):
        x_prev = self._split(self.u_prev)[4]
        speed = (self._split(u_end)[4] - x_prev) / h
        return self._outputs(u_end, speed)
