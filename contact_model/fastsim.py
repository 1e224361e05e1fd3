"""Kalker's FASTSIM: the simplified theory of rolling contact on an elliptic patch.

Reference: J.J. Kalker, "A fast algorithm for the simplified theory of rolling contact",
Vehicle System Dynamics 11 (1982) 1-13; recipe as in the reference sheet section 5.

Model. The surface displacement difference u is tied to the traction p (on the wheel) by three
flexibilities, chosen so that the theory reproduces Kalker's linear creep coefficients:

    L1 = 8a / (3 C11 G)      (xi)
    L2 = 8a / (3 C22 G)      (eta)
    L3 = pi a sqrt(a/b) / (4 C23 G)   (spin phi, both components)

Material flows through the patch from the leading edge x = +a(y) to the trailing edge x = -a(y),
a(y) = a sqrt(1 - y^2/b^2). In stick the slip V (w - du/dx) vanishes, with the rigid slip
w = (xi - phi y, eta + phi x) (frame and signs: :mod:`contact_model.creep_result`), so, starting
from p = 0 at the leading edge,

    dpx = -(xi/L1 - phi y / L3) ds,   dpy = -(eta/L2) ds - (phi/L3) x ds,   ds = -dx > 0.

Wherever |p| would exceed the traction bound mu p(x, y) the traction is scaled back onto the bound,
keeping its direction (slip). The pressure is Kalker's PARABOLIC distribution with the same total
normal force, p = (2N / (pi a b)) (1 - x^2/a^2 - y^2/b^2): its integral over the ellipse is
(2N/(pi a b)) * (pi a b / 2) = N.

Discretisation (Kalker's): ``ny`` lateral strips of equal width 2b/ny, each divided into ``nx`` cells
of equal length 2a(y_j)/nx; tractions live at the cell centres and the forces are midpoint sums.
Within a step the creep increments are integrated exactly (the spin term in x is linear), so in
full stick the traction is exact at every centre. The discrete pressure is rescaled so that its
midpoint sum is exactly N (the rescaling factor is 1 + O(h^2) and makes full sliding give
|F| = mu N to round-off). Accuracy: second order in the cell size while the traction keeps one
direction (pure or combined xi, eta without spin), first order with spin, where the traction
turns inside the slip zone and the scale-back step is a first-order projection. The march loops
over the nx cells in Python with numpy across the ny strips; nothing else is per-element Python.

Public API: :func:`fastsim` (-> :class:`~contact_model.creep_result.CreepResult`),
:func:`fastsim_field` (-> :class:`FastsimField`, the traction distribution) and
:func:`flexibilities`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from contact_model.creep_result import CreepResult, check_inputs
from contact_model.kalker_coefficients import creep_coefficients

DEFAULT_NX = 20
DEFAULT_NY = 20


@dataclass(frozen=True)
class FastsimField:
    """Traction distribution from one FASTSIM solve; arrays are shaped (nx, ny).

    x, y: cell-centre coordinates (m), x along rolling (row 0 is the cell at the leading edge),
    y lateral; dx: cell lengths along x (m, constant along each strip); dy: strip width (m);
    px, py: tangential traction on the wheel (Pa); pn: normal pressure (Pa, parabolic, rescaled
    so that sum(pn dx dy) = N); stick: True where the cell sticks (traction strictly inside
    the bound), False where it slips.
    """

    x: np.ndarray
    y: np.ndarray
    dx: np.ndarray
    dy: float
    px: np.ndarray
    py: np.ndarray
    pn: np.ndarray
    stick: np.ndarray


def flexibilities(a: float, b: float, G: float,
                  coefficients: tuple[float, float, float]) -> tuple[float, float, float]:
    """Kalker's FASTSIM flexibilities (L1, L2, L3) in m/Pa for coefficients (C11, C22, C23).

    a along rolling, b lateral (m); G shear modulus (Pa). L1 = 8a/(3 C11 G), L2 = 8a/(3 C22 G),
    L3 = pi a sqrt(a/b)/(4 C23 G).
    """
    c11, c22, c23 = coefficients
    return (8.0 * a / (3.0 * c11 * G),
            8.0 * a / (3.0 * c22 * G),
            math.pi * a * math.sqrt(a / b) / (4.0 * c23 * G))


def _check_grid(nx: int, ny: int) -> None:
    for name, n in (("nx", nx), ("ny", ny)):
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"fastsim: {name} must be a positive integer number of cells, got {n!r}")


def _solve(a: float, b: float, N: float, xi: float, eta: float, phi: float, G: float, mu: float,
           coefficients: tuple[float, float, float], nx: int, ny: int):
    """The FASTSIM march (no validation); see the module docstring for the scheme.

    Returns (xs (nx, ny), y (ny,), dxs (ny,), dy, p (nx, ny) complex px + i py, pn (nx, ny),
    stick (nx, ny) bool).
    """
    L1, L2, L3 = flexibilities(a, b, G, coefficients)
    dy = 2.0 * b / ny
    y = -b + (np.arange(ny) + 0.5) * dy                  # strip centres, (ny,)
    ay = a * np.sqrt(1.0 - (y / b) ** 2)                 # strip half-lengths, (ny,)
    dxs = 2.0 * ay / nx                                  # cell length per strip, (ny,)
    # Cell-centre x, leading edge first; the station before row 0 is the leading edge itself.
    xs = ay - (np.arange(nx)[:, None] + 0.5) * dxs                           # (nx, ny)
    x_prev = np.vstack((ay, xs[:-1]))                                        # (nx, ny)
    step = x_prev - xs                                                       # ds > 0

    # Exactly integrated creep increments per step (on the wheel: opposing the rigid slip); the
    # traction is carried as the complex number px + i py so that the march is a few array ops.
    dp = (-(xi / L1) + (phi / L3) * y) * step \
        - 1j * (((eta / L2) + (phi / (2.0 * L3)) * (x_prev + xs)) * step)

    # Parabolic pressure, rescaled so that its midpoint sum is N. The midpoint rule of the strip
    # integral of (a_y^2 - x^2) is 4 a_y^3/3 + a_y dx^2/6 (closed form).
    shape_sum = dy * float(np.sum(4.0 / 3.0 * ay ** 3 + ay * dxs ** 2 / 6.0))
    pn = (N / shape_sum) * (ay * ay - xs * xs)           # = p0' (1 - x^2/a^2 - y^2/b^2)
    bound = mu * pn if math.isfinite(mu) else np.full_like(pn, np.inf)

    p_all = np.empty((nx, ny), dtype=complex)
    scale_all = np.empty((nx, ny))
    p = np.zeros(ny, dtype=complex)
    with np.errstate(divide="ignore", invalid="ignore"):
        for i in range(nx):
            p = p + dp[i]
            # fmin ignores the NaN of 0/0 (zero traction under a zero bound): no scaling there.
            f = np.fmin(1.0, bound[i] / np.abs(p))
            p *= f
            p_all[i] = p
            scale_all[i] = f
    return xs, y, dxs, dy, p_all, pn, scale_all >= 1.0


def _validate(a, b, N, xi, eta, phi, G, nu, mu, nx, ny, coefficients):
    check_inputs("fastsim", a, b, N, xi, eta, phi, G, mu)
    _check_grid(nx, ny)
    if coefficients is None:
        coefficients = creep_coefficients(a, b, nu)
    return coefficients


def fastsim_field(a: float, b: float, N: float, xi: float, eta: float, phi: float,
                  G: float, nu: float, mu: float, *, nx: int = DEFAULT_NX, ny: int = DEFAULT_NY,
                  coefficients: Optional[tuple[float, float, float]] = None) -> FastsimField:
    """FASTSIM traction distribution on the patch (arguments as :func:`fastsim`)."""
    coefficients = _validate(a, b, N, xi, eta, phi, G, nu, mu, nx, ny, coefficients)
    xs, y, dxs, dy, p, pn, stick = _solve(a, b, N, xi, eta, phi, G, mu, coefficients, nx, ny)
    return FastsimField(x=xs, y=np.broadcast_to(y, (nx, ny)).copy(), dx=np.broadcast_to(dxs, (nx, ny)).copy(),
                        dy=dy, px=p.real.copy(), py=p.imag.copy(), pn=pn, stick=stick)


def fastsim(a: float, b: float, N: float, xi: float, eta: float, phi: float,
            G: float, nu: float, mu: float, *, nx: int = DEFAULT_NX, ny: int = DEFAULT_NY,
            coefficients: Optional[tuple[float, float, float]] = None) -> CreepResult:
    """Tangential force, spin moment and adhesion share by Kalker's FASTSIM.

    Contract: a (along rolling), b (lateral) semi-axes in m, 0.1 <= a/b <= 10; N >= 0 normal
    force (N); xi, eta creepages (-), phi spin (1/m), wheel minus rail over V (see
    :mod:`contact_model.creep_result`); G shear modulus (Pa); 0 <= nu <= 0.5; mu >= 0 friction
    coefficient (math.inf: no bound, FASTSIM reduces to the linear theory). nx cells per strip
    along rolling, ny strips across (defaults 20 x 20). ``coefficients`` = (C11, C22, C23) skips the
    table look-up (nu then unused).

    Returns a :class:`CreepResult` with Fx, Fy (N) and Mz (N m, about +z through the patch centre)
    on the wheel, and adhesion = stick area / patch area of the grid. N = 0 gives zero forces.
    Properties (tested in tests/contact_model/test_creep.py): |F| -> G c^2 C11 |xi| etc. as
    creepage -> 0 (the grid adds 1/(2 ny^2)); |F| = mu N in full sliding; grid convergence of
    second order while the traction keeps one direction (no spin), first order with spin (the
    scale-back-to-bound step is a first-order projection when the traction turns in the slip zone).
    Cost about 70 / 100 / 170 µs at 10x10 / 20x20 / 40x40 (benchmarks/contact_cost.py).
    """
    coefficients = _validate(a, b, N, xi, eta, phi, G, nu, mu, nx, ny, coefficients)
    if N == 0.0:
        still = xi == 0.0 and eta == 0.0 and phi == 0.0
        return CreepResult(Fx=0.0, Fy=0.0, Mz=0.0, adhesion=1.0 if still else 0.0,
                           xi=xi, eta=eta, phi=phi, law="fastsim")
    xs, y, dxs, dy, p, _, stick = _solve(a, b, N, xi, eta, phi, G, mu, coefficients, nx, ny)
    # Midpoint sums; the cell area dx_j dy is constant along a strip.
    f = complex(p.sum(axis=0) @ dxs) * dy
    fx, fy = f.real, f.imag
    mz = float(((xs * p.imag).sum(axis=0) - y * p.real.sum(axis=0)) @ dxs) * dy
    # Same dot-product path for numerator and denominator: full stick gives exactly 1.0.
    adhesion = float(stick.sum(axis=0) @ dxs) / float(np.full(ny, nx) @ dxs)
    return CreepResult(Fx=fx, Fy=fy, Mz=mz, adhesion=adhesion, xi=xi, eta=eta, phi=phi, law="fastsim")
