"""Discrete-continuous freight bogie (source paper, Part II): flexible rotating wheelsets, rigid frame (FMI-free).

Model
-----
* Two wheelsets, each a rotating stepped-shaft Euler-Bernoulli (optionally Rayleigh) beam bending in
  the vertical and lateral planes and twisting, axially rigid, with Kelvin-Voigt material damping in
  the spinning material, discretised by finite elements (:mod:`fmus.vehicle.wheelset_beam`). Each
  wheel is a rigid ring (rim + outer web) on a massless membrane (rotational springs about the
  diameters, axial spring) with the hub part lumped on the axle.
* Axle boxes (translational masses at the journal nodes) on primary springs/dampers in x, y and z
  to a 6-DOF rigid bogie frame; secondary springs/dampers in x, y, z per side from the frame to a
  car body of infinite inertia (fixed).
* Running at constant speed V: the wheelsets spin at omega_s = -V/R about +y (rolling forward),
  so gyroscopic and circulatory terms are constant and the system is linear time-invariant.
* Equilibrium formulation (as rigid_bogie): coordinates are deviations from the static
  equilibrium under gravity (230 kN per axle), the car-body load on the secondary springs and the
  static wheel loads F_static = static_wheel_load_N on every wheel; the equations are
  M q'' + (C + omega_s G1 + tau KV) q' + (K + tau omega_s KR) q = B_f (u - u_static).
* Reduction: undamped non-rotating modes of the whole bogie up to ``mode_cutoff_Hz`` plus static
  correction vectors (residual flexibility of the discarded modes for all 16 contact loads), so the
  static response to contact forces is that of the full FE model. State x = [eta, eta'] (modal
  coordinates, mass-normalised); integrated exactly per step by FirstOrderHoldIntegrator.

Frames and signs (track frame)
------------------------------
x along travel, y lateral to the right, z downward (right-handed). Wheels i = 1..4:
1 = wheelset 1 right, 2 = wheelset 1 left, 3 = wheelset 2 right, 4 = wheelset 2 left; wheelset 1
leads (x = +wheelbase/2 from the bogie centre). Rotations are rotation vectors about +x, +y, +z.

Inputs (forces BY THE RAIL ON THE WHEEL at the contact point, as contact_model.creep_result):
* ``Fz`` (N) normal force, compression positive: it pushes the wheel up (-z).
* ``Fx`` (N) tangential force along +x, ``Fy`` (N) along +y (to the right).
* ``Mz`` (N m) spin moment about +z (downward normal) on the wheel.

Outputs per wheel:
* ``x`` (m) position of the wheel along the track (nominal, x0 + offset + V t).
* ``z`` (m), ``vz`` (m/s) vertical displacement/velocity of the contact point from static
  equilibrium, positive downward: hub-node displacement + ring tilt theta_x times the lateral offset
  e of the contact from the ring centre.
* ``Fz_static`` (N) static wheel load.
* ``vx_slip`` (m/s) longitudinal velocity of the wheel material at the contact point relative to
  the (fixed) rail: vx_slip = ux' + R phi' - e theta_z' (the nominal V - Omega R = 0 cancels);
  longitudinal creepage xi = vx_slip / V (positive = braking-type slip).
* ``vy`` (m/s) lateral velocity of the wheel material at the contact point relative to the rail:
  vy = y_ring' - R theta_x' - V theta_z (the last term is the yaw of the rolling ring);
  lateral creepage eta = vy / V.
* ``omega_z`` (rad/s) spin of the wheel about +z (downward contact normal):
  omega_z = theta_z' + omega_s theta_x = theta_z' - (V/R) theta_x; spin creepage phi = omega_z / V (1/m).
* ``V`` (m/s) running speed.

Parameter sets
--------------
``parameter_set`` selects "default", "manchester" or "worn_wheels" (see PARAMETER_SETS); a numeric
parameter whose value differs from the "default" set's value overrides the chosen set (so an
explicit value equal to the default set's value cannot override another set: documented limitation).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from contact_model.array_cache import memoized
from fmus.lti_integrator import FirstOrderHoldIntegrator
from fmus.parameters import ParameterSpec, choice, defaults, flag, non_negative, positive, real, require_valid
from fmus.vehicle.wheel_web import membrane_stiffness, web_geometry
from fmus.vehicle.wheelset_beam import (
    DOFS_PER_NODE, UX, UZ, Material, Ring, ShaftSegment, WheelsetFE, assemble_wheelset, mesh_nodes,
)

GRAVITY_M_PER_S2 = 9.81
WHEELS_PER_BOGIE = 4
FRAME_DOFS = ("x", "y", "z", "roll", "pitch", "yaw")
CAR_BODY_DOFS = ("z", "roll", "pitch")


def numeric_parameter_specs() -> dict[str, ParameterSpec]:
    """The model parameters of the default freight bogie (every one but ``parameter_set``). Sources: [paper] the
    seed paper, [sheet §n] the reference sheet /work/shared/reference/vehicle_track_data.md, [MB1] Manchester
    benchmark vehicle 1 as quoted in the sheet, [calc] derived (docs/vehicle_models.md), [estimate] engineering
    choice inside the sheet's range."""
    return {
        "wheelbase_m": positive(1.80, "m", "distance between the two wheelset centres"),  # [paper] section 3
        "static_wheel_load_N": positive(
            115e3, "N", "static vertical load of each wheel (half the axle load)"),  # [paper] 230 kN per axle
        "speed_m_per_s": non_negative(60 / 3.6, "m/s", "constant running speed"),  # [paper] Fig. 7a, 60 km/h
        "leading_wheelset_x0_m": real(0.0, "m", "position of wheelset 1 (the leading one) along the track at t = 0"),
        "wheel_radius_m": positive(0.46, "m", "rolling radius of the wheels"),  # [sheet §4, §5] 920 mm new wheel
        # standard gauge, as rigid_bogie
        "contact_half_gauge_m": positive(
            0.75, "m", "lateral distance of each wheel's contact point from the track centre"),
        # axle: stepped shaft [sheet §4] 0.16-0.18 m body, ~2.2 m long; seat/journal sizes [estimate]
        "axle_length_m": positive(2.2, "m", "overall length of the axle, journal end to journal end"),
        "axle_body_diameter_m": positive(0.17, "m", "diameter of the axle body between the wheel seats"),
        "wheel_seat_diameter_m": positive(0.20, "m", "diameter of the axle at the wheel seats (the wheel bore)"),
        "wheel_seat_length_m": positive(0.18, "m", "length of each wheel seat along the axle"),
        "axle_transition_diameter_m": positive(0.165, "m", "diameter of the axle between wheel seat and journal"),
        "axle_transition_length_m": positive(0.08, "m", "length of the axle between wheel seat and journal"),
        "journal_diameter_m": positive(0.13, "m", "diameter of the axle journals (in the axle boxes)"),
        # at +-(L/2 - journal/2) = +-1.0 m
        "journal_length_m": positive(0.20, "m", "length of each journal; the axle boxes sit at the journal centres"),
        "young_modulus_Pa": positive(2.1e11, "Pa", "Young's modulus of the wheelset steel"),  # [paper] E = 210 GPa
        "poisson_ratio": ParameterSpec(
            0.3, "", "Poisson's ratio of the wheelset steel", low=0.0, high=0.5, high_open=True),  # [paper]
        "density_kg_per_m3": positive(7850.0, "kg/m3", "density of the wheelset steel"),  # steel [lit]
        # [calc] tau = 2 zeta / omega: zeta 1 % at 100 Hz
        "material_retardation_time_s": non_negative(
            3.2e-5, "s", "Kelvin-Voigt retardation time of the wheelset material damping"),
        # wheel [calc] geometry of a 920 mm freight wheel, total 360 kg [sheet §4]
        "rim_inner_radius_m": positive(0.39, "m", "inner radius of the wheel rim (rim from here to the wheel radius)"),
        "rim_width_m": positive(0.135, "m", "axial width of the wheel rim"),
        "web_thickness_m": positive(0.035, "m", "axial thickness of the wheel web between hub and rim"),
        "hub_outer_radius_m": positive(0.14, "m", "outer radius of the wheel hub (hub from the wheel seat to here)"),
        "hub_length_m": positive(0.19, "m", "axial length of the wheel hub"),
        # [estimate] unsprung mass per wheel then ~0.65 t [sheet §4: 0.55-0.75 t]
        "axlebox_mass_kg": positive(60.0, "kg", "mass of each axle box, lumped at its journal centre"),
        # frame [sheet §4] 1.5-2.0 t, pitch 1.5-2.5e3 kg m^2; roll/yaw [estimate] as rigid_bogie
        "frame_mass_kg": positive(1800.0, "kg", "mass of the bogie frame"),
        "frame_roll_inertia_kg_m2": positive(
            1600.0, "kg.m2", "roll moment of inertia of the bogie frame about its centre of gravity"),
        "frame_pitch_inertia_kg_m2": positive(
            2000.0, "kg.m2", "pitch moment of inertia of the bogie frame about its centre of gravity"),
        # [calc] ~ roll + pitch (flat frame, perpendicular-axis theorem)
        "frame_yaw_inertia_kg_m2": positive(
            3400.0, "kg.m2", "yaw moment of inertia of the bogie frame about its centre of gravity"),
        "frame_cg_height_above_axle_m": real(
            0.15, "m", "height of the frame's centre of gravity above the axle centre lines"),  # [estimate]
        # primary suspension per axle box
        # [sheet §4] 1.2-1.6 MN/m laden
        "primary_vertical_stiffness_N_per_m": positive(
            1.4e6, "N/m", "vertical stiffness of the primary suspension, per axle box"),
        "primary_vertical_damping_N_s_per_m": non_negative(
            4e3, "N.s/m", "vertical viscous damping of the primary suspension, per axle box"),  # [MB1] 4e3 N s/m
        # [estimate] order of MB1's longitudinal value (not in the sheet)
        "primary_longitudinal_stiffness_N_per_m": positive(
            3.1e7, "N/m", "longitudinal stiffness of the primary suspension, per axle box"),
        "primary_longitudinal_damping_N_s_per_m": non_negative(
            4e3, "N.s/m", "longitudinal viscous damping of the primary suspension, per axle box"),  # [estimate]
        # [estimate] order of MB1's lateral value (not in the sheet)
        "primary_lateral_stiffness_N_per_m": positive(
            3.7e6, "N/m", "lateral stiffness of the primary suspension, per axle box"),
        "primary_lateral_damping_N_s_per_m": non_negative(
            4e3, "N.s/m", "lateral viscous damping of the primary suspension, per axle box"),  # [estimate]
        # secondary suspension per side
        "secondary_half_spacing_m": positive(
            1.0, "m", "lateral distance of each secondary suspension from the bogie centre"),  # as rigid_bogie
        "secondary_height_above_frame_cg_m": real(
            0.2, "m", "height of the secondary suspension above the frame's centre of gravity"),  # [estimate]
        "secondary_vertical_stiffness_N_per_m": positive(
            4.3e5, "N/m", "vertical stiffness of the secondary suspension, per side"),  # [MB1]
        "secondary_vertical_damping_N_s_per_m": non_negative(
            2e4, "N.s/m", "vertical viscous damping of the secondary suspension, per side"),  # [MB1]
        # [estimate] order of MB1 (not in the sheet)
        "secondary_lateral_stiffness_N_per_m": positive(
            1.6e5, "N/m", "lateral stiffness of the secondary suspension, per side"),
        "secondary_lateral_damping_N_s_per_m": non_negative(
            2e4, "N.s/m", "lateral viscous damping of the secondary suspension, per side"),  # [estimate]
        "secondary_longitudinal_stiffness_N_per_m": positive(
            1.6e5, "N/m", "longitudinal stiffness of the secondary suspension, per side"),  # [estimate]
        "secondary_longitudinal_damping_N_s_per_m": non_negative(
            2e4, "N.s/m", "longitudinal viscous damping of the secondary suspension, per side"),  # [estimate]
        # numerics
        # static correction adds the rest statically
        "mode_cutoff_Hz": positive(2000.0, "Hz", "highest natural frequency of the modes kept in the reduced model"),
        "axle_max_element_length_m": positive(
            0.05, "m", "largest finite-element length of the axle mesh"),  # converged to <0.01 % below 1 kHz
        "static_correction": flag(True, "add the residual flexibility of the discarded modes for the contact loads"),
        "rotary_inertia": flag(True, "Rayleigh axle beam (cross-section rotary inertia); false: pure Euler-Bernoulli"),
        "shear_deformation": flag(
            False, "Timoshenko axle elements (shear deformation and rotary inertia); false as the paper"),
        "rotating_damping": flag(True, "circulatory terms of the Kelvin-Voigt damping in the spinning wheelsets"),
    } | unbalance_parameter_specs()


def unbalance_parameter_specs() -> dict[str, ParameterSpec]:
    """Per wheel i: static unbalance (mass x eccentricity) and couple unbalance, none by default.

    Phases: angular position of the unbalance at t = 0, from the downward vertical (towards the contact)
    in the direction of rotation; for the couple, of its mass on the +y (right) side of the wheel plane.
    Two wheels' static unbalances make the wheelset's static (in phase) and dynamic (in opposition, a
    rotating moment) unbalance.
    """
    out = {}
    for i in range(1, WHEELS_PER_BOGIE + 1):
        out |= {
            f"wheel[{i}].unbalance_kg_m": non_negative(
                0.0, "kg.m", f"static unbalance of wheel {i}: eccentric mass times its radius"),
            f"wheel[{i}].unbalance_phase_rad": real(
                0.0, "rad", f"angle of wheel {i}'s unbalance at t = 0 from the downward vertical, in the sense of rotation"),
            f"wheel[{i}].couple_unbalance_kg_m2": non_negative(
                0.0, "kg.m2", f"couple unbalance of wheel {i}: opposite masses either side of its plane, m e d"),
            f"wheel[{i}].couple_unbalance_phase_rad": real(
                0.0, "rad", f"angle at t = 0 of the +y-side mass of wheel {i}'s couple unbalance, as the phase above"),
        }
    return out


def _default_set() -> dict[str, float | bool]:
    """The numeric parameters of the default set."""
    return defaults(numeric_parameter_specs())


PARAMETER_SETS = {
    "default": {},
    # Manchester benchmark vehicle 1 values quoted in the reference sheet §4 (frame, primary, secondary).
    # Its 1813 kg wheelset is not reproduced: the FE wheelset keeps its geometry.
    "manchester": {
        "frame_mass_kg": 2615.0, "frame_pitch_inertia_kg_m2": 1476.0,
        "primary_vertical_stiffness_N_per_m": 1.2e6, "primary_vertical_damping_N_s_per_m": 4e3,
        "secondary_vertical_stiffness_N_per_m": 4.3e5, "secondary_vertical_damping_N_s_per_m": 2e4,
    },
    # Wheels at the wear limit: 840 mm [sheet §4: ~840-860 mm]; R = 0.42 m also matches the paper's
    # "ca. 900 MPa" Part I pressure [sheet §1].
    "worn_wheels": {"wheel_radius_m": 0.42},
}


def parameter_set(name: str) -> dict[str, float]:
    """Numeric parameters of a named set (the default set with the named set's values)."""
    if name not in PARAMETER_SETS:
        raise ValueError(f"parameter_set {name!r} is not one of {', '.join(PARAMETER_SETS)}")
    return _default_set() | PARAMETER_SETS[name]


def flexible_bogie_parameter_specs() -> dict[str, ParameterSpec]:
    """Every FMU parameter of the model: ``parameter_set`` plus the numeric parameters of the default set."""
    return {"parameter_set": choice("default", tuple(PARAMETER_SETS),
                                    "named parameter set; numeric parameters that differ from the default set's "
                                    "value override it")} | numeric_parameter_specs()


def flexible_bogie_parameters() -> dict:
    """FMU parameters with defaults: ``parameter_set`` plus every numeric parameter of the default set."""
    return defaults(flexible_bogie_parameter_specs())


def resolve_parameters(params: dict) -> dict[str, float | bool]:
    """The numeric parameters: the chosen set, overridden by values that differ from the default set."""
    require_valid(params, flexible_bogie_parameter_specs(), "flexible_bogie")
    base = parameter_set(params.get("parameter_set", "default"))
    default = _default_set()
    for key, value in params.items():
        if key in default and value != default[key]:
            base[key] = value
    return base


# --------------------------------------------------------------------------- geometry and inertia
def _annulus(rho: float, r_in: float, r_out: float, width: float) -> tuple[float, float, float]:
    """(mass, polar, diametral inertia about its own centre) of a thick annulus."""
    m = rho * np.pi * (r_out ** 2 - r_in ** 2) * width
    Ip = 0.5 * m * (r_out ** 2 + r_in ** 2)
    return m, Ip, 0.5 * Ip + m * width ** 2 / 12


def wheel_inertias(p: dict[str, float]) -> dict[str, float]:
    """[calc] ring (rim + outer half of the web) and hub part (hub + inner half of the web) of one wheel."""
    rho = p["density_kg_per_m3"]
    r_bore = 0.5 * p["wheel_seat_diameter_m"]
    if not r_bore < p["hub_outer_radius_m"] < p["rim_inner_radius_m"] < p["wheel_radius_m"]:
        raise ValueError("flexible_bogie parameters must satisfy wheel_seat_diameter_m/2 < hub_outer_radius_m < "
                         f"rim_inner_radius_m < wheel_radius_m, got {r_bore!r}, {p['hub_outer_radius_m']!r}, "
                         f"{p['rim_inner_radius_m']!r}, {p['wheel_radius_m']!r}")
    r_split = 0.5 * (p["hub_outer_radius_m"] + p["rim_inner_radius_m"])
    rim = _annulus(rho, p["rim_inner_radius_m"], p["wheel_radius_m"], p["rim_width_m"])
    web_out = _annulus(rho, r_split, p["rim_inner_radius_m"], p["web_thickness_m"])
    web_in = _annulus(rho, p["hub_outer_radius_m"], r_split, p["web_thickness_m"])
    hub = _annulus(rho, r_bore, p["hub_outer_radius_m"], p["hub_length_m"])
    ring = [a + b for a, b in zip(rim, web_out)]
    hubp = [a + b for a, b in zip(hub, web_in)]
    return {"ring_mass": ring[0], "ring_I_polar": ring[1], "ring_I_diametral": ring[2],
            "hub_mass": hubp[0], "hub_I_polar": hubp[1], "hub_I_diametral": hubp[2],
            "wheel_mass": ring[0] + hubp[0]}


@dataclass(frozen=True)
class AxleLayout:
    segments: list
    hub_y: float  # hub (wheel seat) centre, +y side
    journal_y: float  # journal (axle box) centre, +y side


def axle_layout(p: dict[str, float]) -> AxleLayout:
    h = 0.5 * p["axle_length_m"]
    j0 = h - p["journal_length_m"]
    s1 = j0 - p["axle_transition_length_m"]
    s0 = s1 - p["wheel_seat_length_m"]
    if s0 <= 0:
        raise ValueError("flexible_bogie parameters journal_length_m + axle_transition_length_m + wheel_seat_length_m "
                         f"({h - s0:g} m) leave no axle body within half the axle_length_m ({h:g} m)")
    half = [(0.0, s0, p["axle_body_diameter_m"]), (s0, s1, p["wheel_seat_diameter_m"]),
            (s1, j0, p["axle_transition_diameter_m"]), (j0, h, p["journal_diameter_m"])]
    segs = [ShaftSegment(-b, -a, d) for a, b, d in reversed(half)] + [ShaftSegment(a, b, d) for a, b, d in half]
    return AxleLayout(segs, 0.5 * (s0 + s1), 0.5 * (j0 + h))


def wheelset_fe(p: dict[str, float], with_axleboxes: bool = True) -> WheelsetFE:
    """The free wheelset FE (rings 0 = right (+y), 1 = left (-y)); axle boxes as lumped masses if asked."""
    lay = axle_layout(p)
    wi = wheel_inertias(p)
    web = membrane_stiffness(web_geometry(p))
    nodes = mesh_nodes(lay.segments, p["axle_max_element_length_m"], (0.0, lay.hub_y, -lay.hub_y, lay.journal_y, -lay.journal_y))
    rings = [Ring(y_hub=s * lay.hub_y, mass=wi["ring_mass"], I_diametral=wi["ring_I_diametral"], I_polar=wi["ring_I_polar"],
                  k_theta=web["k_theta"], k_axial=web["k_axial"],
                  hub_mass=wi["hub_mass"], hub_I_diametral=wi["hub_I_diametral"], hub_I_polar=wi["hub_I_polar"])
             for s in (1.0, -1.0)]
    material = Material(p["young_modulus_Pa"], p["poisson_ratio"], p["density_kg_per_m3"])
    extra = None
    if with_axleboxes:
        jj = [int(np.argmin(np.abs(nodes - s * lay.journal_y))) for s in (1.0, -1.0)]
        extra = {j: p["axlebox_mass_kg"] for j in jj}
    return assemble_wheelset(nodes, lay.segments, material, rings, rotary_inertia=bool(p["rotary_inertia"]),
                             extra_masses=extra, shear_deformation=bool(p.get("shear_deformation", False)))


# --------------------------------------------------------------------------- vehicle assembly
@dataclass
class BogieFE:
    """Full (unreduced) matrices of one or more bogies (and car bodies) at running speed, and the contact maps.

    N wheels (4 per bogie) in the contract's order: pairs per wheelset from the front, odd = right rail.
    """

    M: np.ndarray
    K: np.ndarray  # symmetric elastic + suspension stiffness
    C: np.ndarray  # symmetric damping: suspension dampers + Kelvin-Voigt tau*KV
    G: np.ndarray  # gyroscopic (skew) at omega_s
    KC: np.ndarray  # circulatory (skew) at omega_s
    loads: np.ndarray  # n x 4N generalised forces per unit input [Fz1..N, Fx1..N, Fy1..N, Mz1..N]
    rows: dict[str, np.ndarray]  # 'x','y','z','theta_x','theta_z': N x n contact maps
    wheelsets: list[WheelsetFE]
    offsets: list[int]  # first DOF of each wheelset
    frame: int  # first DOF of the first bogie's frame
    labels: list[str]
    omega_s: float
    gravity_load: np.ndarray  # absolute static load vector: gravity + the fixed car body's load on its secondary springs
    journal_nodes: list[int]
    K_secondary: np.ndarray  # the share of K of the secondary springs to the fixed car body (zero if none)
    unbalance: np.ndarray  # n x 2: rotating unbalance loads per unit omega_s^2 on cos, sin(omega_s t)
    frames: list[int]  # first DOF of each bogie's frame
    car_bodies: list[int]  # first DOF (z, roll, pitch) of each flexible-suspended car body
    wheel_x: np.ndarray  # N: nominal x (m) of each wheel in the vehicle frame (bogie centres at bogie_x)

    @property
    def n(self) -> int:
        return self.M.shape[0]

    @property
    def n_wheels(self) -> int:
        return self.rows["z"].shape[0]


@dataclass(frozen=True)
class CarBody:
    """A rigid car body on the secondary springs of some bogies.

    DOFs (CAR_BODY_DOFS): bounce z (m, down) and roll, pitch (rad, about +x, +y) about its centre of gravity;
    its longitudinal, lateral and yaw motion are held. ``x_m``: CG position in the vehicle frame (m);
    ``cg_height_above_secondary_m``: height of the CG above the secondary springs' top points (m).
    """

    mass_kg: float
    roll_inertia_kg_m2: float
    pitch_inertia_kg_m2: float
    x_m: float
    cg_height_above_secondary_m: float
    bogies: tuple[int, ...]


def _frame_point_rows(n: int, f0: int, r: np.ndarray) -> np.ndarray:
    """3 x n: displacement (x, y, z) of a frame point at r (from the frame CG): u + theta x r."""
    R = np.zeros((3, n))
    R[:, f0:f0 + 3] = np.eye(3)
    rx, ry, rz = r
    # theta x r = (ty rz - tz ry, tz rx - tx rz, tx ry - ty rx)
    R[0, f0 + 4], R[0, f0 + 5] = rz, -ry
    R[1, f0 + 5], R[1, f0 + 3] = rx, -rz
    R[2, f0 + 3], R[2, f0 + 4] = ry, -rx
    return R


def _car_body_point_rows(n: int, c0: int, r: np.ndarray) -> np.ndarray:
    """3 x n: displacement (x, y, z) of a car-body point at r (from its CG) for the DOFs z, roll, pitch at c0."""
    R = np.zeros((3, n))
    rx, ry, rz = r
    R[2, c0] = 1.0
    R[0, c0 + 2] = rz  # pitch theta_y: x = theta_y rz, z = -theta_y rx
    R[2, c0 + 2] = -rx
    R[1, c0 + 1] = -rz  # roll theta_x: y = -theta_x rz, z = theta_x ry
    R[2, c0 + 1] = ry
    return R


def car_body_load_per_side(p: dict[str, float], bogie_mass: float) -> float:
    """Load (N) of the fixed car body on each secondary spring of a bogie with static wheel loads static_wheel_load_N."""
    load = 0.5 * (WHEELS_PER_BOGIE * p["static_wheel_load_N"] - GRAVITY_M_PER_S2 * bogie_mass)
    if load <= 0:
        raise ValueError("static_wheel_load_N is smaller than the bogie's own weight per wheel: the car body would pull the bogie up")
    return load


def build_bogie_fe(p: dict[str, float], speed: float | None = None) -> BogieFE:
    """The single bogie (wheelsets 0 leading, 1 trailing; frame last) under a fixed car body, at ``speed`` (m/s)."""
    return assemble_vehicle_fe(p, (0.0,), (), speed)


def assemble_vehicle_fe(p: dict[str, float], bogie_x: tuple[float, ...], car_bodies: tuple[CarBody, ...] = (),
                        speed: float | None = None) -> BogieFE:
    """Assemble bogies centred at ``bogie_x`` (m, vehicle frame, from the front) at running speed ``speed`` (m/s).

    DOFs: per bogie its two wheelsets (leading first) and its 6-DOF frame, then 3 DOFs per car body. A bogie
    listed by a car body has its secondary springs to that body's DOFs; any other to a fixed car body of
    infinite inertia, whose load (from ``static_wheel_load_N``) is then part of ``gravity_load``. The per-wheel
    unbalance parameters wheel[i].* apply where given (a model that declares none has none).
    """
    V = p["speed_m_per_s"] if speed is None else speed
    R = p["wheel_radius_m"]
    omega_s = -V / R
    tau = p["material_retardation_time_s"]
    carried: dict[int, int] = {}  # bogie -> the car body on its secondary springs
    for c, body in enumerate(car_bodies):
        for b in body.bogies:
            if b in carried or not 0 <= b < len(bogie_x):
                raise ValueError(f"car bodies must carry distinct bogies among 0..{len(bogie_x) - 1}, got "
                                 f"{[body.bogies for body in car_bodies]}")
            carried[b] = c
    n_bogies = len(bogie_x)
    one = wheelset_fe(p)
    ws = [one] * (2 * n_bogies)
    nw = one.n
    per_bogie = 2 * nw + 6
    offsets = [b * per_bogie + k * nw for b in range(n_bogies) for k in range(2)]
    frames = [b * per_bogie + 2 * nw for b in range(n_bogies)]
    bodies = [n_bogies * per_bogie + 3 * c for c in range(len(car_bodies))]
    n = n_bogies * per_bogie + 3 * len(car_bodies)
    M, K, C, G, KC = (np.zeros((n, n)) for _ in range(5))
    lay = axle_layout(p)
    a = 0.5 * p["wheelbase_m"]
    for k, fe in enumerate(ws):
        s = slice(offsets[k], offsets[k] + nw)
        M[s, s] += fe.M
        K[s, s] += fe.K
        C[s, s] += tau * fe.KV
        G[s, s] += omega_s * fe.G1
        if p["rotating_damping"]:
            KC[s, s] += tau * omega_s * fe.KR
    for f0 in frames:
        M[f0:f0 + 6, f0:f0 + 6] = np.diag([p["frame_mass_kg"]] * 3 + [
            p["frame_roll_inertia_kg_m2"], p["frame_pitch_inertia_kg_m2"], p["frame_yaw_inertia_kg_m2"]])
    for c0, body in zip(bodies, car_bodies):
        M[c0:c0 + 3, c0:c0 + 3] = np.diag([body.mass_kg, body.roll_inertia_kg_m2, body.pitch_inertia_kg_m2])

    def spring(d: np.ndarray, k: float, c: float, into: np.ndarray = K) -> None:
        j = np.flatnonzero(d)  # the outer product's other entries are zero
        into[np.ix_(j, j)] += k * np.outer(d[j], d[j])
        C[np.ix_(j, j)] += c * np.outer(d[j], d[j])

    hf = p["frame_cg_height_above_axle_m"]
    journal_nodes = []
    prim = {0: "longitudinal", 1: "lateral", 2: "vertical"}
    for k, fe in enumerate(ws):
        xk = a if k % 2 == 0 else -a
        f0 = frames[k // 2]
        for side in (1.0, -1.0):
            j = fe.node_index(side * lay.journal_y)
            journal_nodes.append(offsets[k] + j * DOFS_PER_NODE)
            box = np.zeros((3, n))
            box[0, offsets[k] + fe.node_dof(j, UX)] = 1.0
            box[1, offsets[k] + fe.y_axle] = 1.0
            box[2, offsets[k] + fe.node_dof(j, UZ)] = 1.0
            fp = _frame_point_rows(n, f0, np.array([xk, side * lay.journal_y, hf]))
            for comp, name in prim.items():
                spring(fp[comp] - box[comp], p[f"primary_{name}_stiffness_N_per_m"], p[f"primary_{name}_damping_N_s_per_m"])
    hs = p["secondary_height_above_frame_cg_m"]
    fixed_rows = []  # vertical rows of the secondary springs to the fixed car body, per fixed bogie
    K_sec = np.zeros((n, n))
    for b, f0 in enumerate(frames):
        sec_rows = []
        for side in (1.0, -1.0):
            fp = _frame_point_rows(n, f0, np.array([0.0, side * p["secondary_half_spacing_m"], -hs]))
            if b in carried:
                body = car_bodies[carried[b]]
                fp = fp - _car_body_point_rows(n, bodies[carried[b]], np.array(
                    [bogie_x[b] - body.x_m, side * p["secondary_half_spacing_m"], body.cg_height_above_secondary_m]))
            sec_rows.append(fp[2])
            for comp, name in ((0, "longitudinal"), (1, "lateral"), (2, "vertical")):
                spring(fp[comp], p[f"secondary_{name}_stiffness_N_per_m"], p[f"secondary_{name}_damping_N_s_per_m"],
                       K if b in carried else K_sec)
        if b not in carried:
            fixed_rows.append((b, sec_rows))
    K += K_sec

    n_wheels = WHEELS_PER_BOGIE * n_bogies
    rows = {key: np.zeros((n_wheels, n)) for key in ("x", "y", "z", "theta_x", "theta_z")}
    g_half = p["contact_half_gauge_m"]
    wheel_x = np.zeros(n_wheels)
    for i in range(n_wheels):
        k, ring = divmod(i, 2)  # ring 0 = right (+y), 1 = left (-y)
        fe = ws[k]
        side = 1.0 if ring == 0 else -1.0
        e = side * (g_half - lay.hub_y)
        wheel_x[i] = bogie_x[k // 2] + (a if k % 2 == 0 else -a)
        for key, row in fe.contact_rows(ring, R, e).items():
            rows[key][i, offsets[k]:offsets[k] + nw] = row
    loads = np.hstack([-rows["z"].T, rows["x"].T, rows["y"].T, rows["theta_z"].T])
    unbalance = np.zeros((n, 2))
    sense = np.sign(omega_s)  # phases count in the direction of rotation; angles about +y = sense * phase
    for i in range(n_wheels):
        k, ring = divmod(i, 2)
        w = f"wheel[{i + 1}]."
        if w + "unbalance_kg_m" in p:
            unbalance[offsets[k]:offsets[k] + nw] += ws[k].rotating_unbalance(
                ring, p[w + "unbalance_kg_m"], sense * p[w + "unbalance_phase_rad"],
                p[w + "couple_unbalance_kg_m2"], sense * p[w + "couple_unbalance_phase_rad"])

    # absolute static loads: gravity on every mass plus the fixed car body's load on its secondary springs
    rz = np.zeros(n)
    for k, fe in enumerate(ws):
        rz[offsets[k]:offsets[k] + nw] = fe.rigid_translation("z")
    for f0 in frames:
        rz[f0 + 2] = 1.0
    rz[bodies] = 1.0
    gravity_load = GRAVITY_M_PER_S2 * (M @ rz)
    for b, sec_rows in fixed_rows:
        mine = np.zeros(n)
        mine[b * per_bogie:(b + 1) * per_bogie] = rz[b * per_bogie:(b + 1) * per_bogie]
        gravity_load = gravity_load + car_body_load_per_side(p, float(mine @ M @ mine)) * (sec_rows[0] + sec_rows[1])

    labels = []
    for b in range(n_bogies):
        labels += [f"ws{k + 1}.{lab}" for k in (2 * b, 2 * b + 1) for lab in one.labels]
        labels += [f"{'frame' if n_bogies == 1 else f'bogie{b + 1}.frame'}.{d}" for d in FRAME_DOFS]
    labels += [f"car_body{c + 1}.{d}" for c in range(len(car_bodies)) for d in CAR_BODY_DOFS]
    return BogieFE(M=M, K=K, C=C, G=G, KC=KC, loads=loads, rows=rows, wheelsets=ws, offsets=offsets, frame=frames[0],
                   labels=labels, omega_s=omega_s, gravity_load=gravity_load, journal_nodes=journal_nodes,
                   K_secondary=K_sec, unbalance=unbalance, frames=frames, car_bodies=bodies, wheel_x=wheel_x)


def static_equilibrium(fe: BogieFE) -> tuple[np.ndarray, np.ndarray]:
    """Absolute static state of the non-rotating bogie on rigid rails (contact points pinned in x, y, z).

    The car body rests on the secondary springs with its load (so the springs transmit exactly that
    load: their stiffness to the fixed body is left out here). Returns (q_static (m, rad), normal
    contact forces (N, compression positive)) under gravity and the car-body load from the full FE
    model: an independent check of the load balance behind the equilibrium formulation.
    """
    Cn = np.vstack([fe.rows["z"], fe.rows["x"], fe.rows["y"]])
    nc = Cn.shape[0]
    KKT = np.block([[fe.K - fe.K_secondary, -Cn.T], [Cn, np.zeros((nc, nc))]])
    sol = np.linalg.solve(KKT, np.concatenate([fe.gravity_load, np.zeros(nc)]))
    q, r = sol[:fe.n], sol[fe.n:]
    return q, -r[:fe.n_wheels]  # r: force on the wheel along +z; compression pushes up


# --------------------------------------------------------------------------- modal reduction
def generalized_eigh(K: np.ndarray, M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """scipy.linalg.eigh(K, M) (eigenvalues ascending, M-orthonormal vectors), memoized on disk
    (contact_model.array_cache): a bogie whose reduction is cached neither imports scipy nor repeats the solve."""
    def compute():
        from scipy.linalg import eigh

        w2, Phi = eigh(K, M)
        return {"w2": w2, "Phi": Phi}

    found = memoized("eigh", (K, M), compute)
    return found["w2"], found["Phi"]


@dataclass
class Reduction:
    T: np.ndarray  # n x m basis: retained modes then static-correction vectors (M-orthonormal)
    frequencies_Hz: np.ndarray  # undamped non-rotating frequency of every basis vector (m)
    n_modes: int  # retained normal modes (the first n_modes columns)


def modal_reduction(M: np.ndarray, K: np.ndarray, loads: np.ndarray, cutoff_Hz: float,
                    static_correction: bool = True, rel_tol: float = 1e-10) -> Reduction:
    """Normal modes below ``cutoff_Hz`` plus the residual static flexibility of the rest for ``loads``."""
    w2, Phi = generalized_eigh(K, M)
    w2 = np.maximum(w2, 0.0)
    keep = w2 < (2 * np.pi * cutoff_Hz) ** 2
    Phi_r = Phi[:, keep]
    cols, freqs = [Phi_r], [np.sqrt(w2[keep]) / (2 * np.pi)]
    if static_correction and not keep.all():
        Phi_d, w2_d = Phi[:, ~keep], w2[~keep]
        X = Phi_d @ ((Phi_d.T @ loads) / w2_d[:, None])  # residual flexibility of the discarded modes
        S = X.T @ M @ X
        lam, U = np.linalg.eigh(0.5 * (S + S.T))
        ok = lam > rel_tol * max(lam.max(), 0.0)
        if ok.any():
            Y = X @ (U[:, ok] / np.sqrt(lam[ok]))
            Ky = Y.T @ K @ Y
            mu, Vk = np.linalg.eigh(0.5 * (Ky + Ky.T))
            cols.append(Y @ Vk)
            freqs.append(np.sqrt(np.maximum(mu, 0.0)) / (2 * np.pi))
    return Reduction(T=np.hstack(cols), frequencies_Hz=np.concatenate(freqs), n_modes=int(keep.sum()))


# --------------------------------------------------------------------------- the model
class ReducedVehicle:
    """Linear vehicle from an assembled FE (BogieFE), modally reduced; ``state['x']`` = [eta, eta'] (reduced coordinates).

    Force vectors F given to derivative/advance hold either the N normal forces [Fz1..N] or all 4N
    inputs [Fz1..N, Fx1..N, Fy1..N, Mz1..N] (N, N m); N = ``n_wheels``, from the FE's contact maps.
    ``F_static`` (N) are the static wheel loads under which state 0 is the static equilibrium.
    """

    def __init__(self, p: dict[str, float], fe: BogieFE, F_static: np.ndarray):
        self.p = p
        self.fe = fe
        self.n_wheels = nwh = fe.n_wheels
        n_loads = 4 * nwh
        self.unbalanced = bool(np.any(fe.unbalance))
        corrected = np.hstack([fe.loads, fe.unbalance]) if self.unbalanced else fe.loads
        self.reduction = red = modal_reduction(fe.M, fe.K, corrected, p["mode_cutoff_Hz"], bool(p["static_correction"]))
        T = red.T
        m = T.shape[1]
        Mr = T.T @ fe.M @ T
        Kr = T.T @ (fe.K + fe.KC) @ T
        Cr = T.T @ (fe.C + fe.G) @ T
        self.K_elastic = 0.5 * (T.T @ fe.K @ T + (T.T @ fe.K @ T).T)
        self.M_reduced = 0.5 * (Mr + Mr.T)
        Minv = np.linalg.inv(self.M_reduced)
        self.A = np.block([[np.zeros((m, m)), np.eye(m)], [-Minv @ Kr, -Minv @ Cr]])
        self.B = np.vstack([np.zeros((m, n_loads)), Minv @ (T.T @ fe.loads)])
        self.omega_s = w = fe.omega_s
        # unbalance: x' = A x + B u + B_unbalance [cos(omega_s t), sin(omega_s t)]
        self.B_unbalance = np.vstack([np.zeros((m, 2)), w * w * (Minv @ (T.T @ fe.unbalance))])
        if self.unbalanced:  # integrated exactly: cos and sin as two more states of a harmonic exosystem
            A_aug = np.block([[self.A, self.B_unbalance], [np.zeros((2, 2 * m)), np.array([[0.0, -w], [w, 0.0]])]])
            self.integrator = FirstOrderHoldIntegrator(A_aug, np.vstack([self.B, np.zeros((2, n_loads))]))
        else:
            self.integrator = FirstOrderHoldIntegrator(self.A, self.B)
        self.n_coordinates = m
        self.F_static = np.asarray(F_static, float)
        if self.F_static.shape != (nwh,):
            raise ValueError(f"F_static must have one load per wheel ({nwh}), got shape {self.F_static.shape}")
        self.u_static = np.concatenate([self.F_static, np.zeros(3 * nwh)])
        self.speed = p["speed_m_per_s"]
        R = p["wheel_radius_m"]
        self.Z, self.X, self.Y = fe.rows["z"] @ T, fe.rows["x"] @ T, fe.rows["y"] @ T
        self.TX, self.TZ = fe.rows["theta_x"] @ T, fe.rows["theta_z"] @ T
        zero = np.zeros((nwh, m))
        # y_out = O @ x for x = [eta, eta']: z, vz, vx_slip, vy, omega_z
        self.O = {"z": np.hstack([self.Z, zero]), "vz": np.hstack([zero, self.Z]),
                  "vx_slip": np.hstack([zero, self.X]),
                  "vy": np.hstack([self.omega_s * R * self.TZ, self.Y]),
                  "omega_z": np.hstack([self.omega_s * self.TX, self.TZ])}
        self._O_stacked = np.vstack(list(self.O.values()))
        self.wheel_offsets = fe.wheel_x - fe.wheel_x[0]  # from the leading wheelset
        self.state = {"x": np.zeros(2 * m)}

    def _inputs(self, F: np.ndarray) -> np.ndarray:
        F = np.asarray(F, float)
        n = self.n_wheels
        if F.shape == (n,):
            return np.concatenate([F, np.zeros(3 * n)]) - self.u_static
        if F.shape == (4 * n,):
            return F - self.u_static
        raise ValueError(f"force vector must have {n} (Fz) or {4 * n} (Fz, Fx, Fy, Mz) entries, got shape {F.shape}")

    def wheel_positions(self, t: float) -> np.ndarray:
        return self.p["leading_wheelset_x0_m"] + self.wheel_offsets + self.speed * t

    def outputs(self, t: float, x: np.ndarray) -> dict[str, np.ndarray]:
        stacked = self._O_stacked @ x  # one product for every kinematic output
        n = self.n_wheels
        out = {key: stacked[k * n:(k + 1) * n] for k, key in enumerate(self.O)}
        out["x"] = self.wheel_positions(t)
        out["Fz_static"] = self.F_static
        out["V"] = np.full(n, self.speed)
        return out

    def spin_phase(self, t: float) -> np.ndarray:
        """[cos(omega_s t), sin(omega_s t)]: the state of the unbalance exosystem at time t (s)."""
        return np.array([np.cos(self.omega_s * t), np.sin(self.omega_s * t)])

    def derivative(self, t: float, x: np.ndarray, F: np.ndarray) -> np.ndarray:
        dx = self.A @ x + self.B @ self._inputs(F)
        return dx + self.B_unbalance @ self.spin_phase(t) if self.unbalanced else dx

    def advance(self, t: float, h: float, F0: np.ndarray, F1: np.ndarray) -> np.ndarray:
        u0, u1 = self._inputs(F0), self._inputs(F1)
        x = self.state["x"]
        if self.unbalanced:
            self.state["x"] = self.integrator.step(np.concatenate([x, self.spin_phase(t)]), u0, u1, h)[:x.size]
        else:
            self.state["x"] = self.integrator.step(x, u0, u1, h)
        return self.state["x"]

    def energy(self, x: np.ndarray) -> float:
        """Kinetic plus elastic energy (J) of the motion about static equilibrium."""
        m = self.n_coordinates
        q, v = x[:m], x[m:]
        return float(0.5 * v @ self.M_reduced @ v + 0.5 * q @ self.K_elastic @ q)

    def full_displacements(self, x: np.ndarray) -> np.ndarray:
        """Physical FE coordinates q (deviation from equilibrium) of state x."""
        return self.reduction.T @ x[:self.n_coordinates]


class FlexibleBogie(ReducedVehicle):
    """Flexible-wheelset bogie under a fixed car body, 4 wheels (see the module docstring); static loads
    ``static_wheel_load_N`` on every wheel."""

    def __init__(self, params: dict[str, float], n_wheels: int = WHEELS_PER_BOGIE):
        require_valid(params, numeric_parameter_specs(), "flexible_bogie")
        if n_wheels != WHEELS_PER_BOGIE:
            raise ValueError(f"flexible_bogie has {WHEELS_PER_BOGIE} wheels, got n_wheels = {n_wheels!r}")
        p = dict(params)
        super().__init__(p, build_bogie_fe(p), np.full(WHEELS_PER_BOGIE, p["static_wheel_load_N"]))
