"""Membrane stiffnesses from the wheel web (fmus.vehicle.wheel_web) against independent plate results.

References: the clamped circular plate under a central point load, w0 = P b^2 / (16 pi D)
(Timoshenko & Woinowsky-Krieger, Theory of Plates and Shells, section 19), which is the web with a
vanishing hub; the clamped-guided beam strip, stiffness (D/L^3)[[12, -6L], [-6L, 4L^2]] per unit
width, which a narrow annulus (b - a << a) becomes for either harmonic; Clapeyron's theorem, strain
energy = half the work of the Kirchhoff edge resultants M_r, V_r (TWK eqs. for polar coordinates),
which checks the energy functional, its twist term included, against the stress resultants.
"""
import math

import numpy as np
import pytest

from fmus.vehicle.flexible_bogie_model import parameter_set
from fmus.vehicle.wheel_web import (
    WebGeometry,
    membrane_stiffness,
    plate_solutions,
    web_edge_stiffness,
    web_energy,
    web_field,
    web_geometry,
)


def web(a=0.14, b=0.39, h=0.035, nu=0.3):
    return WebGeometry(hub_radius=a, rim_inner_radius=b, wheel_radius=0.46, rim_width=0.135, web_thickness=h,
                       E=2.1e11, nu=nu)


def test_vanishing_hub_gives_the_clamped_plate_under_a_central_load():
    g = web(a=1e-4, b=0.4)
    k = web_edge_stiffness(0, g)[0, 0]  # rim translated with zero slope, hub clamped: relative motion
    assert k == pytest.approx(16 * math.pi * g.D / 0.4 ** 2, rel=1e-4)


@pytest.mark.parametrize("n", [0, 1])
def test_narrow_web_becomes_a_clamped_guided_beam_strip(n):
    b, L = 0.4, 1e-3
    g = web(a=b - L, b=b)
    strip = g.D / L ** 3 * np.array([[12, -6 * L], [-6 * L, 4 * L * L]]) * (2 * math.pi if n == 0 else math.pi) * (b - L / 2)
    np.testing.assert_allclose(web_edge_stiffness(n, g), strip, rtol=2e-3)  # error O(L/b)


@pytest.mark.parametrize("n, edge", [(0, (1.0, 0.0)), (0, (0.2, 1.0)), (1, (0.39, 1.0)), (1, (0.0, 1.0))])
def test_strain_energy_equals_the_work_of_the_edge_resultants(n, edge):
    g = web()
    D, nu, r = g.D, g.nu, g.rim_inner_radius
    c = web_field(n, g.hub_radius, r, *edge)
    W, Wr, Wrr = (float(c @ f[:, 0]) for f in plate_solutions(n, np.array([r])))
    dr = 1e-6
    W3 = float(c @ (plate_solutions(n, np.array([r + dr]))[2][:, 0] - plate_solutions(n, np.array([r - dr]))[2][:, 0])) / (2 * dr)
    M_r = -D * (Wrr + nu * (Wr / r - n * n * W / r ** 2))
    Q_r = -D * (W3 + Wrr / r - Wr / r ** 2 - n * n * (Wr / r ** 2 - 2 * W / r ** 3))
    V_r = Q_r - (1 - nu) * D * n * n * (Wr / r - W / r ** 2) / r  # Kirchhoff effective shear, cos(n phi) part
    work = (2 * math.pi if n == 0 else math.pi) * r * (V_r * W - M_r * Wr)  # hub edge clamped: no work there
    assert 2 * web_energy(n, g, c) == pytest.approx(work, rel=1e-7)


def test_rim_eversion_softens_the_web_and_a_thicker_web_stiffens_it():
    """The rim's cross-section rotation can only release energy (springs below those of a rigid rim, which are
    the web's edge stiffness condensed on the rigid rim motion), and a thicker web is stiffer, by less than the
    plate's h^3 because the rim's eversion then takes a larger share."""
    p = parameter_set("default")
    g = web_geometry(p)
    k = membrane_stiffness(g)
    b = g.rim_inner_radius
    rigid_rim_axial = web_edge_stiffness(0, g)[0, 0]
    rigid_rim_tilt = np.array([b, 1.0]) @ web_edge_stiffness(1, g) @ np.array([b, 1.0])
    assert 0.3 * rigid_rim_axial < k["k_axial"] < rigid_rim_axial and 0.3 * rigid_rim_tilt < k["k_theta"] < rigid_rim_tilt
    thick = membrane_stiffness(web_geometry(p | {"web_thickness_m": 0.04}))
    for key in k:
        assert 1.0 < thick[key] / k[key] < (0.04 / 0.035) ** 3
    with pytest.raises(ValueError, match="rim_inner_radius_m"):
        web_geometry(p | {"rim_inner_radius_m": 0.5})
