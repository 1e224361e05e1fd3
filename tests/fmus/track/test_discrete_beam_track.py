"""discrete_beam: Timoshenko rail on discrete supports, modal with static correction.

Independent references named in each test: the Timoshenko strain energy of the element's own
shape functions; Roark's clamped-clamped beam deflections; the source paper's 2.03e8 N/m over a
sleeper (reference sheet section 3); the closed-form simply supported Timoshenko span for the
pinned-pinned frequency; the full (untruncated) FE static solution; finite differences.
"""
import math

import numpy as np
import pytest

from fmus.fmu_runtime import copy_state
from fmus.track.discrete_beam_model import DiscreteBeamTrack, discrete_beam_parameters, pinned_pinned_frequency
from fmus.track.modal_beam_model import (BeamMesh, BeamSection, clamped_compliance, element_stiffness, shape_theta,
                                         shape_w, shape_w_dx)

UIC60 = BeamSection(6.38e6, 2.5e8, 60.2, 0.2385)
SHORT = {"n_bays": 40, "track_start_x_m": -3.0}  # 40 bays, centre sleeper at x = 9 m
STATIC_ONLY = {"cutoff_frequency_Hz": 100.0, "static_correction": False}  # the full-FE statics need no modes


@pytest.fixture(scope="module")
def track():
    return DiscreteBeamTrack({})


def test_element_stiffness_is_the_timoshenko_energy_of_its_shape_functions():
    """K = int EI theta'^T theta' + kGA (w' - theta)^T (w' - theta) dx for the interdependent shape functions."""
    L = 0.075
    P = UIC60.phi(L)
    g, wg = np.polynomial.legendre.leggauss(8)
    xi, w = 0.5 * (g + 1), 0.5 * L * wg
    h = 1e-6
    dth = (shape_theta(xi + h, L, P) - shape_theta(xi - h, L, P)) / (2 * h * L)
    gam = shape_w_dx(xi, L, P) - shape_theta(xi, L, P)
    K = UIC60.EI * np.einsum("g,gi,gj->ij", w, dth, dth) + UIC60.kGA * np.einsum("g,gi,gj->ij", w, gam, gam)
    Ke = element_stiffness(UIC60, L)
    assert np.allclose(K, Ke, rtol=1e-7, atol=1e-7 * np.abs(Ke).max())
    # the shear strain is constant along the element (exact static solution without interior load)
    assert np.allclose(gam, gam[0], atol=1e-9)
    # Euler-Bernoulli limit: theta = w'
    assert np.allclose(shape_theta(xi, L, 0.0), shape_w_dx(xi, L, 0.0), atol=1e-12)


def test_element_internal_compliance_limits_match_clamped_beam_closed_forms():
    """Roark: clamped-clamped bending F a^3 b^3 / (3 EI L^3); a pure shear beam F a b / (kGA L)."""
    L, a = 0.15, np.array([0.02, 0.05, 0.075, 0.11])
    b = L - a
    bending = clamped_compliance(BeamSection(UIC60.EI, math.inf, 1, 0), L, a)
    assert bending == pytest.approx(a**3 * b**3 / (3 * UIC60.EI * L**3), rel=1e-10)
    shear = clamped_compliance(BeamSection(1e6 * UIC60.EI, UIC60.kGA, 1, 0), L, a)
    assert shear == pytest.approx(a * b / (UIC60.kGA * L), rel=1e-5)
    assert clamped_compliance(UIC60, L, [0.0, L]) == pytest.approx([0.0, 0.0])


def test_static_stiffness_over_a_sleeper_is_the_source_papers_2_03e8(track):
    """Source paper: average vertical static stiffness 2.03e8 N/m; defaults = reference sheet set T1."""
    K = track.static_stiffness(track.centre_sleeper_x())
    assert K == pytest.approx(2.03e8, rel=0.02)
    assert K == pytest.approx(2.029e8, rel=1e-3)  # measured value quoted in docs/track_models.md
    assert discrete_beam_parameters()["n_bays"] >= 40


def test_static_stiffness_along_a_bay_is_mesh_independent():
    """The trap of the reference sheet: with the element-internal compliance the stiffness under a wheel at
    any point of a bay is the same on meshes of 2, 3, 4 and 8 elements per bay (to 0.1 %, in fact 1e-9);
    the nodal interpolation alone would change it by several per cent between meshes."""
    offsets = np.linspace(0.0, 0.6, 13)
    curves, naive = [], []
    for epb in (2, 3, 4, 8):
        m = DiscreteBeamTrack(SHORT | {"elements_per_bay": epb, **STATIC_ONLY})
        xs = m.centre_sleeper_x()
        curves.append([m.static_stiffness(xs + d) for d in offsets])
        naive.append([1 / (1 / m.static_stiffness(xs + d) - m.mesh.internal_compliance([xs + d])[0]) for d in offsets])
    curves, naive = np.array(curves), np.array(naive)
    spread = (curves.max(axis=0) - curves.min(axis=0)) / curves.min(axis=0)
    assert spread.max() < 1e-3
    assert spread.max() < 1e-9
    naive_spread = (naive.max(axis=0) - naive.min(axis=0)) / naive.min(axis=0)
    assert naive_spread.max() > 0.02


def test_modal_static_response_with_correction_equals_the_full_fe(track):
    """Static equilibrium of the modal model (truncated modes + residual flexibility + internal compliance)
    equals the untruncated FE under two loads on one rail; without the correction it is several % off."""
    xs = track.centre_sleeper_x()
    x = np.array([xs + 0.17, xs + 0.17, xs - 1.63, xs - 1.63])
    F = np.array([115e3, 0.0, 100e3, 0.0])
    track.initialize(x, F)
    z, vz = track.rail(track.state["x"], x)
    from scipy.linalg import solve

    dofs, N, _ = track.mesh.interpolation(x[[0, 2]])
    f = np.zeros(track.K.shape[0])
    for k, Fk in zip(range(2), F[[0, 2]]):
        f[dofs[k]] += N[k] * Fk
    u = solve(track.K, f, assume_a="pos")
    exact = np.array([N[k] @ u[dofs[k]] for k in range(2)]) + track.mesh.internal_compliance(x[[0, 2]]) * F[[0, 2]]
    assert z[[0, 2]] == pytest.approx(exact, rel=1e-9)
    assert np.abs(vz).max() < 1e-10  # at rest (round-off of the complex modal read-out)
    assert z[[1, 3]] == pytest.approx([0.0, 0.0], abs=1e-15)  # the left rail is unloaded
    modal_only = z[[0, 2]] - track.correction(x, F)[[0, 2]]
    assert np.all(np.abs(modal_only / exact - 1) > 0.02)


def test_pinned_pinned_frequency_matches_the_simply_supported_timoshenko_span(track):
    """Closed form: simply supported Timoshenko span of length l_s (wavenumber pi/l_s). The FE span converges
    to it at second order; the model's mid-span receptance peaks within 0.5 % of it."""
    from scipy.linalg import eigh

    from fmus.track.receptance import compute_receptance

    f_pp = pinned_pinned_frequency(UIC60.EI, UIC60.kGA, UIC60.rhoA, UIC60.rhoI, 0.6)
    assert f_pp == pytest.approx(1069.13, abs=0.05)
    # Euler-Bernoulli limit of the closed form: (pi/l)^2 sqrt(EI/m) / 2pi
    assert pinned_pinned_frequency(UIC60.EI, 1e20, UIC60.rhoA, 1e-12, 0.6) == pytest.approx(
        (math.pi / 0.6) ** 2 * math.sqrt(UIC60.EI / UIC60.rhoA) / (2 * math.pi), rel=1e-9)
    errors = []
    for ne in (2, 4, 8):
        mesh = BeamMesh(0.0, 0.6 / ne, ne, UIC60)
        K, M = mesh.assemble_beam()
        keep = [i for i in range(mesh.n_dof) if i not in (0, mesh.n_dof - 2)]
        w2 = eigh(K[np.ix_(keep, keep)], M[np.ix_(keep, keep)], eigvals_only=True)[0]
        errors.append(math.sqrt(w2) / (2 * math.pi) / f_pp - 1)
    order = np.polyfit(np.log([2, 4, 8]), np.log(errors), 1)[0]
    assert errors[-1] < 3e-3 and order < -1.8
    r = compute_receptance("discrete_beam", "midspan", 900, 1300, 300, model=track)
    pp = dict(r.resonances)["pinned_pinned"]
    assert pp == pytest.approx(f_pp, rel=5e-3)


def test_large_and_small_steps_agree_and_stay_bounded(track):
    """Exact modal integration: macro steps 1e-5 and 2e-4 s give the same response under moving, varying loads
    (differences well below 1 % of the dynamic range), and no growth."""
    v, T = 16.6667, 0.02

    def run(h):
        n = int(round(T / h))
        x0 = np.array([0.0, 0.0, -1.8, -1.8])

        def F(t):
            return 115e3 + 10e3 * np.sin(2 * math.pi * 150 * t + np.arange(4))

        track.initialize(x0, F(0.0))
        out, x = [], x0
        for k in range(n):
            x1 = x0 + v * (k + 1) * h
            track.advance(k * h, h, x, x1, F(k * h), F((k + 1) * h))
            x = x1
            out.append(track.rail(track.state["x"], x)[0])
        return np.array(out)

    fine, coarse = run(1e-5), run(2e-4)
    fine_at_coarse = fine[19::20]
    dyn = np.ptp(fine, axis=0).max()
    assert dyn > 5e-6
    assert np.abs(coarse - fine_at_coarse).max() < 0.01 * dyn
    assert np.all(np.abs(fine) < 2e-3)


def test_rail_velocity_is_the_rate_of_the_displacement_under_the_moving_wheel(track):
    """vz = dz/dt along the moving wheel (material rate + convective change over the step + correction rate),
    checked against backward differences of z: within 2 % of the peak rate at h = 2e-5 s, including the
    crossings of element nodes and sleepers where dz/dx jumps (Timoshenko shear at the supports)."""
    h, v = 2e-5, 16.6667
    x0 = np.array([0.0, 0.0, -1.8, -1.8])
    F = np.full(4, 115e3)
    track.initialize(x0, F)
    Z, V, x = [], [], x0
    for k in range(1500):
        x1 = x0 + v * (k + 1) * h
        track.advance(k * h, h, x, x1, F, F)
        x = x1
        z, vz = track.rail(track.state["x"], x)
        Z.append(z[[0, 2]])
        V.append(vz[[0, 2]])
    Z, V = np.array(Z), np.array(V)
    backward = (Z[1:] - Z[:-1]) / h
    assert np.abs(V).max() > 4e-3  # sleeper passing under 115 kN at 60 km/h: a few mm/s
    assert np.abs(backward - V[1:])[50:].max() < 0.02 * np.abs(V).max()


def test_model_state_is_complete_for_rollback(track):
    """Restoring a copy of model.state (what the FMU saves) reproduces the following steps bit for bit."""
    x0 = np.array([1.0, 1.0, -0.8, -0.8])
    F = np.full(4, 110e3)
    track.initialize(x0, F)
    for k in range(5):
        track.advance(k * 1e-4, 1e-4, x0 + k * 1e-3, x0 + (k + 1) * 1e-3, F, F * 1.01)
    saved = copy_state(track.state)

    def steps():
        out = []
        for k in range(5, 10):
            track.advance(k * 1e-4, 1e-4, x0 + k * 1e-3, x0 + (k + 1) * 1e-3, F * (1 + 0.01 * k), F * (1 + 0.01 * k + 0.01))
            out.append(np.concatenate(track.rail(track.state["x"], x0 + (k + 1) * 1e-3)))
        return np.array(out)

    first = steps()
    track.state = copy_state(saved)
    assert np.array_equal(first, steps())


def test_track_ends_leave_the_receptance_along_20_m_of_travel_unchanged(track):
    """No spurious end effects: at the outermost wheel positions of 20 m of travel (x = -1.8 m and 20 m) the
    point receptance equals that of a 100-bay rail within 0.5 % up to 900 Hz (and 7 % around the
    lightly damped pinned-pinned band edge)."""
    coarse = {"elements_per_bay": 4, **STATIC_ONLY}  # the full FE receptance needs no modes
    default = DiscreteBeamTrack(coarse)
    long = DiscreteBeamTrack({"n_bays": 100, "track_start_x_m": -21.0, **coarse})
    f = np.geomspace(10, 2000, 120)
    for x in (-1.8, 20.0):
        e = np.abs(np.abs(default.receptance(x, f)) / np.abs(long.receptance(x, f)) - 1)
        assert e[f < 900].max() < 5e-3
        assert e.max() < 0.07


def test_off_track_wheel_and_bad_parameters_are_refused(track):
    with pytest.raises(ValueError, match="outside the modelled rail"):
        track.initialize(np.array([30.0, 30.0, 28.2, 28.2]), np.full(4, 1e5))
    with pytest.raises(ValueError, match="n_bays"):
        DiscreteBeamTrack({"n_bays": 0})


def test_diagonal_modal_step_equals_van_loans_first_order_hold_exponential():
    """Independent reference: the real augmented-matrix exponential of fmus.lti_integrator for
    [q, q']' = A [q, q'] + B p(t), p linear across the step; the complex diagonal step agrees to 1e-9."""
    from fmus.lti_integrator import FirstOrderHoldIntegrator

    m = DiscreteBeamTrack(SHORT | {"cutoff_frequency_Hz": 1500.0, "elements_per_bay": 4})
    ref = FirstOrderHoldIntegrator(m.A, m.B)
    x0 = np.array([8.0, 8.1, 6.2, 6.3])
    F0 = np.array([115e3, 90e3, 120e3, 100e3])
    m.initialize(x0, F0)
    y = m.modal_coordinates(m.state["x"])
    for h in (1e-5, 2e-4):
        for k in range(3):
            xa, xb = x0 + 0.01 * k, x0 + 0.01 * (k + 1)
            Fa, Fb = F0 * (1 + 0.05 * k), F0 * (1 + 0.05 * (k + 1))
            pa, pb = m.generalized_forces(xa, Fa), m.generalized_forces(xb, Fb)
            y = np.stack([ref.step(y[r], pa[r], pb[r], h) for r in range(2)])
            m.advance(0.0, h, xa, xb, Fa, Fb)
            got = m.modal_coordinates(m.state["x"])
            assert np.abs(got - y).max() < 1e-9 * np.abs(y).max()
        x0 = xb
        F0 = Fb
