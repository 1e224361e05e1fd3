"""Tests of the tangential contact laws: Kalker coefficients, linear theory, FASTSIM, Shen-Hedrick-Elkins.

Each test names its independent reference. The contact used throughout is the reference sheet's
(/work/shared/reference/vehicle_track_data.md section 5): 115 kN on a 0.46 m wheel over a 0.30 m
crown, a = 7.50 mm, b = 5.64 mm, steel G = 81 GPa, nu = 0.3, and mu = 0.4 (Part I friction).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from contact_model.creep_linear import kalker_linear
from contact_model.creep_result import CreepResult
from contact_model.fastsim import fastsim, fastsim_field, flexibilities
from contact_model.kalker_coefficients import creep_coefficients
from contact_model.shen_hedrick_elkins import she_saturation, shen_hedrick_elkins

A, B, N, G, NU, MU = 7.50e-3, 5.64e-3, 115e3, 81e9, 0.3, 0.4
C = math.sqrt(A * B)

# Kalker 1990 Table E.3 transcribed from the reference sheet (NOT imported from the module under
# test): rows g = 0.1 .. 1.0; per row (C11, C22, C23), each for nu = 0 / 0.25 / 0.5.
SHEET_A_LE_B = [
    [(2.51, 3.31, 4.85), (2.51, 2.52, 2.53), (0.334, 0.473, 0.731)],
    [(2.59, 3.37, 4.81), (2.59, 2.63, 2.66), (0.483, 0.603, 0.809)],
    [(2.68, 3.44, 4.80), (2.68, 2.75, 2.81), (0.607, 0.715, 0.889)],
    [(2.78, 3.53, 4.82), (2.78, 2.88, 2.98), (0.720, 0.823, 0.977)],
    [(2.88, 3.62, 4.83), (2.88, 3.01, 3.14), (0.827, 0.929, 1.07)],
    [(2.98, 3.72, 4.91), (2.98, 3.14, 3.31), (0.930, 1.03, 1.18)],
    [(3.09, 3.81, 4.97), (3.09, 3.28, 3.48), (1.03, 1.14, 1.29)],
    [(3.19, 3.91, 5.05), (3.19, 3.41, 3.65), (1.13, 1.25, 1.40)],
    [(3.29, 4.01, 5.12), (3.29, 3.54, 3.82), (1.23, 1.36, 1.51)],
    [(3.40, 4.12, 5.20), (3.40, 3.67, 3.98), (1.33, 1.47, 1.63)],
]
SHEET_A_GT_B = [
    [(10.7, 11.7, 12.9), (10.7, 12.8, 16.0), (12.2, 14.6, 18.0)],
    [(6.96, 7.78, 8.82), (6.96, 8.14, 9.79), (5.72, 6.63, 7.89)],
    [(5.57, 6.34, 7.34), (5.57, 6.40, 7.51), (3.79, 4.32, 5.01)],
    [(4.84, 5.57, 6.57), (4.84, 5.48, 6.31), (2.88, 3.24, 3.70)],
    [(4.37, 5.10, 6.11), (4.37, 4.90, 5.56), (2.35, 2.62, 2.96)],
    [(4.06, 4.78, 5.80), (4.06, 4.50, 5.04), (2.01, 2.23, 2.50)],
    [(3.82, 4.54, 5.58), (3.82, 4.21, 4.67), (1.76, 1.95, 2.18)],
    [(3.65, 4.36, 5.42), (3.65, 3.99, 4.39), (1.58, 1.75, 1.94)],
    [(3.51, 4.22, 5.30), (3.51, 3.81, 4.16), (1.44, 1.59, 1.77)],
    [(3.40, 4.12, 5.20), (3.40, 3.67, 3.98), (1.33, 1.47, 1.63)],
]
G_ROWS = [0.1 * (i + 1) for i in range(10)]
NU_COLS = [0.0, 0.25, 0.5]


def _ab(branch: str, g: float) -> tuple[float, float]:
    """Semi-axes (a, b) in m giving table argument g on the chosen branch."""
    return (g * 0.01, 0.01) if branch == "a<=b" else (0.01, g * 0.01)


# ---------------------------------------------------------------------------------------------
# Kalker coefficients (reference: Kalker 1990 Table E.3 as printed in the reference sheet)
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("branch,table", [("a<=b", SHEET_A_LE_B), ("a>b", SHEET_A_GT_B)])
def test_coefficients_reproduce_every_table_node(branch, table):
    """Reference: the sheet's Table E.3, every g node of both branches and all three nu columns."""
    for g, row in zip(G_ROWS, table):
        a, b = _ab(branch, g)
        for j, nu in enumerate(NU_COLS):
            got = creep_coefficients(a, b, nu)
            want = tuple(row[k][j] for k in range(3))
            assert got == pytest.approx(want, rel=1e-9), (branch, g, nu)


def test_coefficients_reference_sheet_contact():
    """Reference: the sheet's [calc] values for a/b = 1.33, nu = 0.3: C11 4.62, C22 4.18, C23 1.89."""
    c11, c22, c23 = creep_coefficients(A, B, NU)
    assert A / B == pytest.approx(1.33, abs=0.005)
    assert c11 == pytest.approx(4.62, abs=0.005)
    assert c22 == pytest.approx(4.18, abs=0.005)
    assert c23 == pytest.approx(1.89, abs=0.005)


@pytest.mark.parametrize("nu", [0.0, 0.25, 0.3, 0.5])
@pytest.mark.parametrize("branch", ["a<=b", "a>b"])
def test_coefficients_monotone_between_nodes(branch, nu):
    """Reference: linear interpolation in g cannot overshoot; between two nodes each coefficient
    moves monotonically from one node value to the next (at the table's nu columns and at steel's
    nu = 0.3, where the quadratic-in-1/C blend sits between columns)."""
    for g0, g1 in zip(G_ROWS[:-1], G_ROWS[1:]):
        gs = np.linspace(g0, g1, 41)
        vals = np.array([creep_coefficients(*_ab(branch, g), nu) for g in gs])  # (41, 3)
        for k in range(3):
            d = np.diff(vals[:, k])
            assert np.all(d >= -1e-12) or np.all(d <= 1e-12), (branch, nu, g0, k)
            lo, hi = sorted((vals[0, k], vals[-1, k]))
            assert np.all(vals[:, k] >= lo - 1e-12) and np.all(vals[:, k] <= hi + 1e-12)


@pytest.mark.parametrize("nu", [0.0, 0.1, 0.25, 0.3, 0.45, 0.5])
def test_coefficients_continuous_where_branches_meet(nu):
    """Reference: both branches end in the same g = 1 row, so C(a/b) is continuous at a = b."""
    below = np.array(creep_coefficients(1.0 - 1e-9, 1.0, nu))
    above = np.array(creep_coefficients(1.0 + 1e-9, 1.0, nu))
    assert np.max(np.abs(below - above) / above) < 1e-7


def test_coefficients_increase_with_a_over_b_at_steel_nu():
    """Reference: the table columns for nu = 0.25 and 0.5 bracket steel; every coefficient grows
    with a/b across both branches at nu = 0.3 (C11 column nu = 0.5 dips slightly, 0.3 does not)."""
    ratios = np.concatenate((np.linspace(0.1, 1.0, 91), 1.0 / np.linspace(1.0, 0.1, 91)[1:]))
    vals = np.array([creep_coefficients(r, 1.0, 0.3) for r in ratios])
    assert np.all(np.diff(vals, axis=0) > 0)


@pytest.mark.parametrize("args,names", [
    ((0.05, 1.0, 0.3), ("a/b", "0.1 <= a/b <= 10")),
    ((11.0, 1.0, 0.3), ("a/b", "0.1 <= a/b <= 10")),
    ((1.0, 1.0, 0.6), ("nu", "0.0 <= nu <= 0.5")),
    ((1.0, 1.0, -0.01), ("nu", "0.0 <= nu <= 0.5")),
    ((-1.0, 1.0, 0.3), ("a ", "positive")),
    ((1.0, 0.0, 0.3), ("b ", "positive")),
])
def test_coefficients_outside_table_raise_clear_error(args, names):
    """Reference: the table's own range; the message names the argument and the valid range."""
    with pytest.raises(ValueError) as err:
        creep_coefficients(*args)
    for piece in names:
        assert piece in str(err.value)


def test_coefficients_accept_the_table_edges():
    """Reference: g = 0.1 rows of both branches (a/b = 0.1 and 10 exactly, in floating point)."""
    assert creep_coefficients(0.1, 1.0, 0.25) == pytest.approx((3.31, 2.52, 0.473))
    assert creep_coefficients(1.0, 0.1, 0.25) == pytest.approx((11.7, 12.8, 14.6))


# ---------------------------------------------------------------------------------------------
# Linear theory (reference: Kalker's formulas as printed in the sheet)
# ---------------------------------------------------------------------------------------------

def test_linear_theory_formulas_and_signs():
    """Reference: Fx = -G c^2 C11 xi, Fy = -G c^2 C22 eta - G c^3 C23 phi; forces on the wheel
    oppose the creepage (a braking wheel, xi > 0, is pushed backwards)."""
    c11, c22, c23 = creep_coefficients(A, B, NU)
    r = kalker_linear(A, B, N, 1e-3, -2e-3, 0.3, G, NU)
    assert isinstance(r, CreepResult) and r.law == "kalker_linear"
    assert r.Fx == pytest.approx(-G * C**2 * c11 * 1e-3, rel=1e-14)
    assert r.Fy == pytest.approx(-G * C**2 * c22 * -2e-3 - G * C**3 * c23 * 0.3, rel=1e-14)
    assert r.Mz is None and r.adhesion == 1.0
    assert kalker_linear(A, B, N, 1e-3, 0, 0, G, NU).Fx < 0
    assert (r.xi, r.eta, r.phi) == (1e-3, -2e-3, 0.3)


def test_linear_theory_spin_moment_with_supplied_c33():
    """Reference: Mz = G c^3 C23 eta - G c^4 C33 phi (Kalker), with a caller-supplied C33."""
    c11, c22, c23 = creep_coefficients(A, B, NU)
    r = kalker_linear(A, B, N, 0.0, 1e-3, 0.2, G, NU, c33=0.7)
    assert r.Mz == pytest.approx(G * C**3 * c23 * 1e-3 - G * C**4 * 0.7 * 0.2, rel=1e-14)


# ---------------------------------------------------------------------------------------------
# FASTSIM
# ---------------------------------------------------------------------------------------------

def _exact_unidirectional(L: float, w: float, mu: float = MU) -> float:
    """Continuum FASTSIM force for one creepage w with flexibility L (pure xi or pure eta, no spin).

    Independent reference, derived by hand: on the strip y (half-length a_y) the stick traction is
    k (a_y - x), k = |w|/L; under the parabolic bound mu p0 (a_y^2 - x^2)/a^2, p0 = 2N/(pi a b),
    the strip sticks from the leading edge over the length 2 a_y (1 - kappa), kappa =
    k a^2/(2 mu p0 a_y), and its force is (4/3)(mu p0/a^2) a_y^3 [1 - (1 - min(kappa, 1))^3].
    Integrated over y by adaptive quadrature; the force opposes w.
    """
    p0 = 2.0 * N / (math.pi * A * B)
    k = abs(w) / L

    def strip(y: float) -> float:
        ay = A * math.sqrt(max(0.0, 1.0 - (y / B) ** 2))
        if ay == 0.0:
            return 0.0
        kap = min(k * A * A / (2.0 * mu * p0 * ay), 1.0)
        return 4.0 / 3.0 * mu * p0 / A**2 * ay**3 * (1.0 - (1.0 - kap) ** 3)

    # The integrand has a kink where kappa(y) = 1; split there for quad.
    y_full = B * math.sqrt(max(0.0, 1.0 - (k * A / (2.0 * mu * p0)) ** 2))
    pts = sorted({-B, -y_full, y_full, B})
    total = sum(quad(strip, lo, hi, epsabs=0.0, epsrel=1e-12, limit=200)[0] for lo, hi in zip(pts[:-1], pts[1:]))
    return -math.copysign(total, w)


@pytest.mark.parametrize("n", [10, 20, 40])
def test_fastsim_slope_without_bound_matches_kalker_linear(n):
    """Reference: Kalker's linear theory, which the flexibilities L1, L2, L3 are built to reproduce.
    With the friction bound removed (mu = inf) FASTSIM is linear; at 1e-4 creepage (and the
    equivalent spin 1e-4/c) Fx, Fy(eta), Fy(phi) are within 1 %: the only error is the midpoint
    rule across the strips, 1/(2 ny^2) for Fx and Fy(eta)."""
    lin = kalker_linear(A, B, N, 1e-4, 1e-4, 1e-4 / C, G, NU)
    rx = fastsim(A, B, N, 1e-4, 0.0, 0.0, G, NU, math.inf, nx=n, ny=n)
    ry = fastsim(A, B, N, 0.0, 1e-4, 0.0, G, NU, math.inf, nx=n, ny=n)
    rs = fastsim(A, B, N, 0.0, 0.0, 1e-4 / C, G, NU, math.inf, nx=n, ny=n)
    lin_fy_eta = kalker_linear(A, B, N, 0.0, 1e-4, 0.0, G, NU).Fy
    lin_fy_phi = kalker_linear(A, B, N, 0.0, 0.0, 1e-4 / C, G, NU).Fy
    assert rx.Fx / lin.Fx == pytest.approx(1.0 + 1.0 / (2 * n * n), rel=1e-12)
    assert ry.Fy / lin_fy_eta == pytest.approx(1.0 + 1.0 / (2 * n * n), rel=1e-12)
    assert abs(rs.Fy / lin_fy_phi - 1.0) < 0.01
    assert abs(rx.Fy) < 1e-9 * abs(rx.Fx) and abs(rs.Fx) < 1e-9 * abs(rs.Fy)
    assert rx.adhesion == ry.adhesion == rs.adhesion == 1.0


@pytest.mark.parametrize("which", ["xi", "eta"])
def test_fastsim_small_creepage_slope_with_friction(which):
    """Reference: Kalker's linear theory (the sheet's 1 % at 1e-4 criterion) and the continuum
    FASTSIM solution above. With mu = 0.4, at 1e-4 creepage, the default 20x20 grid is within 1 %
    of the linear theory. The converged value is 1.19 % below it: that is the simplified theory's
    micro-slip at the strip ends (a_y -> 0 near y = +-b always slips), not a discretisation error;
    the fine grid matches the exact continuum integral within 0.1 %."""
    c11, c22, _ = creep_coefficients(A, B, NU)
    L1, L2, _ = flexibilities(A, B, G, (c11, c22, 1.0))
    kw = {"xi": 1e-4, "eta": 0.0} if which == "xi" else {"xi": 0.0, "eta": 1e-4}
    comp = "Fx" if which == "xi" else "Fy"
    lin = getattr(kalker_linear(A, B, N, kw["xi"], kw["eta"], 0.0, G, NU), comp)
    coarse = getattr(fastsim(A, B, N, kw["xi"], kw["eta"], 0.0, G, NU, MU), comp)
    fine = getattr(fastsim(A, B, N, kw["xi"], kw["eta"], 0.0, G, NU, MU, nx=256, ny=256), comp)
    exact = _exact_unidirectional(L1 if which == "xi" else L2, 1e-4)
    assert abs(coarse / lin - 1.0) < 0.01
    assert abs(fine / exact - 1.0) < 1e-3
    assert -0.013 < exact / lin - 1.0 < -0.010


@pytest.mark.parametrize("creep", [(0.1, 0.0, 0.0), (0.0, -0.1, 0.0), (0.07, 0.07, 0.0), (-0.5, 0.5, 2.0)])
def test_fastsim_saturates_at_mu_n(creep):
    """Reference: Coulomb's law: in full sliding |F| = mu N (the parabolic bound integrates to N).
    With spin the traction directions differ across the patch, so |F| -> mu N only as the
    translational creepage dominates; the bound is never exceeded."""
    r = fastsim(A, B, N, *creep, G, NU, MU)
    f = math.hypot(r.Fx, r.Fy)
    if creep[2] == 0.0:
        assert f == pytest.approx(MU * N, rel=1e-12)
    else:
        assert 0.999 * MU * N < f <= MU * N * (1 + 1e-12)
    assert r.adhesion == 0.0
    # The force opposes the creepage direction (for no spin: exactly antiparallel to (xi/L1, eta/L2)).
    assert r.Fx * creep[0] <= 0 and r.Fy * creep[1] <= 0


def test_fastsim_force_never_exceeds_mu_n_and_grows_monotonically():
    """Reference: Coulomb bound and the monotone saturation of the continuum strip law, which
    reaches full sliding (|F| = mu N exactly) at a finite creepage, as the discrete march does."""
    xis = np.geomspace(1e-6, 0.1, 40)
    fx = np.array([-fastsim(A, B, N, x, 0.0, 0.0, G, NU, MU).Fx for x in xis])
    adh = np.array([fastsim(A, B, N, x, 0.0, 0.0, G, NU, MU).adhesion for x in xis])
    assert np.all(fx <= MU * N * (1 + 1e-12))
    rising = fx[1:] < MU * N * (1 - 1e-12)
    assert np.all(np.diff(fx)[rising] > 0) and np.all(np.diff(fx) >= -1e-12 * MU * N)
    assert not rising[-1] and rising.sum() > 25
    assert np.all(np.diff(adh) <= 0) and adh[-1] == 0.0


def test_fastsim_reflection_symmetry():
    """Reference: mirror symmetry of the patch about y = 0 (theory): (xi, eta, phi) -> (xi, -eta, -phi)
    maps (Fx, Fy, Mz) -> (Fx, -Fy, -Mz); in particular Fy(-eta) = -Fy(eta) and Fx(xi, eta) is even
    in eta. The grid is symmetric, so this holds to round-off."""
    for xi, eta, phi in [(2e-3, 1e-3, 0.0), (1e-3, 3e-3, 0.4), (-4e-3, 2e-3, -1.5)]:
        r = fastsim(A, B, N, xi, eta, phi, G, NU, MU)
        m = fastsim(A, B, N, xi, -eta, -phi, G, NU, MU)
        scale = MU * N
        assert m.Fx == pytest.approx(r.Fx, abs=1e-12 * scale)
        assert m.Fy == pytest.approx(-r.Fy, abs=1e-12 * scale)
        assert m.Mz == pytest.approx(-r.Mz, abs=1e-12 * scale * A)
        assert m.adhesion == pytest.approx(r.adhesion, abs=1e-12)


def test_fastsim_odd_in_all_creepages():
    """Reference: the law is odd (theory): reversing (xi, eta, phi) reverses (Fx, Fy, Mz)."""
    r = fastsim(A, B, N, 2e-3, -1e-3, 0.8, G, NU, MU)
    m = fastsim(A, B, N, -2e-3, 1e-3, -0.8, G, NU, MU)
    for comp, s in (("Fx", MU * N), ("Fy", MU * N), ("Mz", MU * N * A)):
        assert getattr(m, comp) == pytest.approx(-getattr(r, comp), abs=1e-12 * s)


@pytest.mark.parametrize("phi", [0.05, 0.5, 3.0])
def test_fastsim_pure_spin_lateral_force(phi):
    """Reference: Kalker's linear theory sign, Fy = -G c^3 C23 phi: positive spin gives a negative
    lateral force on the wheel, its sign flips with phi, and pure spin gives no Fx (the x-traction
    is odd in y); the spin moment opposes the spin."""
    r = fastsim(A, B, N, 0.0, 0.0, phi, G, NU, MU)
    m = fastsim(A, B, N, 0.0, 0.0, -phi, G, NU, MU)
    assert r.Fy < 0 and m.Fy == pytest.approx(-r.Fy, rel=1e-12)
    assert abs(r.Fx) < 1e-12 * MU * N
    assert r.Mz < 0 and m.Mz == pytest.approx(-r.Mz, rel=1e-12)


def test_fastsim_spin_moment_matches_simplified_theory_closed_form():
    """Reference: hand integration of the simplified theory's full-stick traction (mu = inf):
    Mz(eta) = pi a^3 b eta / (4 L2)  and  Mz(phi) = -8 a^2 b^3 phi / (15 L3).
    (FASTSIM's Mz(eta) is 3 pi C22/(32 C23) sqrt(a/b) = 0.75 of Kalker's G c^3 C23 eta here: the
    simplified theory is calibrated for forces, not for the spin moment.)"""
    coeffs = creep_coefficients(A, B, NU)
    _, L2, L3 = flexibilities(A, B, G, coeffs)
    r_eta = fastsim(A, B, N, 0.0, 1e-4, 0.0, G, NU, math.inf, nx=80, ny=80)
    r_phi = fastsim(A, B, N, 0.0, 0.0, 0.02, G, NU, math.inf, nx=80, ny=80)
    assert r_eta.Mz == pytest.approx(math.pi * A**3 * B * 1e-4 / (4 * L2), rel=2e-3)
    assert r_phi.Mz == pytest.approx(-8 * A**2 * B**3 * 0.02 / (15 * L3), rel=2e-3)


def test_fastsim_stick_zone_at_leading_edge():
    """Reference: rolling-contact theory (Carter, Johnson): the stick zone lies at the leading edge
    x = +a(y); along every strip the cells stick first, then slip towards the trailing edge."""
    fld = fastsim_field(A, B, N, 2e-3, 1e-3, 0.0, G, NU, MU, nx=30, ny=24)
    assert fld.stick.any() and (~fld.stick).any()
    for j in range(fld.stick.shape[1]):
        col = fld.stick[:, j]
        first_slip = np.argmax(~col) if (~col).any() else col.size
        assert col[:first_slip].all() and not col[first_slip:].any()
    assert np.all(np.diff(fld.x, axis=0) < 0)  # row 0 is the leading edge
    assert np.sum(fld.pn * fld.dx * fld.dy) == pytest.approx(N, rel=1e-12)
    assert np.all(np.hypot(fld.px, fld.py) <= MU * fld.pn * (1 + 1e-12))


def _observed_order(ns, errors):
    return float(np.polyfit(np.log(1.0 / np.asarray(ns, float)), np.log(errors), 1)[0])


def test_fastsim_grid_convergence_pure_creepage_second_order():
    """Reference: the continuum FASTSIM force (_exact_unidirectional). For pure longitudinal
    creepage (traction direction fixed) the midpoint scheme converges at about second order; the
    observed order from a log-log fit over n = 8..128 is asserted > 1.8 (measured 2.2)."""
    c11, _, _ = creep_coefficients(A, B, NU)
    L1 = 8 * A / (3 * c11 * G)
    exact = _exact_unidirectional(L1, 2e-3)
    ns = [8, 16, 32, 64, 128]
    errs = [abs(fastsim(A, B, N, 2e-3, 0.0, 0.0, G, NU, MU, nx=n, ny=n).Fx / exact - 1.0) for n in ns]
    order = _observed_order(ns, errs)
    assert order > 1.8, (order, errs)
    assert errs[-1] < 1e-4


def test_fastsim_grid_convergence_with_spin_first_order():
    """Reference: self-convergence against a 1024x1024 solve. With spin the traction direction
    turns inside the slip zone and the scale-back-to-bound step is a first-order projection, so
    the observed order drops to about 1 (measured 0.8-1.05 for Fx, Fy over n = 8..128)."""
    args = (A, B, N, 1e-3, 1e-3, 0.5, G, NU, MU)
    ref = fastsim(*args, nx=1024, ny=1024)
    ns = [8, 16, 32, 64, 128]
    res = [fastsim(*args, nx=n, ny=n) for n in ns]
    for comp in ("Fx", "Fy"):
        errs = [abs(getattr(r, comp) / getattr(ref, comp) - 1.0) for r in res]
        assert _observed_order(ns, errs) > 0.7, (comp, errs)
        assert errs[-1] < 2e-3


def test_fastsim_zero_load_and_zero_creepage():
    """Reference: no load, no force; no creepage, no traction and full stick."""
    r = fastsim(A, B, 0.0, 1e-3, 0.0, 0.0, G, NU, MU)
    assert (r.Fx, r.Fy, r.Mz, r.adhesion) == (0.0, 0.0, 0.0, 0.0)
    r = fastsim(A, B, N, 0.0, 0.0, 0.0, G, NU, MU)
    assert (r.Fx, r.Fy, r.Mz, r.adhesion) == (0.0, 0.0, 0.0, 1.0)


@pytest.mark.parametrize("kwargs,name", [
    ({"nx": 0}, "nx"), ({"ny": 2.5}, "ny"), ({"N": -1.0}, "N"), ({"mu": -0.1}, "mu"),
    ({"G": 0.0}, "G"), ({"xi": math.nan}, "xi"), ({"a": 0.2}, "a/b"),
])
def test_fastsim_rejects_bad_input_by_name(kwargs, name):
    """Reference: the function's contract; the message names the argument."""
    args = dict(a=A, b=B, N=N, xi=1e-3, eta=0.0, phi=0.0, G=G, nu=NU, mu=MU)
    grid = {k: kwargs.pop(k) for k in list(kwargs) if k in ("nx", "ny")}
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        fastsim(**args, **grid)


# ---------------------------------------------------------------------------------------------
# Shen-Hedrick-Elkins
# ---------------------------------------------------------------------------------------------

def test_she_linear_at_small_creepage():
    """Reference: Kalker's linear theory (SHE's slope at zero): F/F_lin = 1 - u/3 + u^2/27."""
    lin = kalker_linear(A, B, N, 1e-6, 2e-6, 0.0, G, NU)
    r = shen_hedrick_elkins(A, B, N, 1e-6, 2e-6, 0.0, G, NU, MU)
    u = math.hypot(lin.Fx, lin.Fy) / (MU * N)
    assert u < 1e-3
    assert r.Fx / lin.Fx == pytest.approx(1 - u / 3 + u * u / 27, rel=1e-12)
    assert abs(r.Fx / lin.Fx - 1.0) < 1e-3 and r.Fy / r.Fx == pytest.approx(lin.Fy / lin.Fx)


@pytest.mark.parametrize("creep", [(0.1, 0.0, 0.0), (0.0, 0.05, 0.0), (0.02, -0.02, 1.0)])
def test_she_saturates_at_mu_n(creep):
    """Reference: Coulomb: |F| = mu N once the linear resultant exceeds 3 mu N; direction kept."""
    r = shen_hedrick_elkins(A, B, N, *creep, G, NU, MU)
    lin = kalker_linear(A, B, N, *creep, G, NU)
    assert math.hypot(r.Fx, r.Fy) == pytest.approx(MU * N, rel=1e-12)
    assert math.atan2(r.Fy, r.Fx) == pytest.approx(math.atan2(lin.Fy, lin.Fx), abs=1e-12)
    assert r.adhesion == 0.0


def test_she_cubic_is_smooth_and_monotone():
    """Reference: the cubic u - u^2/3 + u^3/27 has slope (1 - u/3)^2: value 1 and slope 0 at u = 3."""
    assert she_saturation(3.0 - 1e-9) == pytest.approx(1.0, abs=1e-12)
    assert she_saturation(3.0) == she_saturation(10.0) == 1.0
    us = np.linspace(0.0, 4.0, 401)
    f = np.array([she_saturation(u) for u in us])
    assert np.all(np.diff(f) >= 0) and np.all(f <= 1.0)
    h = 1e-6
    assert (she_saturation(3 - h) - she_saturation(3 - 2 * h)) / h == pytest.approx(0.0, abs=1e-5)


def test_she_with_spin_moment_scaled_like_forces():
    """Reference: SHE scales Mz by the same factor as the forces (when the linear Mz exists)."""
    lin = kalker_linear(A, B, N, 0.0, 2e-3, 0.3, G, NU, c33=0.7)
    r = shen_hedrick_elkins(A, B, N, 0.0, 2e-3, 0.3, G, NU, MU, c33=0.7)
    assert r.Mz / lin.Mz == pytest.approx(r.Fy / lin.Fy, rel=1e-12)
    assert shen_hedrick_elkins(A, B, N, 0.0, 2e-3, 0.3, G, NU, MU).Mz is None


def test_she_zero_load():
    """Reference: no load, no friction force."""
    r = shen_hedrick_elkins(A, B, 0.0, 1e-3, 0.0, 0.0, G, NU, MU)
    assert r.Fx == 0.0 and r.Fy == 0.0
