"""Rail on a continuous Winkler foundation (track model ``winkler``): the analytical check.

Each rail (right: the odd wheels 1, 3, ...; left: the even ones; same parameters) is an Euler-Bernoulli beam
(UIC60: EI 6.38e6 N m^2, m' 60.2 kg/m; reference sheet section 2) on a continuous viscoelastic
foundation k, c (no sleepers): EI w'''' + m' w'' + c w' + k w = sum F_j delta(x - x_j). Defaults:
k = 1.608e8 N/m^2 from K = 2k/beta = 2.03e8 N/m with beta = (k/4EI)^(1/4) (Hetenyi 1946; reference
sheet section 3), c = 1e5 N s/m^2 (the 60 kN s/m ballast dashpot of a 0.6 m rail seat, spread along
the rail), rail loss factor 0.02 (stiffness-proportional, matched at 1 kHz).

Same engine as discrete_beam (fmus.track.modal_beam_model): a long FE beam (cubic Hermite
elements, consistent foundation matrix), modes up to the cut-off, residual flexibility and the
element-internal compliance under the wheels, exact first-order-hold step integration. The moving
load steady state is reached by the dynamics themselves (static start, then the loads move); with
the defaults it is within 0.5 % of the closed-form steady state (Fryba) after a few metres. Closed
forms used by the tests are in this module: ``hetenyi_deflection`` and ``fryba_steady_deflection``.

Track ends as in discrete_beam: 36 m of rail from -9 m (7 m beyond the wheels over 20 m of travel; the
foundation dashpots absorb the radiated waves, a graded end sponge is available but off by default). A
wheel off the rail at ``initialize`` is refused with the track_start_x_m and track_length_m that would hold it.
"""
from __future__ import annotations

import math

import numpy as np

from fmus.parameters import ParameterSpec, defaults, non_negative, positive, real, require_valid
from fmus.track.modal_beam_model import (
    BeamMesh, BeamSection, ModalBeamTrack, modal_numerics_parameter_specs, rail_parameter_specs, sponge_profile,
)
from fmus.track.wheels import DEFAULT_WHEELS

__all__ = ["WinklerTrack", "fryba_steady_deflection", "hetenyi_deflection", "infinite_beam_receptance",
           "winkler_k_for_stiffness", "winkler_parameter_specs", "winkler_parameters"]


def winkler_k_for_stiffness(K: float, EI: float) -> float:
    """Foundation modulus k (N/m^2) giving the static point stiffness K = 2k/beta (N/m)."""
    return (K / 2) ** (4 / 3) / (4 * EI) ** (1 / 3)


def winkler_parameter_specs() -> dict[str, ParameterSpec]:
    """The winkler track's parameters with their defaults; sources in the module docstring."""
    rail = rail_parameter_specs()
    k = winkler_k_for_stiffness(2.03e8, rail["rail_EI_N_m2"].default)
    return rail | {
        "foundation_stiffness_N_per_m2": positive(k, "N/m2", "Winkler foundation modulus under one rail"),
        "foundation_damping_N_s_per_m2": non_negative(
            1e5, "N.s/m2", "viscous damping of the foundation per metre of rail"),
        "track_start_x_m": real(-9.0, "m", "start of the modelled rail"),
        "track_length_m": positive(36.0, "m", "length of the modelled rail"),
        "element_length_m": positive(0.15, "m", "target finite-element length (the rail is split into equal elements)"),
    } | modal_numerics_parameter_specs()


def winkler_parameters() -> dict[str, float | bool]:
    """Default winkler track (units in the keys)."""
    return defaults(winkler_parameter_specs())


def hetenyi_deflection(x, F: float, k: float, EI: float) -> np.ndarray:
    """Static deflection (m) of an infinite beam on a Winkler foundation at distance x from a point load F.

    w(x) = (F beta / 2k) exp(-beta|x|) (cos beta|x| + sin beta|x|), beta = (k/4EI)^(1/4) (Hetenyi 1946)."""
    beta = (k / (4 * EI)) ** 0.25
    bx = beta * np.abs(np.asarray(x, float))
    return F * beta / (2 * k) * np.exp(-bx) * (np.cos(bx) + np.sin(bx))


def fryba_steady_deflection(F: float, v: float, k: float, c: float, EI: float, m: float) -> float:
    """Steady-state deflection (m) under a constant load F moving at speed v along an infinite damped beam
    on a Winkler foundation (Fryba 1972, ch. 6), at the load point.

    In the moving frame s = x - vt: EI w'''' + m v^2 w'' - c v w' + k w = F delta(s), so
    w(0) = (F/2pi) int dkappa / P(kappa), P = EI kappa^4 - m v^2 kappa^2 - i c v kappa + k; closed by
    residues over the roots of P in the upper half plane: w(0) = i F sum 1/P'(kappa_j).
    """
    roots = np.roots([EI, 0.0, -m * v * v, -1j * c * v, k])
    upper = roots[roots.imag > 0]
    dP = 4 * EI * upper**3 - 2 * m * v * v * upper - 1j * c * v
    return float((1j * F * np.sum(1 / dP)).real)


def infinite_beam_receptance(freqs, EI: float, m: float, k: float, c: float, eta: float = 0.0,
                             f_ref: float = 1000.0) -> np.ndarray:
    """Point receptance (m/N) of an infinite Euler-Bernoulli beam on a viscoelastic Winkler foundation.

    EI* w^(4) + s w = delta(x), EI* = EI (1 + i w eta / w_ref) (the rail loss of the FE model),
    s = k + i w c - w^2 m. For x > 0, w = A1 exp(-l1 x) + A2 exp(-l2 x) with l1, l2 the roots of
    EI* l^4 + s = 0 with positive real part; symmetry w'(0) = 0 and the shear jump
    -2 EI* (l1^3 A1 + l2^3 A2) = 1 give w(0) = A1 + A2 (statically 1/(8 EI beta^3) = beta/2k)."""
    out = []
    for f in np.atleast_1d(np.asarray(freqs, float)):
        w = 2 * math.pi * f
        EIc = EI * (1 + 1j * w * eta / (2 * math.pi * f_ref))
        s = k + 1j * w * c - w * w * m
        lam = np.roots([EIc, 0, 0, 0, s])
        l1, l2 = lam[lam.real > 0]
        M = np.array([[l1, l2], [-2 * EIc * l1**3, -2 * EIc * l2**3]])
        A = np.linalg.solve(M, np.array([0.0, 1.0]))
        out.append(A.sum())
    return np.array(out)


class WinklerTrack(ModalBeamTrack):
    """Two Euler-Bernoulli rails on a continuous Winkler foundation, reduced to their modes below the cut-off,
    loaded by ``n_wheels`` wheels (odd: right rail, even: left)."""

    model_name = "winkler"

    def __init__(self, params: dict[str, float], n_wheels: int = DEFAULT_WHEELS):
        p = {**winkler_parameters(), **params}
        require_valid(p, winkler_parameter_specs(), "winkler")
        if p["element_length_m"] > 0.5 * p["track_length_m"]:
            raise ValueError(f"winkler parameter element_length_m ({p['element_length_m']!r} m) must be at most half "
                             f"the track_length_m ({p['track_length_m']!r} m): the rail needs at least two elements")
        self.p = p
        n_el = int(round(float(p["track_length_m"]) / float(p["element_length_m"])))
        le = float(p["track_length_m"]) / n_el
        self.section = BeamSection(float(p["rail_EI_N_m2"]), math.inf, float(p["rail_mass_per_m_kg"]), 0.0)
        mesh = BeamMesh(float(p["track_start_x_m"]), le, n_el, self.section)
        Kb, M = mesh.assemble_beam()
        k, c = float(p["foundation_stiffness_N_per_m2"]), float(p["foundation_damping_N_s_per_m2"])
        K = Kb + mesh.assemble_distributed(np.full(n_el, k))
        C = mesh.assemble_distributed(np.full(n_el, c) + sponge_profile(
            mesh, float(p["end_damping_length_m"]), float(p["end_damping_N_s_per_m2"])))
        eta, f_ref = float(p["rail_loss_factor"]), float(p["rail_loss_reference_frequency_Hz"])
        if eta > 0:
            C += eta / (2 * math.pi * f_ref) * Kb
        super().__init__(mesh, K, M, C, float(p["cutoff_frequency_Hz"]), static_correction=p["static_correction"],
                         n_wheels=n_wheels)

    def check_domain(self, x: np.ndarray) -> None:
        """ValueError naming track_start_x_m and track_length_m, with the values needed, unless the rail holds
        every wheel (and the values keeping the 7 m beyond the outermost wheels that the defaults keep)."""
        x = np.asarray(x, float)
        lo, hi = self.mesh.x_start, self.mesh.x_end
        tol = 1e-9 * self.mesh.le
        outside = (x < lo - tol) | (x > hi + tol)
        if outside.any():
            start, end = min(lo, x.min()), max(hi, x.max())
            wheels = ", ".join(f"{i + 1} at {x[i]:g} m" for i in np.flatnonzero(outside))
            raise ValueError(f"winkler: wheel(s) {wheels} outside the modelled rail [{lo:g}, {hi:g}] m: holding every "
                             f"wheel needs track_start_x_m <= {start:g} and track_length_m >= {end - start:g} "
                             f"(track_start_x_m = {x.min() - 7:g} and track_length_m = {x.max() - x.min() + 14:g} leave "
                             "7 m of rail beyond the outermost wheels, as the defaults do at the ends of their 20 m of "
                             "travel; add the distance to travel)")

    @property
    def k(self) -> float:
        return float(self.p["foundation_stiffness_N_per_m2"])

    @property
    def beta(self) -> float:
        return (self.k / (4 * self.section.EI)) ** 0.25

    def centre_x(self) -> float:
        """Middle of the modelled rail (m), snapped to a node."""
        mid = 0.5 * (self.mesh.x_start + self.mesh.x_end)
        return float(self.mesh.x_nodes[np.argmin(np.abs(self.mesh.x_nodes - mid))])

    def static_stiffness(self, x: float) -> float:
        """Static stiffness under one wheel on one rail at x (N/m), full FE."""
        return 1.0 / self.flexibility(x)
