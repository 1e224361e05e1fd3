"""Result of a tangential wheel-rail contact evaluation, shared by every creep law, and its conventions.

Frame
-----
Right-handed contact frame (x, y, z) with its origin at the centre of the elliptic contact patch:
x along the rolling direction (the direction the contact point travels over the rail), z along the
contact normal, y = z x x lateral. The patch is x^2/a^2 + y^2/b^2 <= 1 with ``a`` along x, ``b``
along y. Which way z points (into the wheel or into the rail) is the caller's choice; with the
project's "vertical positive downward" and x forward, y points to the right of the direction of
travel. All laws here only need the frame to be right-handed.

Creepages (rigid slip of the WHEEL relative to the RAIL, divided by the rolling speed V > 0)
--------------------------------------------------------------------------------------------
* ``xi``  = (v_wheel,x - v_rail,x) / V at the contact point, dimensionless. For a wheel of rolling
  radius R on a rail at rest, moving at forward speed V with rolling angular speed Omega:
  xi = (V - Omega R) / V. Braking (Omega R < V) gives xi > 0; traction (driving) gives xi < 0.
* ``eta`` = (v_wheel,y - v_rail,y) / V, dimensionless (lateral slip of the wheel, along +y).
* ``phi`` = (omega_wheel,z - omega_rail,z) / V, in 1/m (spin about +z).

The rigid slip at a point (x, y) of the patch is then V * (xi - phi*y, eta + phi*x).

Forces
------
``Fx``, ``Fy`` (N) and ``Mz`` (N m, about +z through the patch centre) are the tangential force and
spin moment exerted BY THE RAIL ON THE WHEEL; they oppose the creepage (Fx = -G c^2 C11 xi at small
xi: a braking wheel is pushed backwards). The force on the rail is the negative.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Protocol


@dataclass(frozen=True)
class CreepResult:
    """Tangential contact forces from one creep-law evaluation (see the module docstring for signs).

    Fx, Fy: tangential force on the wheel along x (rolling) and y (lateral), N.
    Mz: spin moment on the wheel about the contact normal z through the patch centre, N m; ``None``
        when the law does not provide it (Kalker's linear theory and Shen-Hedrick-Elkins without a
        C33 coefficient, see :mod:`contact_model.creep_linear`).
    adhesion: share of the patch area in stick, in [0, 1]; 1.0 for the linear theory (full
        adhesion by assumption), the Johnson-Vermeulen stick-ellipse estimate for
        Shen-Hedrick-Elkins, the cell count for FASTSIM.
    xi, eta: longitudinal and lateral creepage (dimensionless); phi: spin creepage (1/m) - the
        inputs, echoed so a result can be logged on its own.
    law: short name of the law that produced it ("kalker_linear", "shen_hedrick_elkins", "fastsim").
    """

    Fx: float
    Fy: float
    Mz: Optional[float]
    adhesion: float
    xi: float
    eta: float
    phi: float
    law: str


class CreepLaw(Protocol):
    """Call signature every creep law in contact_model follows (extra keywords allowed).

    a, b: patch semi-axes along rolling / lateral (m); N: normal force (N, compression positive);
    xi, eta: creepages (-); phi: spin (1/m); G: combined shear modulus (Pa); nu: Poisson's ratio;
    mu: friction coefficient (-). Returns a :class:`CreepResult`.
    """

    def __call__(self, a: float, b: float, N: float, xi: float, eta: float, phi: float,
                 G: float, nu: float, mu: float) -> CreepResult: ...


def check_inputs(law: str, a: float, b: float, N: float, xi: float, eta: float, phi: float,
                 G: float, mu: float) -> None:
    """Validate the arguments shared by all creep laws; raise ValueError naming the bad one.

    Contract: a, b, G positive and finite; N >= 0 and finite (a tensile normal force means no
    contact: the caller must not call a creep law then); mu >= 0 (math.inf: no friction
    bound); xi, eta, phi finite.
    The a/b and nu ranges are checked by :func:`contact_model.kalker_coefficients.creep_coefficients`.
    """
    for name, value in (("a", a), ("b", b), ("G", G)):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{law}: {name} must be positive and finite, got {value!r}")
    if not (math.isfinite(N) and N >= 0.0):
        raise ValueError(f"{law}: N must be >= 0 and finite, got {N!r}")
    if not mu >= 0.0:  # also rejects NaN; mu = inf is allowed and means "no saturation"
        raise ValueError(f"{law}: mu must be >= 0 (inf allowed), got {mu!r}")
    for name, value in (("xi", xi), ("eta", eta), ("phi", phi)):
        if not math.isfinite(value):
            raise ValueError(f"{law}: {name} must be finite, got {value!r}")
