"""Lumped track under each wheel with support stiffness varying periodically over the sleepers.

Per wheel i: an effective rail mass on an effective pad spring/damper, a sleeper mass on an
effective ballast spring/damper (two degrees of freedom, z positive downward, from the unloaded
track). The pad and ballast stiffnesses are scaled by s(x) = 1 - alpha (1 - cos(2 pi (x - x_s)/l_s))/2
at the wheel's position x: s = 1 over a sleeper (x = x_s + n l_s) and 1 - alpha at mid-span, the
parametric excitation of sleeper passing at frequency v/l_s.

Calibration (defaults): per-rail-seat set T1 of the reference sheet (pad 300 MN/m, ballast
159 MN/m, half-sleeper 150 kg, pad 50 kN s/m, ballast 60 kN s/m) scaled by the effective number of
seats n_eff = K_static / k_seat so that the static stiffness over a sleeper is 2.03e8 N/m (source
paper). Effective rail mass 1.5 m'/beta, the low-frequency mass of an infinite Winkler beam
(dynamic stiffness 2k/beta (1 - w^2 m'/k)^(3/4)). alpha = 0.0846 from the static stiffness of the
discrete_beam track with the same per-seat set (Timoshenko UIC60 rail, kGA 2.5e8 N, seats 104 MN/m
every 0.6 m; fmus/track/discrete_beam_model.py): 1.857e8 N/m at mid-span, 8.46 % below the
2.029e8 N/m over a sleeper (an Euler-Bernoulli rail gives only 2.5 %: the rail's shear deflection
over the span makes most of the difference).
"""
from __future__ import annotations

import math

import numpy as np

from fmus.parameters import ParameterSpec, defaults, non_negative, positive, real, require_valid
from fmus.track.wheels import DEFAULT_WHEELS, require_wheel_arrays, wheel_count


def lumped_periodic_parameter_specs() -> dict[str, ParameterSpec]:
    """The lumped track's parameters with their defaults; derivation in the module docstring."""
    seat_pad, seat_ballast = 300e6, 159e6  # reference sheet section 3, set T1
    seat_series = seat_pad * seat_ballast / (seat_pad + seat_ballast)
    static = 2.03e8  # source paper: average vertical static stiffness
    n_eff = static / seat_series
    rail_mass_per_m, EI = 60.2, 6.38e6  # UIC60, reference sheet section 2
    winkler_k = (static / 2) ** (4 / 3) / (4 * EI) ** (1 / 3)  # from K = 2k/beta, beta = (k/4EI)^(1/4)
    beta = (winkler_k / (4 * EI)) ** 0.25
    return {
        "rail_mass_kg": positive(1.5 * rail_mass_per_m / beta, "kg", "effective rail mass moving with each wheel"),
        "sleeper_mass_kg": positive(150.0 * n_eff, "kg", "effective sleeper mass under each wheel"),
        "pad_stiffness_N_per_m": positive(
            seat_pad * n_eff, "N/m", "effective rail pad stiffness under each wheel, over a sleeper"),
        "pad_damping_N_s_per_m": non_negative(
            50e3 * n_eff, "N.s/m", "effective rail pad viscous damping under each wheel"),
        "ballast_stiffness_N_per_m": positive(
            seat_ballast * n_eff, "N/m", "effective ballast stiffness under each wheel, over a sleeper"),
        "ballast_damping_N_s_per_m": non_negative(
            60e3 * n_eff, "N.s/m", "effective ballast viscous damping under each wheel"),
        "stiffness_variation": ParameterSpec(
            0.0846, "", "relative drop alpha of the pad and ballast stiffness from over a sleeper to mid-span",
            low=0.0, high=1.0, high_open=True),
        "sleeper_spacing_m": positive(0.6, "m", "distance between sleepers"),
        "first_sleeper_x_m": real(
            0.0, "m", "position of a sleeper along the track (the others every sleeper_spacing_m)"),
        "max_internal_step_s": positive(1e-4, "s", "largest internal integration step (trapezoidal rule)"),
    }


def lumped_periodic_parameters() -> dict[str, float]:
    """Default lumped track (units in the keys)."""
    return defaults(lumped_periodic_parameter_specs())


class LumpedPeriodicTrack:
    """Independent rail-pad-sleeper-ballast oscillators, one under each of ``n_wheels`` wheels.

    ``state['x']`` is flat (4 n_wheels,): per wheel [z_rail, z_sleeper, v_rail, v_sleeper] (m, m/s).
    Inputs per wheel: position x (m) and load F (N, compression positive, pushing the rail down).
    Integration: trapezoidal rule (A-stable, second order) with the position-dependent matrices
    evaluated at both ends of each internal step.
    """

    def __init__(self, params: dict[str, float], n_wheels: int = DEFAULT_WHEELS):
        require_valid(params, lumped_periodic_parameter_specs(), "lumped_periodic")
        self.p = params
        self.n_wheels = wheel_count(n_wheels, "lumped_periodic")
        self.state = {"x": np.zeros(self.n_wheels * 4)}

    def support_factor(self, x: np.ndarray) -> np.ndarray:
        """s(x): 1 over a sleeper, 1 - alpha at mid-span."""
        p = self.p
        phase = 2 * math.pi * (np.asarray(x) - p["first_sleeper_x_m"]) / p["sleeper_spacing_m"]
        return 1 - p["stiffness_variation"] * 0.5 * (1 - np.cos(phase))

    def static_stiffness(self, x: np.ndarray) -> np.ndarray:
        """Static stiffness under a wheel at x (N/m)."""
        s = self.support_factor(x)
        kp, kb = self.p["pad_stiffness_N_per_m"] * s, self.p["ballast_stiffness_N_per_m"] * s
        return kp * kb / (kp + kb)

    def _matrices(self, x: np.ndarray) -> np.ndarray:
        """State matrices A (wheels x 4 x 4) at wheel positions x; input enters as F/m_rail."""
        p = self.p
        s = self.support_factor(x)
        kp, kb = p["pad_stiffness_N_per_m"] * s, p["ballast_stiffness_N_per_m"] * s
        cp, cb = p["pad_damping_N_s_per_m"], p["ballast_damping_N_s_per_m"]
        mr, ms = p["rail_mass_kg"], p["sleeper_mass_kg"]
        A = np.zeros((len(s), 4, 4))
        A[:, 0, 2] = A[:, 1, 3] = 1.0
        A[:, 2, 0], A[:, 2, 1], A[:, 2, 2], A[:, 2, 3] = -kp / mr, kp / mr, -cp / mr, cp / mr
        A[:, 3, 0], A[:, 3, 1] = kp / ms, -(kp + kb) / ms
        A[:, 3, 2], A[:, 3, 3] = cp / ms, -(cp + cb) / ms
        return A

    def initialize(self, x: np.ndarray, F: np.ndarray) -> None:
        """Static equilibrium under loads F (N) at positions x (m), one per wheel."""
        require_wheel_arrays("lumped_periodic", self.n_wheels, x=np.asarray(x), F=np.asarray(F))
        s = self.support_factor(x)
        kp, kb = self.p["pad_stiffness_N_per_m"] * s, self.p["ballast_stiffness_N_per_m"] * s
        st = np.zeros((self.n_wheels, 4))
        st[:, 1] = F / kb
        st[:, 0] = F / kb + F / kp
        self.state["x"] = st.ravel()

    def rail(self, y: np.ndarray, x: np.ndarray, F: np.ndarray | None = None,
             v: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Rail displacement (m) and velocity (m/s) under each wheel (the rail masses) for state y.

        The rail masses carry the whole deflection: no direct part from the loads F, no convective rate.
        """
        st = y.reshape(self.n_wheels, 4)
        return st[:, 0].copy(), st[:, 2].copy()

    def derivative(self, t: float, y: np.ndarray, x: np.ndarray, F: np.ndarray) -> np.ndarray:
        """d(state)/dt for wheel positions x (m) and loads F (N)."""
        d = np.einsum("wij,wj->wi", self._matrices(x), y.reshape(self.n_wheels, 4))
        d[:, 2] += F / self.p["rail_mass_kg"]
        return d.ravel()

    def advance(self, t: float, h: float, x0: np.ndarray, x1: np.ndarray, F0: np.ndarray, F1: np.ndarray) -> None:
        """Advance by h (s) with positions and loads linear from (x0, F0) to (x1, F1).

        Each internal step of length dt is the trapezoidal rule on ``derivative`` with the support at both
        ends. Substituting z_end = z + dt/2 (v + v_end) leaves a symmetric 2 x 2 system per wheel for the end
        velocities (rail, sleeper), solved in closed form. The wheels are independent and few, so this runs on
        Python floats: numpy's per-call overhead on arrays of four made it five times slower (the cost grows
        linearly with the wheels).
        """
        p = self.p
        n = max(1, math.ceil(h / p["max_internal_step_s"] - 1e-9))
        q = 0.5 * h / n
        mr, ms = p["rail_mass_kg"], p["sleeper_mass_kg"]
        cp, cb = p["pad_damping_N_s_per_m"], p["ballast_damping_N_s_per_m"]
        k_pad, k_ballast = p["pad_stiffness_N_per_m"], p["ballast_stiffness_N_per_m"]
        alpha, first, spacing = p["stiffness_variation"], p["first_sleeper_x_m"], p["sleeper_spacing_m"]
        state = self.state["x"].tolist()
        for i, (xa, xb, Fa, Fb) in enumerate(zip(x0.tolist(), x1.tolist(), F0.tolist(), F1.tolist())):
            zr, zs, vr, vs = state[4 * i:4 * i + 4]
            s_start = 1 - alpha * 0.5 * (1 - math.cos(2 * math.pi * (xa - first) / spacing))
            for j in range(n):
                s_end = 1 - alpha * 0.5 * (1 - math.cos(2 * math.pi * (xa + (j + 1) / n * (xb - xa) - first) / spacing))
                F_start, F_end = Fa + j / n * (Fb - Fa), Fa + (j + 1) / n * (Fb - Fa)
                kp_end, kb_end = k_pad * s_end, k_ballast * s_end
                pad = k_pad * s_start * (zr - zs) + cp * (vr - vs)  # pad force at the start, pushing the rail up
                zr_part, zs_part = zr + q * vr, zs + q * vs  # end positions without the end velocities' share
                pad_end = kp_end * (zr_part - zs_part)
                rail_rhs = mr * vr + q * (F_start - pad) + q * (F_end - pad_end)
                sleeper_rhs = ms * vs + q * (pad - k_ballast * s_start * zs - cb * vs) + q * (pad_end - kb_end * zs_part)
                e = q * (cp + q * kp_end)  # [[mr + e, -e], [-e, ms + e + f]] (vr_end, vs_end) = (rail_rhs, sleeper_rhs)
                f = q * (cb + q * kb_end)
                s11, s22 = mr + e, ms + e + f
                det = s11 * s22 - e * e
                vr_end = (s22 * rail_rhs + e * sleeper_rhs) / det
                vs_end = (s11 * sleeper_rhs + e * rail_rhs) / det
                zr, zs = zr + q * (vr + vr_end), zs + q * (vs + vs_end)
                vr, vs, s_start = vr_end, vs_end, s_end
            state[4 * i:4 * i + 4] = zr, zs, vr, vs
        self.state["x"] = np.array(state)
