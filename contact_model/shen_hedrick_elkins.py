"""Shen-Hedrick-Elkins (1983) saturation of Kalker's linear creep forces.

Reference: Z.Y. Shen, J.K. Hedrick, J.A. Elkins, "A comparison of alternative creep force models
for rail vehicle dynamic analysis", Proc. 8th IAVSD Symposium, Cambridge MA, 1983, 591-605.

The linear forces (Fx, Fy, and Mz when C33 is given; :mod:`contact_model.creep_linear`) are scaled
by one factor eps = F'/F_R, where F_R = |(Fx, Fy)| is the resultant linear force and, with
u = F_R / (mu N), the Johnson-Vermeulen cubic

    F' = mu N (u - u^2/3 + u^3/27)   for u <= 3,
    F' = mu N                        for u >  3.

F' is continuous with a continuous slope (1 - u/3)^2 that vanishes at u = 3, tends to F_R as
u -> 0 and equals mu N from u = 3 on. The adhesion share reported is the Johnson-Vermeulen stick
ellipse estimate (1 - u/3)^2 for u <= 3 (its semi-axes shrink by 1 - u/3), 0 beyond; it is an
estimate from the theory behind the cubic, not a computed stick region. Frame and signs:
:mod:`contact_model.creep_result`.
"""
from __future__ import annotations

import math
from typing import Optional

from contact_model.creep_linear import linear_forces
from contact_model.creep_result import CreepResult, check_inputs
from contact_model.kalker_coefficients import creep_coefficients


def she_saturation(u: float) -> float:
    """Normalised saturated force F'/(mu N) for normalised linear force u = F_R/(mu N) >= 0."""
    if u >= 3.0:
        return 1.0
    return u * (1.0 - u / 3.0 + u * u / 27.0)


def shen_hedrick_elkins(a: float, b: float, N: float, xi: float, eta: float, phi: float,
                        G: float, nu: float, mu: float, *, c33: Optional[float] = None,
                        coefficients: Optional[tuple[float, float, float]] = None) -> CreepResult:
    """Saturated creep forces by Shen-Hedrick-Elkins.

    Contract: as :func:`contact_model.creep_linear.kalker_linear` plus N >= 0 normal force (N) and
    mu >= 0 (math.inf: no saturation, the linear theory). Returns a :class:`CreepResult`; Mz is
    the scaled linear spin moment when ``c33`` is given, else None. N = 0 or mu = 0 gives zero
    forces.
    """
    check_inputs("shen_hedrick_elkins", a, b, N, xi, eta, phi, G, mu)
    if coefficients is None:
        coefficients = creep_coefficients(a, b, nu)
    fx, fy, mz = linear_forces(a, b, xi, eta, phi, G, coefficients, c33)
    f_r = math.hypot(fx, fy)
    bound = mu * N
    if f_r == 0.0:
        eps, u = 1.0, 0.0
    elif bound == 0.0:
        eps, u = 0.0, math.inf
    elif math.isinf(bound):
        eps, u = 1.0, 0.0
    else:
        u = f_r / bound
        eps = she_saturation(u) / u
    adhesion = (1.0 - u / 3.0) ** 2 if u < 3.0 else 0.0
    return CreepResult(Fx=eps * fx, Fy=eps * fy, Mz=None if mz is None else eps * mz,
                       adhesion=adhesion, xi=xi, eta=eta, phi=phi, law="shen_hedrick_elkins")
