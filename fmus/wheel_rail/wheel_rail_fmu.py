"""FMU adapter of the wheel-rail interface (model ``hertz``): normal contact with irregularities."""
from __future__ import annotations

import numpy as np

from contact_model.hertz import HertzGeometry
from contact_model.normal_contact import N_WHEELS, HertzNormalContact
from fmus.fmu_runtime import RailcosimSlave
from fmus.wheel_rail.contact_parameters import irregularity_from_parameters, irregularity_parameters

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
GEOMETRY = {"wheel_radius_m": 0.46, "rail_crown_radius_m": 0.30, "E_Pa": 210e9, "nu": 0.3}


class WheelRailInterface(RailcosimSlave):
    """Hertz normal contact of four wheels on two rails, each rail with its own irregularity."""

    description = "railcosim wheel_rail hertz: Hertz normal contact with rail irregularities"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, value in GEOMETRY.items():
            self.add_parameter(name, value, f"contact geometry/material {name}")
        self.add_parameter("contact_damping_N_s_per_m", 0.0, "[N s/m] viscous damping of the contact spring")
        for rail in ("right", "left"):
            for name, value in irregularity_parameters(rail).items():
                self.add_parameter(name, value, f"rail irregularity parameter {name} (kind: none|cosine|file)")
        for body, key, start, text in INPUTS:
            for i in range(1, N_WHEELS + 1):
                self.add_input(f"{body}[{i}].{key}", start, text.format(i=i))
        for key, text in OUTPUTS:
            for i in range(1, N_WHEELS + 1):
                self.add_output(f"wheel[{i}].{key}", text.format(i=i))

    def build_model(self):
        p = self.params
        geometry = HertzGeometry(wheel_radius_x=float(p["wheel_radius_m"]), rail_radius_y=float(p["rail_crown_radius_m"]),
                                 E_wheel=float(p["E_Pa"]), E_rail=float(p["E_Pa"]),
                                 nu_wheel=float(p["nu"]), nu_rail=float(p["nu"]))
        return HertzNormalContact(geometry, irregularity_from_parameters(p, "right"),
                                  irregularity_from_parameters(p, "left"),
                                  damping=float(p["contact_damping_N_s_per_m"]))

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
