"""Wheel-rail contact model from flat FMU/scenario parameters: geometry, damping, irregularity per rail."""
from __future__ import annotations

from contact_model.hertz import HertzGeometry
from contact_model.irregularity import Irregularity, cosine_dip, dipped_joint, no_irregularity, profile_from_file
from contact_model.normal_contact import WheelRailNormalContact
from contact_model.tangential_contact import TangentialContact

IRREGULARITY_KINDS = ("none", "cosine", "dipped_joint", "file")
PLACEMENTS = ("deepest", "shift")


def irregularity_parameters(rail: str) -> dict[str, float | str]:
    """Default parameters of the irregularity of ``rail`` ('right' or 'left'): an even rail.

    kind: none | cosine (depth_m, length_m) | dipped_joint (angle_rad: sum of both slopes, length_m)
    | file. position_m: centre of a cosine dip or joint; for a file, the x of its deepest point
    (placement = deepest) or the shift added to its x column (placement = shift).
    """
    prefix = f"irregularity.{rail}."
    return {prefix + "kind": "none", prefix + "file": "", prefix + "depth_m": 0.0, prefix + "length_m": 0.05,
            prefix + "angle_rad": 0.01, prefix + "position_m": 0.0, prefix + "placement": "deepest"}


def irregularity_from_parameters(params: dict, rail: str) -> Irregularity:
    """Build the irregularity of ``rail`` from parameters named as in irregularity_parameters."""
    prefix = f"irregularity.{rail}."
    kind = params[prefix + "kind"]
    position = float(params[prefix + "position_m"])
    if kind == "none":
        return no_irregularity()
    if kind == "cosine":
        return cosine_dip(float(params[prefix + "depth_m"]), float(params[prefix + "length_m"]), position)
    if kind == "dipped_joint":
        return dipped_joint(float(params[prefix + "angle_rad"]), float(params[prefix + "length_m"]), position)
    if kind == "file":
        placement = params[prefix + "placement"]
        if placement not in PLACEMENTS:
            raise ValueError(f"parameter {prefix}placement must be one of {PLACEMENTS}, got {placement!r}")
        try:
            if placement == "deepest":
                return profile_from_file(params[prefix + "file"], place_deepest_at=position)
            return profile_from_file(params[prefix + "file"], shift=position)
        except ValueError as exc:
            raise ValueError(f"parameter {prefix}file: {exc}") from None
    raise ValueError(f"parameter {prefix}kind must be one of {IRREGULARITY_KINDS}, got {kind!r}")


def default_parameters() -> dict[str, float | str]:
    """Contact geometry (wheel 0.46 m, UIC60 crown 0.30 m; reference sheet section 5), steel, no damping, even rails."""
    params: dict[str, float | str] = {"wheel_radius_m": 0.46, "rail_crown_radius_m": 0.30, "E_Pa": 210e9, "nu": 0.3,
                                      "normal_model": "hertz", "contact_damping_N_s_per_m": 0.0,
                                      "creep_law": "fastsim", "friction_coefficient": 0.3}
    for rail in ("right", "left"):
        params |= irregularity_parameters(rail)
    return params


def _geometry(params: dict) -> HertzGeometry:
    return HertzGeometry(wheel_radius_x=float(params["wheel_radius_m"]), rail_radius_y=float(params["rail_crown_radius_m"]),
                         E_wheel=float(params["E_Pa"]), E_rail=float(params["E_Pa"]),
                         nu_wheel=float(params["nu"]), nu_rail=float(params["nu"]))


def make_model(params: dict) -> WheelRailNormalContact:
    """The normal contact of four wheels (normal_model: hertz | hertz_filtered | winkler_strip)."""
    return WheelRailNormalContact(_geometry(params), irregularity_from_parameters(params, "right"),
                                  irregularity_from_parameters(params, "left"), model=str(params["normal_model"]),
                                  damping=float(params["contact_damping_N_s_per_m"]))


def make_tangential(params: dict) -> TangentialContact:
    """The creep-force model (creep_law: none | linear | fastsim | she) with the friction coefficient."""
    from contact_model.hertz import hertz_contact

    unit = hertz_contact(_geometry(params), 1.0)
    return TangentialContact(str(params["creep_law"]), float(params["friction_coefficient"]), float(params["E_Pa"]),
                             float(params["nu"]), unit.a / unit.b)
