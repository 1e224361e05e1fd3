"""Hertz theory of elliptic point contact (Johnson, Contact Mechanics, 1985, section 4.2).

Bodies 1 (wheel) and 2 (rail) meet with principal radii along the rolling direction x and the
lateral direction y; an infinite radius is written ``math.inf``. All quantities in SI units.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from contact_model.array_cache import memoized


@dataclass(frozen=True)
class HertzGeometry:
    """Radii (m) and elastic constants of the two bodies in contact.

    wheel_radius_x: rolling radius of the wheel; wheel_radius_y: transverse radius of the wheel
    profile (inf for a cone/cylinder); rail_radius_x: longitudinal rail radius (inf for a
    straight rail); rail_radius_y: rail crown radius. E in Pa, nu dimensionless.
    """

    wheel_radius_x: float = 0.46
    wheel_radius_y: float = math.inf
    rail_radius_x: float = math.inf
    rail_radius_y: float = 0.30
    E_wheel: float = 210e9
    nu_wheel: float = 0.3
    E_rail: float = 210e9
    nu_rail: float = 0.3

    def __post_init__(self) -> None:
        for name in ("wheel_radius_x", "wheel_radius_y", "rail_radius_x", "rail_radius_y", "E_wheel", "E_rail"):
            if not getattr(self, name) > 0:
                raise ValueError(f"HertzGeometry.{name} must be positive, got {getattr(self, name)!r}")
        for name in ("nu_wheel", "nu_rail"):
            if not 0 <= getattr(self, name) < 0.5:
                raise ValueError(f"HertzGeometry.{name} must lie in [0, 0.5), got {getattr(self, name)!r}")

    @property
    def E_star(self) -> float:
        """Contact modulus E* (Pa): 1/E* = (1-nu1^2)/E1 + (1-nu2^2)/E2."""
        return 1.0 / ((1 - self.nu_wheel**2) / self.E_wheel + (1 - self.nu_rail**2) / self.E_rail)

    @property
    def curvatures(self) -> tuple[float, float]:
        """Relative half-curvatures A (along x) and B (along y), 1/m: gap h = A x^2 + B y^2."""
        A = 0.5 * (1 / self.wheel_radius_x + 1 / self.rail_radius_x)
        B = 0.5 * (1 / self.wheel_radius_y + 1 / self.rail_radius_y)
        if A <= 0 or B <= 0:
            raise ValueError("HertzGeometry: both relative curvatures must be positive (a finite radius in x and in y)")
        return A, B


@dataclass(frozen=True)
class HertzContact:
    """Hertz solution at one normal load.

    a: semi-axis along the rolling direction x (m); b: lateral semi-axis (m); p0: peak pressure (Pa);
    approach: mutual approach of distant points (m); C_H: Hertz constant in P = C_H approach^1.5
    (N/m^1.5); stiffness: tangent stiffness dP/d(approach) (N/m).
    """

    load: float
    a: float
    b: float
    p0: float
    approach: float
    C_H: float
    stiffness: float


def _shape(A: float, B: float) -> tuple[float, float, float]:
    """Semi-axis ratio k = minor/major and K(e), E(e) for curvature ratio of the bodies.

    Solves (1/k^2 E(e) - K(e)) / (K(e) - E(e)) = max(A,B)/min(A,B), e^2 = 1 - k^2 (Johnson eq. 4.39).
    """
    ratio = max(A, B) / min(A, B)
    if abs(ratio - 1.0) < 1e-12:
        return 1.0, math.pi / 2, math.pi / 2

    def compute():
        from scipy.optimize import brentq
        from scipy.special import ellipe, ellipk

        def residual(k: float) -> float:
            m = 1.0 - k * k
            return (ellipe(m) / k**2 - ellipk(m)) / (ellipk(m) - ellipe(m)) - ratio

        k = brentq(residual, 1e-6, 1.0 - 1e-12, xtol=1e-15, rtol=1e-14)
        m = 1.0 - k * k
        return {"kKE": np.array([k, ellipk(m), ellipe(m)])}

    k, K, E = memoized("hertz_shape", (ratio,), compute)["kKE"].tolist()  # scipy's solve, memoized on disk
    return k, K, E


def hertz_contact(geometry: HertzGeometry, load: float) -> HertzContact:
    """Hertz contact ellipse, pressure and approach for a normal load (N, > 0)."""
    if not load > 0:
        raise ValueError(f"hertz_contact: load must be positive (N), got {load!r}")
    A, B = geometry.curvatures
    k, K, E = _shape(A, B)
    Es = geometry.E_star
    A_small = min(A, B)
    if k == 1.0:
        major = (3 * load / (8 * A_small * Es)) ** (1 / 3)  # sphere: a^3 = 3PR/(4E*), R = 1/(2A)
    else:
        e2 = 1.0 - k * k
        major = (3 * load * (K - E) / (2 * math.pi * A_small * Es * e2)) ** (1 / 3)
    minor = k * major
    p0 = 3 * load / (2 * math.pi * major * minor)
    approach = p0 * minor * K / Es
    # the major axis lies along the direction of the smaller relative curvature
    a, b = (major, minor) if A <= B else (minor, major)
    C_H = load / approach**1.5
    return HertzContact(load=load, a=a, b=b, p0=p0, approach=approach, C_H=C_H, stiffness=1.5 * load / approach)


def hertz_constant(geometry: HertzGeometry) -> float:
    """C_H (N/m^1.5) in P = C_H * approach^1.5; independent of the load for Hertz contact."""
    return hertz_contact(geometry, 1.0).C_H
