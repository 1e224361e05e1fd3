"""FMU adapter of the wheel-rail interface (``hertz``): normal contact, creep forces, rail irregularities."""
from __future__ import annotations

import numpy as np

from fmus.fmu_runtime import COMMON_PARAMETER_SPECS, RailcosimSlave
from fmus.parameters import defaults
from fmus.wheel_rail.contact_parameters import (
    contact_parameter_specs,
    make_model,
    make_tangential,
)

FMU_NAME = "hertz"
FMU_ROLE = "wheel_rail"
FMU_SUMMARY = "Hertz / filtered / Winkler-strip normal contact, Kalker creep forces, rail irregularities"

INPUTS = (("wheel", "z", 0.0, "[m] wheel {i} contact point height, positive downward"),
          ("wheel", "vz", 0.0, "[m/s] wheel {i} contact point velocity, positive downward"),
          ("rail", "z", 0.0, "[m] rail displacement under wheel {i}, positive downward"),
          ("rail", "vz", 0.0, "[m/s] rail velocity under wheel {i}, positive downward"),
          ("wheel", "x", 0.0, "[m] position of wheel {i} along the track"),
          ("wheel", "Fz_static", 115e3, "[N] static load of wheel {i}: sets the initial contact closure"),
          ("wheel", "vx_slip", 0.0, "[m/s] longitudinal slip velocity of wheel {i} at the contact (xi = vx_slip/V)"),
          ("wheel", "vy", 0.0, "[m/s] lateral slip velocity of wheel {i} at the contact over a rail at rest, to the right"),
          ("wheel", "omega_z", 0.0, "[rad/s] spin of wheel {i} about the contact normal (phi = omega_z/V)"),
          ("wheel", "V", 0.0, "[m/s] running speed of wheel {i} (0: no creep forces)"),
          ("rail", "vy", 0.0, "[m/s] lateral velocity of the rail head under wheel {i}, to the right "
                              "(eta = (wheel vy - rail vy)/V)"))
OUTPUTS = (("Fz", "[N] normal contact force on wheel {i}, compression positive", 1e5),
           ("Fx", "[N] longitudinal creep force on wheel {i}", 1e4),
           ("Fy", "[N] lateral creep force on wheel {i}", 1e4),
           ("Mz", "[N.m] spin moment on wheel {i}", 1e2),
           ("penetration", "[m] wheel {i} penetration (negative: no contact)"),
           ("a", "[m] contact patch semi-axis along the track, wheel {i}"),
           ("b", "[m] contact patch lateral semi-axis, wheel {i}"),
           ("p0", "[Pa] peak contact pressure, wheel {i}"),
           ("xi", "[1] longitudinal creepage, wheel {i}"),
           ("eta", "[1] lateral creepage, wheel {i}"),
           ("phi", "[1/m] spin creepage, wheel {i}"),
           ("adhesion", "[1] share of the contact patch in stick, wheel {i}"),
           ("irregularity", "[m] rail irregularity depth under wheel {i}, positive downward"))
STATIC_LOAD = "Fz_static"


def parameter_specs() -> dict:
    """Every FMU parameter: the runtime's plus the contact's."""
    return COMMON_PARAMETER_SPECS | contact_parameter_specs()


def default_parameters() -> dict:
    return defaults(parameter_specs())


def split_inputs(u: np.ndarray) -> list[np.ndarray]:
    """The inputs u (INPUTS order, wheel by wheel) as one array per INPUTS row."""
    n = len(u) // len(INPUTS)
    return [u[k * n:(k + 1) * n] for k in range(len(INPUTS))]


def contact_outputs(normal, tangential, u: np.ndarray, speed: np.ndarray) -> np.ndarray:
    """Every output (OUTPUTS order, wheel by wheel) from every input u and the wheel speeds along the track (m/s).

    ``normal``: the initialized WheelRailNormalContact; ``tangential``: the TangentialContact. FMI-free:
    the FMU and the monolithic reference (railway.reference_blocks) both evaluate the contact here.
    """
    zw, vw, zr, vr, x, _, vx_slip, vy, omega_z, V, vy_rail = split_inputs(u)
    n = normal.evaluate(zw, vw, zr, vr, x, speed)
    t = tangential.evaluate(n.a, n.b, n.force, vx_slip, vy - vy_rail, omega_z, V)
    return np.concatenate([n.force, t.Fx, t.Fy, t.Mz, n.penetration, n.a, n.b, n.p0, t.xi, t.eta, t.phi,
                           t.adhesion, n.irregularity])


def contact_initial_outputs(u: np.ndarray) -> np.ndarray:
    """Outputs before initialization: the wheels rest with their static loads, everything else 0."""
    static = split_inputs(u)[5]
    out = np.zeros(len(OUTPUTS) * len(static))
    out[:len(static)] = static
    return out


def initialize_contact(normal, tangential, u: np.ndarray) -> np.ndarray:
    """Fix the contact closures for the static loads at the present inputs; the outputs at rest."""
    zw, _, zr, _, x, F_static = split_inputs(u)[:6]
    normal.initialize(zw, zr, x, F_static)
    return contact_outputs(normal, tangential, u, np.zeros(normal.n_wheels))


class WheelRailInterface(RailcosimSlave):
    """Normal and tangential contact of n_wheels wheels on two rails, each rail with its own irregularity."""

    description = "railcosim wheel_rail hertz: normal contact (hertz|hertz_filtered|winkler_strip), creep forces, irregularities"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.tangential = None
        for name, spec in contact_parameter_specs().items():
            self.add_parameter(name, spec)
        for body, key, start, text in INPUTS:
            self.add_wheel_inputs([(key, start, text)], body=body)
        kinematics = [(body, key) for body, key, *_ in INPUTS if key != STATIC_LOAD]
        self.add_wheel_outputs(OUTPUTS[:1], step_dependencies=lambda i: [f"{b}[{i}].{k}" for b, k in kinematics],
                               initial_dependencies=lambda i: [f"wheel[{i}].{STATIC_LOAD}"])
        self.add_wheel_outputs(OUTPUTS[1:-1], step_dependencies=lambda i: [f"{b}[{i}].{k}" for b, k in kinematics])
        self.add_wheel_outputs(OUTPUTS[-1:], step_dependencies=lambda i: [f"wheel[{i}].x"])

    def build_model(self):
        self.tangential = make_tangential(self.params)  # stateless: not part of the FMU state
        return make_model(self.params, self.n_wheels)

    def initial_outputs(self, u):
        return contact_initial_outputs(u)

    def initialize(self, u):
        out = initialize_contact(self.model, self.tangential, u)
        self.model.state["speed"] = np.zeros(self.n_wheels)  # wheel speeds (m/s) estimated over the last step
        return out

    def current_outputs(self, u):
        return contact_outputs(self.model, self.tangential, u, self.model.state["speed"])

    def advance(self, t, h, u_start, u_end):
        self.model.state["speed"] = (split_inputs(u_end)[4] - split_inputs(self.u_prev)[4]) / h
        return contact_outputs(self.model, self.tangential, u_end, self.model.state["speed"])
