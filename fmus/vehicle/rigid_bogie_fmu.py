"""FMU adapter of the rigid freight bogie (vehicle model ``rigid_bogie``): normal forces in, contract kinematics out."""
from __future__ import annotations

from fmus.vehicle.rigid_bogie_model import RigidBogie, freight_bogie_rigid_parameters
from fmus.vehicle.vehicle_adapter import VehicleAdapter

FMU_NAME = "rigid_bogie"
FMU_ROLE = "vehicle"
FMU_SUMMARY = "rigid two-axle freight bogie, vertical"


def default_parameters() -> dict:
    return freight_bogie_rigid_parameters()


def make_model(params: dict) -> RigidBogie:
    return RigidBogie({k: float(v) for k, v in params.items() if k in freight_bogie_rigid_parameters()})


class RigidBogieVehicle(VehicleAdapter):
    """Rigid two-axle freight bogie: frame bounce/pitch/roll, wheelset bounce/roll, 4 wheels."""

    description = "railcosim rigid_bogie: rigid two-axle freight bogie, vertical dynamics"
    model_factory = staticmethod(make_model)
    parameter_defaults = staticmethod(default_parameters)
