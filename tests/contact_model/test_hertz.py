"""Hertz point contact against closed forms (Johnson, Contact Mechanics, 1985, §4.2)."""
import math

import pytest

from contact_model.hertz import HertzGeometry, hertz_constant, hertz_contact


def test_sphere_on_flat_matches_closed_form():
    # Johnson eq. 4.22-4.23: a^3 = 3PR/(4E*), P = (4/3) E* sqrt(R) delta^1.5
    R, P = 0.02, 1000.0
    g = HertzGeometry(wheel_radius_x=R, wheel_radius_y=R, rail_radius_x=math.inf, rail_radius_y=math.inf)
    c = hertz_contact(g, P)
    Es = g.E_star
    assert c.a == pytest.approx((3 * P * R / (4 * Es)) ** (1 / 3), rel=1e-12)
    assert c.b == pytest.approx(c.a, rel=1e-12)
    assert c.C_H == pytest.approx(4 / 3 * Es * math.sqrt(R), rel=1e-10)
    assert c.p0 == pytest.approx(3 * P / (2 * math.pi * c.a**2), rel=1e-12)


@pytest.mark.parametrize("load, a, b, p0, approach, stiffness", [
    (115e3, 7.50e-3, 5.64e-3, 1.30e9, 114e-6, 1.51e9),   # reference sheet section 5 [calc]
    (57.5e3, 5.96e-3, 4.48e-3, 1.03e9, 72e-6, 1.20e9),
])
def test_railway_case_matches_reference_sheet(load, a, b, p0, approach, stiffness):
    c = hertz_contact(HertzGeometry(), load)  # wheel 0.46 m, rail crown 0.30 m, steel
    assert c.a == pytest.approx(a, rel=5e-3)
    assert c.b == pytest.approx(b, rel=5e-3)
    assert c.p0 == pytest.approx(p0, rel=5e-3)
    assert c.approach == pytest.approx(approach, rel=1e-2)
    assert c.C_H == pytest.approx(9.41e10, rel=2e-3)
    assert c.stiffness == pytest.approx(stiffness, rel=5e-3)


def test_hertz_constant_is_load_independent_and_consistent():
    g = HertzGeometry()
    for P in (1e3, 5e4, 2e5):
        c = hertz_contact(g, P)
        assert c.C_H * c.approach**1.5 == pytest.approx(P, rel=1e-12)
        assert c.C_H == pytest.approx(hertz_constant(g), rel=1e-9)


def test_major_axis_follows_smaller_curvature():
    # rail crown 0.30 m is more curved than the 0.46 m wheel: the patch is longer along the rail
    c = hertz_contact(HertzGeometry(), 1e5)
    assert c.a > c.b
    swapped = hertz_contact(HertzGeometry(wheel_radius_x=0.2), 1e5)
    assert swapped.a < swapped.b


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="load"):
        hertz_contact(HertzGeometry(), -1.0)
    with pytest.raises(ValueError, match="rail_radius_y"):
        HertzGeometry(rail_radius_y=0.0)
