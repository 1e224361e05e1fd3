"""FMU adapter of the loaded four-axle freight wagon (vehicle model ``wagon``), N = 8 k wheels (k wagons).

Ports as flexible_bogie for i = 1..N (pairs per wheelset from the front, odd = right rail; signs in
:mod:`fmus.vehicle.flexible_bogie_model`): inputs ``wheel[i].Fz`` (start 115 kN), ``.Fx``, ``.Fy``,
``.Mz`` (start 0); outputs ``wheel[i].x``, ``.z``, ``.vz``, ``.Fz_static``, ``.vx_slip``, ``.vy``,
``.omega_z``, ``.V``. The wheel count is a build-time structure parameter (default 8: one wagon);
``wheel_count_problem`` accepts positive multiples of 8. Parameters: the bogies' ``parameter_set``, their
numeric parameters (less the static wheel load and the unbalance) and the car body's
(:mod:`fmus.vehicle.wagon_model`).
"""
from __future__ import annotations

from fmus.fmu_runtime import COMMON_PARAMETER_SPECS
from fmus.parameters import defaults
from fmus.vehicle.flexible_bogie_fmu import INPUTS, OUTPUTS
from fmus.vehicle.vehicle_adapter import VehicleAdapter
from fmus.vehicle.wagon_model import (
    WHEELS_PER_WAGON,
    Wagon,
    resolve_wagon_parameters,
    wagon_parameter_specs,
    wheel_count_problem,
)

__all__ = ["FMU_NAME", "FMU_ROLE", "FMU_SUMMARY", "WagonVehicle", "default_parameters", "make_model",
           "parameter_specs", "wheel_count_problem"]

FMU_NAME = "wagon"
FMU_ROLE = "vehicle"
FMU_SUMMARY = "loaded four-axle freight wagon(s): two flexible bogies under a rigid car body (bounce, roll, pitch) each"


def parameter_specs() -> dict:
    """Every FMU parameter: the runtime's plus the model's."""
    return COMMON_PARAMETER_SPECS | wagon_parameter_specs()


def default_parameters() -> dict:
    return defaults(parameter_specs())


def make_model(params: dict, n_wheels: int = WHEELS_PER_WAGON) -> Wagon:
    """The wagon model of n_wheels / 8 wagons from FMU parameters (unknown names ignored: the runtime's)."""
    specs = wagon_parameter_specs()
    return Wagon(resolve_wagon_parameters({k: v for k, v in params.items() if k in specs}), n_wheels)


class WagonVehicle(VehicleAdapter):
    """Loaded freight wagon(s), 8 wheels each, with normal and tangential contact loads."""

    description = "railcosim wagon: two flexible bogies under a rigid car body per wagon, wagons uncoupled"
    default_wheels = WHEELS_PER_WAGON
    inputs = INPUTS
    outputs = OUTPUTS
    model_factory = staticmethod(make_model)
    model_parameter_specs = staticmethod(wagon_parameter_specs)
