"""Creep forces at four wheels: creepages from kinematics, dispatch to the laws, no force without contact."""
import numpy as np
import pytest

from contact_model.creep_linear import kalker_linear
from contact_model.fastsim import fastsim
from contact_model.hertz import HertzGeometry, hertz_contact
from contact_model.tangential_contact import TangentialContact

C = hertz_contact(HertzGeometry(), 115e3)
A, B, N = np.full(4, C.a), np.full(4, C.b), np.full(4, 115e3)


def test_creepages_and_forces_follow_the_law():
    t = TangentialContact("fastsim", 0.3, 210e9, 0.3, C.a / C.b)
    V = np.full(4, 20.0)
    res = t.evaluate(A, B, N, vx_slip=np.array([0.02, 0, -0.02, 0]), vy=np.array([0, 0.01, 0, 0]),
                     omega_z=np.zeros(4), V=V)
    assert res.xi == pytest.approx([1e-3, 0, -1e-3, 0])
    assert res.eta == pytest.approx([0, 5e-4, 0, 0])
    ref = fastsim(C.a, C.b, 115e3, 1e-3, 0.0, 0.0, 210e9 / 2.6, 0.3, 0.3)
    assert res.Fx[0] == pytest.approx(ref.Fx, rel=1e-12)
    assert res.Fx[2] == pytest.approx(-ref.Fx, rel=1e-12)  # odd in the creepage
    assert res.Fx[3] == 0 and res.Fy[3] == 0 and res.adhesion[3] == 1.0  # rolling freely


def test_small_creepage_matches_kalker_linear_theory():
    t = TangentialContact("linear", 0.3, 210e9, 0.3, C.a / C.b)
    res = t.evaluate(A, B, N, np.full(4, 1e-4 * 20), np.zeros(4), np.zeros(4), np.full(4, 20.0))
    ref = kalker_linear(C.a, C.b, 115e3, 1e-4, 0.0, 0.0, 210e9 / 2.6, 0.3)
    assert res.Fx == pytest.approx(np.full(4, ref.Fx), rel=1e-12)


def test_no_tangential_force_out_of_contact_or_at_standstill():
    t = TangentialContact("she", 0.3, 210e9, 0.3, C.a / C.b)
    res = t.evaluate(A, B, np.array([0.0, 1e5, 1e5, 1e5]), np.full(4, 0.4), np.zeros(4), np.zeros(4),
                     np.array([20.0, 0.0, 20.0, 20.0]))
    assert res.Fx[0] == 0 and res.adhesion[0] == 0  # no normal force
    assert res.Fx[1] == 0 and res.xi[1] == 0  # V = 0: creepage undefined, no force
    assert abs(res.Fx[2]) == pytest.approx(0.3 * 1e5, rel=1e-6)  # xi = 0.02: saturated


def test_bad_law():
    with pytest.raises(ValueError, match="creep law must be one of"):
        TangentialContact("polach", 0.3, 210e9, 0.3, 1.3)
