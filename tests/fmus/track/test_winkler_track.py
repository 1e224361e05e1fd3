"""winkler: Euler-Bernoulli rail on a continuous Winkler foundation, against closed forms.

Independent references: Hetenyi (1946) static deflection F beta/(2k) and deflection line
w(x) = (F beta/2k) e^(-beta|x|)(cos beta|x| + sin beta|x|); Fryba (1972) steady state of a load moving at
constant speed on an infinite damped beam on a Winkler foundation (residues of its Fourier integral,
cross-checked here by direct quadrature); the infinite-beam point receptance.
"""
import math

import numpy as np
import pytest
from scipy.integrate import quad

from fmus.track.winkler_model import (WinklerTrack, fryba_steady_deflection, hetenyi_deflection,
                                      infinite_beam_receptance, winkler_k_for_stiffness, winkler_parameters)

EI, M = 6.38e6, 60.2


@pytest.fixture(scope="module")
def track():
    return WinklerTrack({})


def test_default_foundation_gives_the_source_papers_stiffness(track):
    k = winkler_parameters()["foundation_stiffness_N_per_m2"]
    assert k == pytest.approx(1.608e8, rel=1e-3)  # reference sheet section 3
    assert 2 * k / track.beta == pytest.approx(2.03e8, rel=1e-12)
    assert 1 / track.beta == pytest.approx(0.631, abs=1e-3)
    assert winkler_k_for_stiffness(2.03e8, EI) == pytest.approx(k, rel=1e-12)


def test_static_deflection_and_line_match_hetenyi(track):
    """w0 = F beta / 2k under the load (0.5 %: in fact ~1e-5), and the deflection line within 0.5 % of w0 over
    +-4 m, both at nodes and between them; loads at a node and mid-element give the same stiffness."""
    F, k = 115e3, track.k
    xc = track.centre_x()
    w0 = F * track.beta / (2 * k)
    assert w0 == pytest.approx(0.567e-3, rel=2e-3)  # reference sheet: 0.567 mm under 115 kN
    for x in (xc, xc + 0.5 * track.mesh.le, xc + 0.3 * track.mesh.le):
        assert F * track.flexibility(x) == pytest.approx(w0, rel=5e-3)
        assert F * track.flexibility(x) == pytest.approx(w0, rel=2e-4)
    from scipy.linalg import solve

    xl = xc + 0.4 * track.mesh.le
    dofs, N, _ = track.mesh.interpolation([xl])
    f = np.zeros(track.K.shape[0])
    f[dofs[0]] = N[0] * F
    u = solve(track.K, f, assume_a="pos")
    xe = xl + np.linspace(-4, 4, 161)
    xe = xe[np.abs(xe - xl) > track.mesh.le]  # outside the loaded element (there: + internal compliance)
    de, Ne, _ = track.mesh.interpolation(xe)
    w = np.einsum("ij,ij->i", Ne, u[de])
    assert np.abs(w - hetenyi_deflection(xe - xl, F, k, EI)).max() < 5e-3 * w0
    # the modal model's static state reproduces it under the wheel
    x = np.array([xl, xl, xl - 1.8, xl - 1.8])
    track.initialize(x, np.array([F, F, 0.0, 0.0]))
    z, _ = track.rail(track.state["x"], x)
    assert z[0] == pytest.approx(w0, rel=5e-3)
    assert z[2] == pytest.approx(hetenyi_deflection(1.8, F, k, EI), abs=5e-3 * w0)


def test_fryba_closed_form_by_quadrature():
    """The residue form of the moving-load steady state equals the Fourier integral done numerically."""
    k, c = winkler_parameters()["foundation_stiffness_N_per_m2"], 1e5
    for v in (16.67, 400.0):
        def P(kap):
            return EI * kap**4 - M * v * v * kap**2 - 1j * c * v * kap + k
        re = quad(lambda s: (1 / P(s)).real, -np.inf, np.inf, limit=400)[0] / (2 * math.pi)
        assert fryba_steady_deflection(1.0, v, k, c, EI, M) == pytest.approx(re, rel=1e-6)
    assert fryba_steady_deflection(1.0, 1e-3, k, c, EI, M) == pytest.approx(hetenyi_deflection(0, 1.0, k, EI), rel=1e-6)


@pytest.mark.parametrize("v", [16.6667, 400.0])
def test_moving_load_amplification_matches_fryba(v):
    """A load moving along the FE/modal rail settles on Fryba's steady state within 0.5 % (amplification
    1.00005 at 60 km/h, 1.022 at 400 m/s; v_cr = (4kEI/m^2)^(1/4) ~ 1030 m/s)."""
    p = winkler_parameters()
    k, c = p["foundation_stiffness_N_per_m2"], p["foundation_damping_N_s_per_m2"]
    track = WinklerTrack({"track_start_x_m": 0.0, "track_length_m": 30.0, "rail_loss_factor": 0.0})
    F = np.array([1e5, 0.0, 0.0, 0.0])
    dist = 6.0  # m of travel; the start transient (static start) decays within ~1 m
    x0 = np.array([12.0, 12.0, 10.2, 10.2])
    h = min(2e-4, 0.01 / v)
    n = int(round(dist / (v * h)))
    track.initialize(x0, F)
    x = x0
    zs = []
    for j in range(n):
        x1 = x0 + v * (j + 1) * h
        track.advance(j * h, h, x, x1, F, F)
        x = x1
        zs.append(track.rail(track.state["x"], x)[0][0])
    steady = fryba_steady_deflection(1e5, v, k, c, EI, M)
    static = hetenyi_deflection(0.0, 1e5, k, EI)
    assert np.mean(zs[-20:]) == pytest.approx(steady, rel=5e-3)
    if v > 100:
        assert steady / static == pytest.approx(1.022, abs=2e-3)
        assert np.mean(zs[-20:]) / static > 1.015  # the amplification itself is resolved


def test_point_receptance_matches_the_infinite_beam(track):
    """Full FE and modal (3 kHz cut-off + residual flexibility) point receptance vs the closed form of the
    infinite damped beam, 10-2000 Hz."""
    p = winkler_parameters()
    f = np.geomspace(10, 2000, 80)
    x = track.centre_x() + 0.3
    exact = infinite_beam_receptance(f, EI, M, p["foundation_stiffness_N_per_m2"], p["foundation_damping_N_s_per_m2"],
                                     p["rail_loss_factor"], p["rail_loss_reference_frequency_Hz"])
    full = track.receptance(x, f)
    assert np.abs(full / exact - 1).max() < 2e-3
    modal = track.receptance(x, f, method="modal")
    assert np.abs(modal / exact - 1)[f <= 1000].max() < 0.01
    assert np.abs(modal / exact - 1).max() < 0.06
