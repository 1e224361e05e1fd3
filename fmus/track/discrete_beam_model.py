"""Discretely supported Timoshenko rail (track model ``discrete_beam``), by modal superposition.

Each rail (right: the odd wheels 1, 3, ...; left: the even ones; same parameters, independent) is a UIC60
Timoshenko beam (reference sheet section 2: EI 6.38e6 N m^2, kGA 2.5e8 N, m' 60.2 kg/m,
rho I 0.2385 kg m) meshed with exact static Timoshenko elements, 8 per bay (the FE pinned-pinned
frequency converges at second order: 1.0 % high with 4, 0.25 % with 8), on rail seats every l_s = 0.6 m:
pad spring/dashpot to a half-sleeper mass (150 kg), ballast spring/dashpot to ground (reference
sheet section 3, set T1: pad 300 MN/m, 50 kN s/m; ballast 159 MN/m, 60 kN s/m; 104 MN/m per seat
in series). Rail loss factor 0.02 (section 2) as stiffness-proportional damping matched at
1 kHz. Static stiffness over a sleeper with these defaults: 2.03e8 N/m (tests/fmus/track).

Modal superposition (fmus.track.modal_beam_model): the FE model of one rail with its sleepers as
DOFs gives the undamped modes up to ``cutoff_hz`` (3 kHz), with the truncated modes' residual
flexibility and the element-internal compliance added quasi-statically under the wheels, so the
static stiffness under a wheel is exact and mesh-independent. Each step is integrated exactly for
the generalised forces linear across it (any macro step 1e-5 to 2e-4 s is stable).

Track ends. The rail is finite: ``n_bays`` bays from ``track_start_x_m`` (snapped to the sleeper
grid x = first_sleeper_x_m + n l_s), free ends over the end sleepers. Defaults: 60 bays from -9 m to
27 m: the vehicle of the default scenario (wheels at 0 and -1.8 m) keeps at least 7 m (11 bays) of
rail beyond its outermost wheel for 20 m of travel (longer runs: ``discrete_beam_window``, the same
rail over a window that moves with the vehicle). A wheel off the rail at ``initialize`` is refused with the
track_start_x_m and n_bays that would hold it (``rail_extent_problem``); longer vehicles (an 8-wheel wagon
spreads its wheels over 16 m) need a longer rail than the default. Chosen over absorbing ends, which measured unnecessary: the pad and ballast dashpots absorb the waves radiated by the wheels within a
few metres. Measured: the point receptance at the outermost wheel positions of 20 m of travel
(x = -1.8 m and 20 m) is within 0.3 % of a 100-bay rail's up to 900 Hz (5 % at the lightly damped
pinned-pinned band edge); the rail displacement under each wheel over 20 m of travel with force
pulses of 20 kN differs from that on the 100-bay rail by < 0.05 um (0.1 % of its dynamic range).
A graded viscous sponge (``end_damping_*``, rail damping rising quadratically over the last metres)
is available but off by default: it changed neither measure.
"""
from __future__ import annotations

import math

import numpy as np

from fmus.parameters import ParameterSpec, count, defaults, flag, non_negative, positive, real, require_valid
from fmus.track.modal_beam_model import (
    BeamMesh, BeamSection, ModalBeamTrack, modal_numerics_parameter_specs, rail_parameter_specs, sponge_profile,
)
from fmus.track.uniform_support import uniform_support_matrices
from fmus.track.wheels import DEFAULT_WHEELS

__all__ = ["END_MARGIN_M", "DiscreteBeamTrack", "discrete_beam_parameter_specs", "discrete_beam_parameters",
           "pinned_pinned_frequency", "rail_extent_problem"]

#: rail beyond the outermost wheels (m) that the default rail keeps at the ends of its 20 m of travel: advised
#: for fixed rails, required at every moment of the moving window (discrete_beam_window_model)
END_MARGIN_M = 7.0


def discrete_beam_parameter_specs() -> dict[str, ParameterSpec]:
    """The discrete_beam track's parameters with their defaults; sources in the module docstring."""
    return rail_parameter_specs() | {
        "rail_kGA_N": positive(2.5e8, "N", "shear stiffness kGA of one rail (Timoshenko)"),
        "rail_rotary_inertia_kg_m": non_negative(
            0.2385, "kg.m", "rotary inertia rho I of the rail cross-section per metre"),
        "pad_stiffness_N_per_m": positive(300e6, "N/m", "stiffness of one rail pad (one rail seat)"),
        "pad_damping_N_s_per_m": non_negative(50e3, "N.s/m", "viscous damping of one rail pad"),
        "sleeper_mass_kg": positive(150.0, "kg", "mass of a half sleeper (one rail seat)"),
        "ballast_stiffness_N_per_m": positive(159e6, "N/m", "ballast stiffness under one rail seat"),
        "ballast_damping_N_s_per_m": non_negative(60e3, "N.s/m", "ballast viscous damping under one rail seat"),
        "sleeper_spacing_m": positive(0.6, "m", "distance between sleepers"),
        "first_sleeper_x_m": real(
            0.0, "m", "position of a sleeper along the track (the others every sleeper_spacing_m)"),
        "track_start_x_m": real(-9.0, "m", "start of the modelled rail (snapped to the sleeper grid)"),
        "n_bays": count(60, "number of sleeper bays of the modelled rail"),
        "elements_per_bay": count(8, "finite elements per sleeper bay"),
        "sleeper_passing": flag(True, "discrete rail seats; false: the same support smeared uniformly along the rail "
                                      "(fmus/track/uniform_support.py)"),
    } | modal_numerics_parameter_specs()


def discrete_beam_parameters() -> dict[str, float | int | bool]:
    """Default discrete_beam track (units in the keys)."""
    return defaults(discrete_beam_parameter_specs())


def pinned_pinned_frequency(EI: float, kGA: float, rhoA: float, rhoI: float, span: float) -> float:
    """First bending frequency (Hz) of a simply supported Timoshenko beam of length ``span`` (closed form).

    Wavenumber k = pi/span in EI k^4 - rhoA w^2 - (rhoI + EI rhoA/kGA) k^2 w^2 + rhoI rhoA/kGA w^4 = 0,
    the lower root in w^2.
    """
    k = math.pi / span
    a = rhoI * rhoA / kGA
    b = -(rhoA + (rhoI + EI * rhoA / kGA) * k * k)
    c = EI * k**4
    w2 = 2 * c / (-b + math.sqrt(b * b - 4 * a * c))  # the lower root, in the form stable as a -> 0
    return math.sqrt(w2) / (2 * math.pi)


def rail_extent_problem(x: np.ndarray, x_start: float, n_bays: int, spacing: float, first_sleeper: float) -> str | None:
    """Why a fixed rail of ``n_bays`` bays from the sleeper at ``x_start`` does not hold every wheel position x (m),
    with the track_start_x_m and n_bays that would (and those keeping END_MARGIN_M beyond the
    outermost wheels); None if it holds them."""
    x = np.asarray(x, float)
    end = x_start + n_bays * spacing
    tol = 1e-9 * spacing
    outside = (x < x_start - tol) | (x > end + tol)
    if not outside.any():
        return None

    def extent(lo: float, hi: float) -> tuple[float, int]:
        start = first_sleeper + math.floor((lo - first_sleeper) / spacing + 1e-9) * spacing
        return start, math.ceil((hi - start) / spacing - 1e-9)

    start, bays = extent(min(x_start, x.min()), max(end, x.max()))
    start7, bays7 = extent(x.min() - END_MARGIN_M, x.max() + END_MARGIN_M)
    wheels = ", ".join(f"{i + 1} at {x[i]:g} m" for i in np.flatnonzero(outside))
    return (f"wheel(s) {wheels} outside the modelled rail [{x_start:g}, {end:g}] m: holding every wheel needs "
            f"track_start_x_m <= {start:g} and n_bays >= {bays} (track_start_x_m = {start7:g} and n_bays = {bays7} "
            f"leave {END_MARGIN_M:g} m of rail beyond the outermost wheels, as the defaults do at the ends of "
            "their 20 m of travel; add the distance to travel)")


class DiscreteBeamTrack(ModalBeamTrack):
    """Two discretely supported Timoshenko rails reduced to their modes below the cut-off, loaded by
    ``n_wheels`` wheels (odd: right rail, even: left)."""

    model_name = "discrete_beam"

    def __init__(self, params: dict[str, float], n_wheels: int = DEFAULT_WHEELS):
        p = {**discrete_beam_parameters(), **params}
        require_valid(p, discrete_beam_parameter_specs(), "discrete_beam")
        self.p = p
        ls = float(p["sleeper_spacing_m"])
        n_bays, epb = p["n_bays"], p["elements_per_bay"]
        self.first_sleeper_index = int(round((p["track_start_x_m"] - p["first_sleeper_x_m"]) / ls))
        x_start = p["first_sleeper_x_m"] + self.first_sleeper_index * ls
        self.section = BeamSection(float(p["rail_EI_N_m2"]), float(p["rail_kGA_N"]), float(p["rail_mass_per_m_kg"]),
                                   float(p["rail_rotary_inertia_kg_m"]))
        mesh = BeamMesh(x_start, ls / epb, n_bays * epb, self.section)
        Kb, Mb = mesh.assemble_beam()
        n_sl = n_bays + 1
        nr = mesh.n_dof
        n = nr + (n_sl if p["sleeper_passing"] else mesh.n_nodes)
        K, M, C = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
        K[:nr, :nr], M[:nr, :nr] = Kb, Mb
        eta, f_ref = float(p["rail_loss_factor"]), float(p["rail_loss_reference_frequency_Hz"])
        if eta > 0:
            C[:nr, :nr] += eta / (2 * math.pi * f_ref) * Kb
        C[:nr, :nr] += mesh.assemble_distributed(
            sponge_profile(mesh, float(p["end_damping_length_m"]), float(p["end_damping_N_s_per_m2"])))
        kp, cp = float(p["pad_stiffness_N_per_m"]), float(p["pad_damping_N_s_per_m"])
        kb, cb = float(p["ballast_stiffness_N_per_m"]), float(p["ballast_damping_N_s_per_m"])
        ms = float(p["sleeper_mass_kg"])
        if not p["sleeper_passing"]:
            support = uniform_support_matrices(mesh, n, ls, kp, cp, ms, kb, cb)
            K, M, C = K + support[0], M + support[1], C + support[2]
        for s in range(n_sl if p["sleeper_passing"] else 0):
            r, q = 2 * s * epb, nr + s
            for A, val in ((K, kp), (C, cp)):
                A[r, r] += val
                A[q, q] += val
                A[r, q] -= val
                A[q, r] -= val
            K[q, q] += kb
            C[q, q] += cb
            M[q, q] += ms
        self.sleeper_x = x_start + ls * np.arange(n_sl)
        super().__init__(mesh, K, M, C, float(p["cutoff_frequency_Hz"]), static_correction=p["static_correction"],
                         n_wheels=n_wheels)

    def check_domain(self, x: np.ndarray) -> None:
        """ValueError naming track_start_x_m and n_bays, with the values needed, unless the rail holds every wheel."""
        problem = rail_extent_problem(x, self.mesh.x_start, int(self.p["n_bays"]), self.sleeper_spacing,
                                      float(self.p["first_sleeper_x_m"]))
        if problem:
            raise ValueError(f"{self.model_name}: {problem}")

    @property
    def sleeper_spacing(self) -> float:
        return float(self.p["sleeper_spacing_m"])

    def centre_sleeper_x(self) -> float:
        """x of the sleeper nearest the middle of the modelled rail (m)."""
        mid = 0.5 * (self.mesh.x_start + self.mesh.x_end)
        return float(self.sleeper_x[np.argmin(np.abs(self.sleeper_x - mid))])

    def static_stiffness(self, x: float) -> float:
        """Static stiffness under one wheel on one rail at x (N/m), exact FE (no modal truncation)."""
        return 1.0 / self.flexibility(x)

    def pinned_pinned_closed_form(self) -> float:
        """Pinned-pinned frequency (Hz): simply supported Timoshenko span of length l_s."""
        s = self.section
        return pinned_pinned_frequency(s.EI, s.kGA, s.rhoA, s.rhoI, self.sleeper_spacing)
