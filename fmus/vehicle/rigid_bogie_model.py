"""Rigid two-axle freight bogie in the vertical direction (FMI-free).

Degrees of freedom q (displacements from static equilibrium, z positive downward):
frame bounce z_f (m), pitch theta_f (rad, positive when the leading end goes down), roll phi_f
(rad, positive when the right side goes down); wheelset k = 1, 2: bounce z_k (m), roll phi_k (rad).
Primary springs/dampers at each axle box, secondary springs/dampers per side from the frame to a
car body of infinite inertia. Wheels i = 1..4: 1 = wheelset 1 right, 2 = wheelset 1 left,
3 = wheelset 2 right, 4 = wheelset 2 left; wheelset 1 leads.

Equations: M q'' + C q' + K q = -W^T (F - F_static), with F the normal contact forces on the
wheels (N, compression positive, pushing the wheels up) and W the map from q to the wheel contact
point heights. Spring preloads balance gravity and the car body load so that q = 0 is the static
equilibrium with F = F_static on every wheel: the bogie starts with no transient.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fmus.lti_integrator import FirstOrderHoldIntegrator
from fmus.parameters import ParameterSpec, defaults, non_negative, positive, real, require_valid

GRAVITY_M_PER_S2 = 9.81
BOGIE_WHEELS = 4  # the model's wheels, numbered as the interface contract's


def rigid_bogie_parameter_specs() -> dict[str, ParameterSpec]:
    """The rigid freight bogie's parameters with their defaults; sources in the comments."""
    return {
        "wheelbase_m": positive(1.80, "m", "distance between the two wheelset centres"),  # source paper, section 3
        "static_wheel_load_N": positive(
            115e3, "N", "static vertical load of each wheel (half the axle load)"),  # source paper: 230 kN per axle
        "frame_mass_kg": positive(1800.0, "kg", "mass of the bogie frame"),  # reference sheet section 4: 1.5-2.0 t
        # reference sheet section 4: 1.5-2.5e3 kg m^2
        "frame_pitch_inertia_kg_m2": positive(2000.0, "kg.m2", "pitch moment of inertia of the bogie frame"),
        # estimate: frame mass at ~0.95 m radius of gyration
        "frame_roll_inertia_kg_m2": positive(1600.0, "kg.m2", "roll moment of inertia of the bogie frame"),
        "wheelset_mass_kg": positive(
            1250.0, "kg", "mass of each wheelset (axle and two wheels)"),  # reference sheet section 4: 1.1-1.4 t
        # 2 x 360 kg wheels at 0.75 m + 530 kg axle of 2.2 m
        "wheelset_roll_inertia_kg_m2": positive(600.0, "kg.m2", "roll moment of inertia of each wheelset"),
        # standard gauge: contact points ~1.5 m apart
        "contact_half_gauge_m": positive(
            0.75, "m", "lateral distance of each wheel's contact point from the track centre"),
        # axle boxes outside the wheels (Y25 family)
        "primary_half_spacing_m": positive(
            1.0, "m", "lateral distance of the axle boxes (primary suspension) from the track centre"),
        # reference sheet section 4: 1.2-1.6 MN/m laden
        "primary_stiffness_N_per_m": positive(
            1.4e6, "N/m", "vertical stiffness of the primary suspension, per axle box"),
        # Manchester benchmark vehicle 1 (Iwnicki 1998)
        "primary_damping_N_s_per_m": non_negative(
            4e3, "N.s/m", "vertical viscous damping of the primary suspension, per axle box"),
        "secondary_half_spacing_m": positive(
            1.0, "m", "lateral distance of each secondary suspension from the bogie centre"),
        "secondary_stiffness_N_per_m": positive(
            4.3e5, "N/m", "vertical stiffness of the secondary suspension, per side"),  # Manchester benchmark vehicle 1
        # Manchester benchmark vehicle 1
        "secondary_damping_N_s_per_m": non_negative(
            2e4, "N.s/m", "vertical viscous damping of the secondary suspension, per side"),
        "speed_m_per_s": non_negative(60 / 3.6, "m/s", "constant running speed"),  # source paper, Fig. 7a
        "leading_wheelset_x0_m": real(0.0, "m", "position of wheelset 1 (the leading one) along the track at t = 0"),
    }


def freight_bogie_rigid_parameters() -> dict[str, float]:
    """Default rigid freight bogie (units in the keys)."""
    return defaults(rigid_bogie_parameter_specs())


@dataclass(frozen=True)
class LinearMechanicalSystem:
    """M q'' + C q' + K q = W^T f, with outputs z = W q; all SI."""

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    W: np.ndarray

    def first_order(self) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) of x' = A x + B f for x = [q, q']."""
        n = self.M.shape[0]
        Minv = np.linalg.inv(self.M)
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ self.K, -Minv @ self.C]])
        B = np.vstack([np.zeros((n, self.W.shape[0])), Minv @ self.W.T])
        return A, B


def _add_element(matrix: np.ndarray, d: np.ndarray, value: float) -> None:
    """Add a spring or damper of given value acting on the relative displacement d . q."""
    matrix += value * np.outer(d, d)


def rigid_bogie_system(p: dict[str, float]) -> LinearMechanicalSystem:
    """Mass, damping, stiffness and wheel-output matrices of the rigid bogie (DOF order in module doc)."""
    n = 7
    half_wb = 0.5 * p["wheelbase_m"]
    M = np.diag([p["frame_mass_kg"], p["frame_pitch_inertia_kg_m2"], p["frame_roll_inertia_kg_m2"],
                 p["wheelset_mass_kg"], p["wheelset_roll_inertia_kg_m2"],
                 p["wheelset_mass_kg"], p["wheelset_roll_inertia_kg_m2"]])
    K = np.zeros((n, n))
    C = np.zeros((n, n))

    def frame_point(x_rel: float, y: float) -> np.ndarray:
        d = np.zeros(n)
        d[0], d[1], d[2] = 1.0, x_rel, y
        return d

    def wheelset_point(k: int, y: float) -> np.ndarray:
        d = np.zeros(n)
        d[3 + 2 * k], d[4 + 2 * k] = 1.0, y
        return d

    for k, x_rel in enumerate((half_wb, -half_wb)):
        for side in (1.0, -1.0):
            y = side * p["primary_half_spacing_m"]
            d = frame_point(x_rel, y) - wheelset_point(k, y)
            _add_element(K, d, p["primary_stiffness_N_per_m"])
            _add_element(C, d, p["primary_damping_N_s_per_m"])
    for side in (1.0, -1.0):
        d = frame_point(0.0, side * p["secondary_half_spacing_m"])
        _add_element(K, d, p["secondary_stiffness_N_per_m"])
        _add_element(C, d, p["secondary_damping_N_s_per_m"])
    W = np.zeros((BOGIE_WHEELS, n))
    for i in range(BOGIE_WHEELS):
        side = 1.0 if i % 2 == 0 else -1.0
        W[i] = wheelset_point(i // 2, side * p["contact_half_gauge_m"])
    return LinearMechanicalSystem(M, C, K, W)


def car_body_load_per_side(p: dict[str, float]) -> float:
    """Static force (N) each secondary suspension carries so that every wheel carries its static load."""
    bogie_weight = GRAVITY_M_PER_S2 * (p["frame_mass_kg"] + 2 * p["wheelset_mass_kg"])
    load = 0.5 * (BOGIE_WHEELS * p["static_wheel_load_N"] - bogie_weight)
    if load <= 0:
        raise ValueError("static_wheel_load_N is smaller than the bogie's own weight per wheel: the car body would pull the bogie up")
    return load


class RigidBogie:
    """Rigid bogie model; ``state['x']`` = [q, q'] (14 values). Inputs: wheel normal forces F (N)."""

    def __init__(self, params: dict[str, float]):
        require_valid(params, rigid_bogie_parameter_specs(), "rigid_bogie")
        self.p = params
        car_body_load_per_side(params)  # validates the load balance
        self.system = rigid_bogie_system(params)
        A, B = self.system.first_order()
        # contact forces push the wheels up (negative z): generalised force -W^T (F - F_static)
        self.A, self.B = A, -B
        self.integrator = FirstOrderHoldIntegrator(self.A, self.B)
        self.F_static = np.full(BOGIE_WHEELS, params["static_wheel_load_N"])
        self.wheel_offsets = np.array([0.0, 0.0, -params["wheelbase_m"], -params["wheelbase_m"]])
        self.state = {"x": np.zeros(2 * self.system.M.shape[0])}

    def wheel_positions(self, t: float) -> np.ndarray:
        """Position of each wheel along the track (m) at time t (s)."""
        return self.p["leading_wheelset_x0_m"] + self.wheel_offsets + self.p["speed_m_per_s"] * t

    def outputs(self, t: float, x: np.ndarray) -> dict[str, np.ndarray]:
        """Wheel contact point height z (m, down), velocity vz (m/s), position x (m), static load (N)."""
        n = self.system.M.shape[0]
        W = self.system.W
        return {"z": W @ x[:n], "vz": W @ x[n:], "x": self.wheel_positions(t), "Fz_static": self.F_static}

    def derivative(self, t: float, x: np.ndarray, F: np.ndarray) -> np.ndarray:
        """dx/dt for contact forces F (N)."""
        return self.A @ x + self.B @ (F - self.F_static)

    def advance(self, t: float, h: float, F0: np.ndarray, F1: np.ndarray) -> np.ndarray:
        """Advance state from t to t + h with forces F0 at t and F1 at t + h, linear in between."""
        self.state["x"] = self.integrator.step(self.state["x"], F0 - self.F_static, F1 - self.F_static, h)
        return self.state["x"]

    def energy(self, x: np.ndarray) -> float:
        """Kinetic plus elastic energy (J) of the motion about static equilibrium."""
        n = self.system.M.shape[0]
        q, v = x[:n], x[n:]
        return 0.5 * v @ self.system.M @ v + 0.5 * q @ self.system.K @ q
