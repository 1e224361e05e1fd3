"""FMU adapter of the discrete-continuous freight bogie (vehicle model ``flexible_bogie``).

Ports (i = 1..4, signs in :mod:`fmus.vehicle.flexible_bogie_model`): inputs ``wheel[i].Fz`` (start
115 kN), ``wheel[i].Fx``, ``wheel[i].Fy``, ``wheel[i].Mz`` (start 0); outputs ``wheel[i].x``,
``.z``, ``.vz``, ``.Fz_static`` (as rigid_bogie, so the two are interchangeable in a scenario) and
the creepage kinematics ``.vx_slip``, ``.vy``, ``.omega_z``, ``.V``. Parameters: the String
``parameter_set`` ("default", "manchester", "worn_wheels") plus every numeric model parameter.
"""
from __future__ import annotations

from fmus.fmu_runtime import COMMON_PARAMETER_SPECS, DEFAULT_WHEELS
from fmus.parameters import defaults
from fmus.vehicle.flexible_bogie_model import FlexibleBogie, flexible_bogie_parameter_specs, resolve_parameters
from fmus.vehicle.vehicle_adapter import (
    CONTRACT_OUTPUTS, NORMAL_FORCE_INPUT, VehicleAdapter, bogie_wheel_count_problem, require_wheel_count,
)

INPUTS = (NORMAL_FORCE_INPUT,
          ("Fx", 0.0, "[N] longitudinal tangential force of the rail on wheel {i}, along the direction of travel"),
          ("Fy", 0.0, "[N] lateral tangential force of the rail on wheel {i}, positive to the right"),
          ("Mz", 0.0, "[N.m] spin moment of the rail on wheel {i} about the downward contact normal"))
OUTPUTS = CONTRACT_OUTPUTS + (
    ("vx_slip", "[m/s] longitudinal velocity of wheel {i}'s material at the contact relative to the rail (creepage xi = vx_slip/V)"),
    ("vy", "[m/s] lateral velocity of wheel {i}'s material at the contact relative to the rail, to the right (eta = vy/V)"),
    ("omega_z", "[rad/s] spin of wheel {i} about the downward contact normal (spin creepage = omega_z/V)"),
    ("V", "[m/s] running speed"))

FMU_NAME = "flexible_bogie"
FMU_ROLE = "vehicle"
FMU_SUMMARY = "discrete-continuous freight bogie: flexible rotating wheelsets (FE, modal), wheel rings, 6-DOF frame"


def parameter_specs() -> dict:
    """Every FMU parameter: the runtime's plus the model's (``parameter_set`` and the numeric ones)."""
    return COMMON_PARAMETER_SPECS | flexible_bogie_parameter_specs()


def default_parameters() -> dict:
    return defaults(parameter_specs())


wheel_count_problem = bogie_wheel_count_problem


def make_model(params: dict, n_wheels: int = DEFAULT_WHEELS) -> FlexibleBogie:
    require_wheel_count(wheel_count_problem, n_wheels)
    specs = flexible_bogie_parameter_specs()
    return FlexibleBogie(resolve_parameters({k: v for k, v in params.items() if k in specs}))


class FlexibleBogieVehicle(VehicleAdapter):
    """Flexible-wheelset freight bogie, four wheels with normal and tangential contact loads."""

    description = "railcosim flexible_bogie: discrete-continuous freight bogie with flexible rotating wheelsets"
    inputs = INPUTS
    outputs = OUTPUTS
    model_factory = staticmethod(make_model)
    model_parameter_specs = staticmethod(flexible_bogie_parameter_specs)
