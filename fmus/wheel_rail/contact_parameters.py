"""Wheel-rail contact model from flat FMU/scenario parameters: geometry, damping, irregularity per rail."""
from __future__ import annotations

from contact_model.hertz import HertzGeometry
from contact_model.irregularity import Irregularity, cosine_dip, dipped_joint, no_irregularity, profile_from_file
from contact_model.normal_contact import DEFAULT_WHEELS, NORMAL_MODELS, WheelRailNormalContact
from contact_model.tangential_contact import CREEP_LAWS, TangentialContact
from fmus.parameters import ParameterSpec, choice, defaults, non_negative, positive, real

IRREGULARITY_KINDS = ("none", "cosine", "dipped_joint", "file")
PLACEMENTS = ("deepest", "shift")


def irregularity_parameter_specs(rail: str) -> dict[str, ParameterSpec]:
    """Parameters of the irregularity of ``rail`` ('right' or 'left'); by default an even rail.

    kind: none | cosine (depth_m, length_m) | dipped_joint (angle_rad: sum of both slopes, length_m)
    | file. position_m: centre of a cosine dip or joint; for a file, the x of its deepest point
    (placement = deepest) or the shift added to its x column (placement = shift).
    """
    prefix = f"irregularity.{rail}."
    return {
        prefix + "kind": choice("none", IRREGULARITY_KINDS, f"shape of the {rail} rail's irregularity"),
        prefix + "file": ParameterSpec(
            "", "", f"CSV profile of the {rail} rail (x_m and z_m or dz_m columns) for kind 'file'"),
        prefix + "depth_m": non_negative(0.0, "m", f"depth of the cosine dip in the {rail} rail"),
        prefix + "length_m": positive(0.05, "m", f"length of the cosine dip or dipped joint in the {rail} rail"),
        prefix + "angle_rad": positive(0.01, "rad", f"dipped joint in the {rail} rail: sum of the two slopes"),
        prefix + "position_m": real(0.0, "m", f"centre of the {rail} rail's dip or joint; for a file its deepest point "
                                              "(placement 'deepest') or the shift of its x column (placement 'shift')"),
        prefix + "placement": choice("deepest", PLACEMENTS, f"how position_m places the {rail} rail's profile file"),
    }


def irregularity_parameters(rail: str) -> dict[str, float | str]:
    """Default parameters of the irregularity of ``rail``: an even rail."""
    return defaults(irregularity_parameter_specs(rail))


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
        try:
            if params[prefix + "placement"] == "deepest":
                return profile_from_file(params[prefix + "file"], place_deepest_at=position)
            return profile_from_file(params[prefix + "file"], shift=position)
        except ValueError as exc:
            raise ValueError(f"parameter {prefix}file: {exc}") from None
    raise ValueError(f"parameter {prefix}kind must be one of {IRREGULARITY_KINDS}, got {kind!r}")


def contact_parameter_specs() -> dict[str, ParameterSpec]:
    """Contact geometry (wheel 0.46 m, UIC60 crown 0.30 m; reference sheet section 5), steel, no damping,
    FASTSIM with friction 0.3, even rails."""
    specs = {
        "wheel_radius_m": positive(0.46, "m", "wheel rolling radius (the contact's radius along the track)"),
        "rail_crown_radius_m": positive(0.30, "m", "transverse radius of the rail head crown"),
        "E_Pa": positive(210e9, "Pa", "Young's modulus of wheel and rail steel"),
        "nu": ParameterSpec(0.3, "", "Poisson's ratio of wheel and rail steel", low=0.0, high=0.5, high_open=True),
        "normal_model": choice("hertz", NORMAL_MODELS, "normal contact model"),
        "contact_damping_N_s_per_m": non_negative(
            0.0, "N.s/m", "viscous damping of each contact, on the penetration rate"),
        "creep_law": choice("fastsim", tuple(CREEP_LAWS), "tangential creep-force law ('none': no creep forces)"),
        "friction_coefficient": non_negative(0.3, "", "wheel-rail coefficient of friction"),
    }
    for rail in ("right", "left"):
        specs |= irregularity_parameter_specs(rail)
    return specs


def default_parameters() -> dict[str, float | str]:
    """Every contact parameter with its default."""
    return defaults(contact_parameter_specs())


def _geometry(params: dict) -> HertzGeometry:
    return HertzGeometry(wheel_radius_x=float(params["wheel_radius_m"]), rail_radius_y=float(params["rail_crown_radius_m"]),
                         E_wheel=float(params["E_Pa"]), E_rail=float(params["E_Pa"]),
                         nu_wheel=float(params["nu"]), nu_rail=float(params["nu"]))


def make_model(params: dict, n_wheels: int = DEFAULT_WHEELS) -> WheelRailNormalContact:
    """The normal contact of ``n_wheels`` wheels (normal_model: hertz | hertz_filtered | winkler_strip)."""
    return WheelRailNormalContact(_geometry(params), irregularity_from_parameters(params, "right"),
                                  irregularity_from_parameters(params, "left"), model=str(params["normal_model"]),
                                  damping=float(params["contact_damping_N_s_per_m"]), n_wheels=n_wheels)


def make_tangential(params: dict) -> TangentialContact:
    """The creep-force model (creep_law: none | linear | fastsim | she) with the friction coefficient."""
    from contact_model.hertz import hertz_contact

    unit = hertz_contact(_geometry(params), 1.0)
    return TangentialContact(str(params["creep_law"]), float(params["friction_coefficient"]), float(params["E_Pa"]),
                             float(params["nu"]), unit.a / unit.b)
