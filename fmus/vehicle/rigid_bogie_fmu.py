"""FMU adapter of the rigid freight bogie (vehicle model ``rigid_bogie``): normal forces in, contract kinematics out."""
from __future__ import annotations

from fmus.fmu_runtime import COMMON_PARAMETER_SPECS, DEFAULT_WHEELS
from fmus.parameters import defaults
from fmus.vehicle.rigid_bogie_model import RigidBogie, rigid_bogie_parameter_specs
from fmus.vehicle.vehicle_adapter import VehicleAdapter, bogie_wheel_count_problem, require_wheel_count

FMU_NAME = "rigid_bogie"
FMU_ROLE = "vehicle"
FMU_SUMMARY = "rigid two-axle freight bogie, vertical"


def parameter_specs() -> dict:
    """Every FMU parameter: the runtime's plus the model's."""
    return COMMON_PARAMETER_SPECS | rigid_bogie_parameter_specs()


def default_parameters() -> dict:
    return defaults(parameter_specs())


wheel_count_problem = bogie_wheel_count_problem


def make_model(params: dict, n_wheels: int = DEFAULT_WHEELS) -> RigidBogie:
    require_wheel_count(wheel_count_problem, n_wheels)
    specs = rigid_bogie_parameter_specs()
    return RigidBogie({k: v for k, v in params.items() if k in specs})


class RigidBogieVehicle(VehicleAdapter):
    """Rigid two-axle freight bogie: frame bounce/pitch/roll, wheelset bounce/roll, 4 wheels."""

    description = "railcosim rigid_bogie: rigid two-axle freight bogie, vertical dynamics"
    model_factory = staticmethod(make_model)
    model_parameter_specs = staticmethod(rigid_bogie_parameter_specs)
