"""Loaded four-axle freight wagon: two flexible bogies under one rigid car body (FMI-free).

Model
-----
* k = n_wheels / 8 wagons one behind the other, not coupled to each other (buffers and couplers are not
  modelled: each wagon's dynamics are its own).
* Each wagon: two flexible_bogie bogies (the same parameters, :mod:`fmus.vehicle.flexible_bogie_model`:
  flexible rotating wheelsets, axle boxes, 6-DOF frames) whose secondary springs/dampers (x, y, z per
  side) connect to one rigid car body of finite mass and inertia. Car-body DOFs: bounce z, roll and
  pitch about its centre of gravity; its longitudinal, lateral and yaw motion are held (the secondary
  springs' top points move only through those three DOFs). The assembly (``assemble_vehicle_fe``),
  the modal reduction and the exact integrator are the bogie's (``ReducedVehicle``).
* Equilibrium formulation as the bogie: state 0 is the static equilibrium under gravity on every
  mass (car body included) with the static wheel loads ``F_static`` from the equilibrium of the whole
  wagon (direct solve of the unreduced FE on rigid rails, ``static_equilibrium``); they are equal by
  the wagon's symmetry, (gravity x total mass) / 8 each. The car-body mass is the parameter; the
  default gives the paper's 230 kN axle load.
* Not modelled: buffers, couplers and train forces; the car body's flexibility; its lateral, yaw and
  longitudinal motion; gravity's geometric (pendulum) stiffness; wheel unbalance (the bogie's per-wheel
  unbalance parameters are not declared for the wagon).

Wheels (contract): pairs per wheelset from the front, odd = right rail. Wagon j (0-based) has wheels
8j + 1 .. 8j + 8: its leading bogie's wheelsets, then its trailing bogie's. Positions along the track
at t = 0: wagon j's leading wheelset at ``leading_wheelset_x0_m - j length_over_buffers_m``; its
bogie centres ``wheelbase_m / 2`` and ``wheelbase_m / 2 + bogie_pivot_spacing_m`` behind it; the car
body's centre of gravity midway between them. Ports, frames and signs as flexible_bogie.
"""
from __future__ import annotations

import numpy as np

from fmus.parameters import ParameterSpec, choice, positive, require_valid
from fmus.vehicle.flexible_bogie_model import (
    PARAMETER_SETS,
    BogieFE,
    CarBody,
    ReducedVehicle,
    _default_set,
    assemble_vehicle_fe,
    numeric_parameter_specs,
    parameter_set,
    static_equilibrium,
)

WHEELS_PER_WAGON = 8


def wheel_count_problem(n: int) -> str | None:
    """None if the wagon can have ``n`` wheels (a positive multiple of 8: n / 8 wagons), else why not."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < WHEELS_PER_WAGON or n % WHEELS_PER_WAGON:
        return f"a wagon has {WHEELS_PER_WAGON} wheels: a positive multiple of 8 (one or more wagons), not {n!r}"
    return None


def car_body_parameter_specs() -> dict[str, ParameterSpec]:
    """The wagon's own parameters (car body and wagon geometry). Sources in docs/vehicle_models.md#wagon:
    [Sgns] the brief's Sgns-type container wagon data, [calc] derived there, [estimate] engineering choice."""
    return {
        # [calc] 8 x 115 kN / g - 2 x 4240.55 kg (the bogies): the paper's 230 kN axle load (to 0.01 N per wheel)
        "car_body_mass_kg": positive(85300.76, "kg", "mass of the loaded car body (underframe + payload)"),
        # [calc] underframe 11.5 t and 73.8 t of containers as uniform blocks about the common CG
        "car_body_roll_inertia_kg_m2": positive(
            1.09e5, "kg.m2", "roll moment of inertia of the car body about its centre of gravity"),
        "car_body_pitch_inertia_kg_m2": positive(
            2.47e6, "kg.m2", "pitch moment of inertia of the car body about its centre of gravity"),
        # [calc] CG 2.25 m above the rail, secondary springs 0.81 m above it
        "car_body_cg_height_above_secondary_m": positive(
            1.44, "m", "height of the car body's centre of gravity above the secondary springs' top points"),
        "bogie_pivot_spacing_m": positive(14.2, "m", "distance between the two bogie centres of a wagon"),  # [Sgns]
        "length_over_buffers_m": positive(
            19.74, "m", "length of a wagon over buffers: the spacing of consecutive wagons"),  # [Sgns]
    }


def wagon_numeric_parameter_specs() -> dict[str, ParameterSpec]:
    """The bogies' numeric parameters (flexible_bogie's, less the static wheel load, which follows from the
    masses here, and the per-wheel unbalance) plus the car body's."""
    bogie = {k: v for k, v in numeric_parameter_specs().items()
             if k != "static_wheel_load_N" and not k.startswith("wheel[")}
    return bogie | car_body_parameter_specs()


def wagon_parameter_specs() -> dict[str, ParameterSpec]:
    """Every FMU parameter of the model: the bogies' ``parameter_set`` plus the numeric parameters."""
    return {"parameter_set": choice("default", tuple(PARAMETER_SETS),
                                    "named parameter set of the bogies; numeric parameters that differ from the "
                                    "default set's value override it")} | wagon_numeric_parameter_specs()


def resolve_wagon_parameters(params: dict) -> dict[str, float | bool]:
    """The numeric parameters: the chosen bogie set and the car-body defaults, overridden by values that differ
    from the defaults (the same rule as flexible_bogie's ``resolve_parameters``)."""
    specs = wagon_numeric_parameter_specs()
    require_valid(params, wagon_parameter_specs(), "wagon")
    default = {k: v for k, v in _default_set().items() if k in specs} | {
        k: s.default for k, s in car_body_parameter_specs().items()}
    base = {k: v for k, v in parameter_set(params.get("parameter_set", "default")).items() if k in specs} | {
        k: s.default for k, s in car_body_parameter_specs().items()}
    for key, value in params.items():
        if key in default and value != default[key]:
            base[key] = value
    return base


def wagon_layout(p: dict[str, float], n_wagons: int) -> tuple[tuple[float, ...], tuple[CarBody, ...]]:
    """Bogie centres (m, vehicle frame: wagon 1's leading wheelset at 0) and car bodies of ``n_wagons`` wagons."""
    a, s, L = 0.5 * p["wheelbase_m"], p["bogie_pivot_spacing_m"], p["length_over_buffers_m"]
    if s <= p["wheelbase_m"]:
        raise ValueError(f"wagon parameter bogie_pivot_spacing_m ({s:g} m) must exceed wheelbase_m "
                         f"({p['wheelbase_m']:g} m): the bogies would overlap")
    if L <= s + p["wheelbase_m"]:
        raise ValueError(f"wagon parameter length_over_buffers_m ({L:g} m) must exceed bogie_pivot_spacing_m + "
                         f"wheelbase_m ({s + p['wheelbase_m']:g} m): consecutive wagons' wheelsets would overlap")
    bogie_x, bodies = [], []
    for j in range(n_wagons):
        front = -j * L - a
        bogie_x += [front, front - s]
        bodies.append(CarBody(mass_kg=p["car_body_mass_kg"], roll_inertia_kg_m2=p["car_body_roll_inertia_kg_m2"],
                              pitch_inertia_kg_m2=p["car_body_pitch_inertia_kg_m2"], x_m=front - 0.5 * s,
                              cg_height_above_secondary_m=p["car_body_cg_height_above_secondary_m"],
                              bogies=(2 * j, 2 * j + 1)))
    return tuple(bogie_x), tuple(bodies)


def build_wagon_fe(p: dict[str, float], n_wheels: int = WHEELS_PER_WAGON, speed: float | None = None) -> BogieFE:
    """The unreduced FE of n_wheels / 8 wagons at running speed ``speed`` (m/s; default the parameter)."""
    problem = wheel_count_problem(n_wheels)
    if problem:
        raise ValueError(problem)
    bogie_x, bodies = wagon_layout(p, n_wheels // WHEELS_PER_WAGON)
    return assemble_vehicle_fe(p, bogie_x, bodies, speed)


class Wagon(ReducedVehicle):
    """n_wheels / 8 uncoupled loaded freight wagons (see the module docstring); ``state['x']`` = [eta, eta']."""

    def __init__(self, params: dict[str, float], n_wheels: int = WHEELS_PER_WAGON):
        require_valid(params, wagon_numeric_parameter_specs(), "wagon")
        p = dict(params)
        fe = build_wagon_fe(p, n_wheels)
        super().__init__(p, fe, static_equilibrium(fe)[1])
        self.n_wagons = n_wheels // WHEELS_PER_WAGON
