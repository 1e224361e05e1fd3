"""Kalker's linear theory of rolling contact (full adhesion, vanishing creepage).

    Fx = -G c^2 C11 xi
    Fy = -G c^2 C22 eta - G c^3 C23 phi
    Mz =  G c^3 C23 eta - G c^4 C33 phi          (only when C33 is supplied)

with c = sqrt(a b) and C11, C22, C23 from Kalker 1990 Table E.3
(:func:`contact_model.kalker_coefficients.creep_coefficients`). Signs and frame: see
:mod:`contact_model.creep_result` (forces on the wheel, opposing the wheel-minus-rail creepage).

Spin moment: the project's reference sheet tabulates no C33, so by default this law returns
``Mz = None`` rather than a spin moment with the C33 term silently missing. A caller who has C33
from a documented source (e.g. the full Kalker 1990 Table E.3) passes it as ``c33`` and gets Mz.
The theory holds only while |F| stays well below mu N; it ignores N and mu (they are accepted for
the common :class:`~contact_model.creep_result.CreepLaw` signature).
"""
from __future__ import annotations

import math
from typing import Optional

from contact_model.creep_result import CreepResult, check_inputs
from contact_model.kalker_coefficients import creep_coefficients


def linear_forces(a: float, b: float, xi: float, eta: float, phi: float, G: float,
                  coefficients: tuple[float, float, float],
                  c33: Optional[float] = None) -> tuple[float, float, Optional[float]]:
    """Kalker's linear forces (Fx, Fy, Mz) for given coefficients; no validation (hot path).

    a, b in m, creepages xi, eta (-) and phi (1/m), G in Pa, coefficients (C11, C22, C23).
    Returns Fx, Fy in N and Mz in N m (None when c33 is None).
    """
    c11, c22, c23 = coefficients
    c2 = a * b
    c = math.sqrt(c2)
    gc2 = G * c2
    fx = -gc2 * c11 * xi
    fy = -gc2 * (c22 * eta + c * c23 * phi)
    mz = None if c33 is None else gc2 * c * (c23 * eta - c * c33 * phi)
    return fx, fy, mz


def kalker_linear(a: float, b: float, N: float, xi: float, eta: float, phi: float,
                  G: float, nu: float, mu: float = math.inf, *,
                  c33: Optional[float] = None,
                  coefficients: Optional[tuple[float, float, float]] = None) -> CreepResult:
    """Kalker's linear creep law on an elliptic patch.

    Contract: a (along rolling), b (lateral) semi-axes in m with 0.1 <= a/b <= 10; G shear modulus
    in Pa; 0 <= nu <= 0.5; creepages xi, eta (-), spin phi (1/m). N (N) and mu (-) are validated
    but do not enter the linear theory. ``coefficients`` = (C11, C22, C23) skips the table
    look-up (then nu is not used); ``c33`` enables the spin moment.
    Returns a :class:`CreepResult` with adhesion = 1.0 (the theory assumes full stick).
    """
    check_inputs("kalker_linear", a, b, N, xi, eta, phi, G, mu)
    if coefficients is None:
        coefficients = creep_coefficients(a, b, nu)
    fx, fy, mz = linear_forces(a, b, xi, eta, phi, G, coefficients, c33)
    return CreepResult(Fx=fx, Fy=fy, Mz=mz, adhesion=1.0, xi=xi, eta=eta, phi=phi, law="kalker_linear")
