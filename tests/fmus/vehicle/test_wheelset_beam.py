"""FE rotating shaft (fmus.vehicle.wheelset_beam) against independent references.

References: Euler-Bernoulli free-free beam frequencies omega = (beta L)^2 sqrt(EI / (rho A L^4)) with
beta L = 4.7300, 7.8532, 10.9956 (e.g. Blevins, Formulas for natural frequency and mode shape,
table 8-1); free-free uniform torsion f_n = n sqrt(G/rho) / (2L); rigid-rotor nutation
omega_n = (I_p / I_d) |omega_s| of a free spinning rigid body (Euler's equations, small tilts).
"""
import numpy as np
import pytest
from scipy.linalg import eig, eigh

from fmus.vehicle.wheelset_beam import (
    PHI, Material, Ring, ShaftSegment, assemble_wheelset, bending_element, uniform_free_free_frequencies,
)


STEEL = Material(E=2.1e11, nu=0.3, rho=7850.0)
BETA_L = np.array([4.7300407449, 7.8532046241, 10.9956078380])
L, D = 2.2, 0.17


def analytic_bending_Hz():
    EI = STEEL.E * np.pi * D ** 4 / 64
    rho_A = STEEL.rho * np.pi * D ** 2 / 4
    return BETA_L ** 2 / (2 * np.pi * L ** 2) * np.sqrt(EI / rho_A)


def test_free_free_bending_matches_euler_bernoulli():
    f = uniform_free_free_frequencies(L, D, STEEL, n_elements=32)
    np.testing.assert_allclose(f, analytic_bending_Hz(), rtol=2e-5)


def test_bending_converges_with_fourth_order():
    """Hermite cubics: eigenvalue error O(h^4); the observed order from a log-log fit over four meshes."""
    ref = analytic_bending_Hz()
    ns = np.array([8, 16, 32, 64])
    err = np.array([np.abs(uniform_free_free_frequencies(L, D, STEEL, n) - ref) / ref for n in ns])
    for mode in range(3):
        order = -np.polyfit(np.log(ns), np.log(err[:, mode]), 1)[0]
        assert 3.7 < order < 4.3, (mode, order, err[:, mode])


def test_free_free_torsion_matches_wave_solution_with_second_order():
    ref = np.array([1, 2, 3]) * np.sqrt(STEEL.G / STEEL.rho) / (2 * L)
    errs = []
    for n in (8, 16, 32, 64):
        nodes = np.linspace(0, L, n + 1)
        fe = assemble_wheelset(nodes, [ShaftSegment(0, L, D)], STEEL, [])
        it = [fe.node_dof(j, PHI) for j in range(n + 1)]
        f = np.sqrt(np.maximum(eigh(fe.K[np.ix_(it, it)], fe.M[np.ix_(it, it)], eigvals_only=True), 0)) / (2 * np.pi)
        errs.append(np.abs(f[1:4] - ref) / ref)
    errs = np.array(errs)
    assert errs[-1].max() < 1e-3
    order = -np.polyfit(np.log([8, 16, 32, 64]), np.log(errs[:, 0]), 1)[0]
    assert 1.9 < order < 2.1


def test_element_matrices_are_symmetric_with_rigid_body_null_space():
    K, M, P = bending_element(0.3, 2.0e6, 150.0)
    for A in (K, M, P):
        np.testing.assert_allclose(A, A.T, atol=0)
    for rigid in ([1, 0, 1, 0], [0, 1, 0.3, 1]):  # translation, rotation (w = y)
        np.testing.assert_allclose(K @ rigid, 0, atol=1e-6)
    assert np.sum(M[np.ix_([0, 2], [0, 2])]) == pytest.approx(150.0 * 0.3)  # total mass of a translation
    assert np.array([0, 1, 0.3, 1]) @ P @ np.array([0, 1, 0.3, 1]) == pytest.approx(0.3)  # int (w')^2 = L


def _wheelset(spin_rings=True):
    nodes = np.linspace(-1.1, 1.1, 23)
    rings = [Ring(y_hub=s * 0.7, mass=270, I_diametral=22, I_polar=44, k_theta=1.7e7, k_axial=9e8,
                  hub_mass=90, hub_I_diametral=1.5, hub_I_polar=2.6) for s in (1, -1)]
    return assemble_wheelset(nodes, [ShaftSegment(-1.1, 1.1, D)], STEEL, rings)


def test_gyroscopic_and_circulatory_matrices_are_skew():
    fe = _wheelset()
    np.testing.assert_allclose(fe.G1, -fe.G1.T, atol=1e-12)
    np.testing.assert_allclose(fe.KR, -fe.KR.T, atol=1e-3)
    np.testing.assert_allclose(fe.M, fe.M.T, atol=0)
    np.testing.assert_allclose(fe.K, fe.K.T, atol=0)


def test_free_spinning_wheelset_nutates_at_Ip_over_Id_times_spin():
    """A free rigid rotor spinning at omega_s nutates at (I_p/I_d)|omega_s|; the elastic modes are far above."""
    fe = _wheelset()
    omega_s = -60.0
    n = fe.n
    # rigid tilt about x (uz = y, uz' = 1, rings tilt) and spin (phi = 1) shapes give I_d and I_p
    tilt = np.zeros(n)
    for j, y in enumerate(fe.nodes):
        tilt[fe.node_dof(j, 2)], tilt[fe.node_dof(j, 3)] = y, 1.0
    for _, itx, _ in fe.ring_dofs:
        tilt[itx] = 1.0
    spin = np.zeros(n)
    spin[[fe.node_dof(j, PHI) for j in range(len(fe.nodes))]] = 1.0
    I_d, I_p = tilt @ fe.M @ tilt, spin @ fe.M @ spin
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(fe.M, fe.K), -np.linalg.solve(fe.M, omega_s * fe.G1)]])
    lam = eig(A, right=False)
    f_low = np.sort(np.abs(lam.imag[(np.abs(lam) > 1e-3) & (np.abs(lam.imag) < 2 * np.pi * 50)]))
    assert f_low.size >= 1
    np.testing.assert_allclose(f_low[-1], I_p / I_d * abs(omega_s), rtol=5e-3)
    # gyroscopic splitting of the first bending pair into backward and forward whirl
    w0 = np.sort(np.sqrt(np.abs(eigh(fe.K, fe.M, eigvals_only=True))))[7]
    near = np.sort(np.abs(lam.imag[np.abs(np.abs(lam.imag) - w0) < 0.2 * w0]))
    assert near[-1] - near[0] > 1e-3 * w0


def test_gyroscopic_moment_sign_follows_euler_equation():
    """Euler: H = I_p omega_s e_axis with e_axis = e_y + theta x e_y; a roll rate r about +x turns it at
    dH/dt = r e_x x H = I_p omega_s r e_z, so the yaw equation reads I_d theta_z'' + I_p omega_s theta_x' = M_z
    (and the roll equation I_d theta_x'' - I_p omega_s theta_z' = M_x) for the whole wheelset."""
    fe = _wheelset()
    omega_s, r = -36.2, 0.01
    roll, yaw, spin = np.zeros(fe.n), np.zeros(fe.n), np.zeros(fe.n)
    for j, y in enumerate(fe.nodes):
        roll[fe.node_dof(j, 2)], roll[fe.node_dof(j, 3)] = y, 1.0  # theta_x = uz' = 1, uz = y
        yaw[fe.node_dof(j, 0)], yaw[fe.node_dof(j, 1)] = -y, -1.0  # theta_z = -ux' = 1, ux = -y
        spin[fe.node_dof(j, PHI)] = 1.0
    for _, itx, itz in fe.ring_dofs:
        roll[itx], yaw[itz] = 1.0, 1.0
    I_p = spin @ fe.M @ spin
    assert yaw @ (omega_s * fe.G1) @ (r * roll) == pytest.approx(I_p * omega_s * r, rel=1e-12)
    assert roll @ (omega_s * fe.G1) @ (r * yaw) == pytest.approx(-I_p * omega_s * r, rel=1e-12)


def timoshenko_simply_supported_Hz(n, L, d, material):
    """Lower root of (rho A w^2 - kGA k^2)(rho I w^2 - EI k^2 - kGA) = (kGA k)^2, k = n pi / L
    (Timoshenko's equations with w = W sin kx, psi = Psi cos kx; e.g. Han, Benaroya & Wei, JSV 225, 1999)."""
    from fmus.vehicle.wheelset_beam import shear_coefficient

    A, I = np.pi * d ** 2 / 4, np.pi * d ** 4 / 64
    kGA, EI, rA, rI = shear_coefficient(material.nu) * material.G * A, material.E * I, material.rho * A, material.rho * I
    k = n * np.pi / L
    a, b = rA * rI, -(rA * (EI * k * k + kGA) + kGA * k * k * rI)
    c = kGA * k * k * (EI * k * k + kGA) - (kGA * k) ** 2
    return np.sqrt((-b - np.sqrt(b * b - 4 * a * c)) / (2 * a)) / (2 * np.pi)


def test_timoshenko_elements_converge_to_the_analytic_simply_supported_beam():
    """A stocky 1 m x 0.17 m shaft, where shear lowers the 3rd frequency by 20 % against Euler-Bernoulli."""
    Ls = 1.0
    ref = np.array([timoshenko_simply_supported_Hz(n, Ls, D, STEEL) for n in (1, 2, 3)])
    ns = np.array([8, 16, 32, 64])
    errs = []
    for n in ns:
        nodes = np.linspace(0, Ls, n + 1)
        fe = assemble_wheelset(nodes, [ShaftSegment(0, Ls, D)], STEEL, [], shear_deformation=True)
        iz = [fe.node_dof(j, c) for j in range(n + 1) for c in (2, 3) if not (c == 2 and j in (0, n))]
        f = np.sqrt(eigh(fe.K[np.ix_(iz, iz)], fe.M[np.ix_(iz, iz)], eigvals_only=True)[:3]) / (2 * np.pi)
        errs.append(np.abs(f - ref) / ref)
    errs = np.array(errs)
    assert errs[-1].max() < 3e-4
    for mode in range(3):
        order = -np.polyfit(np.log(ns), np.log(errs[:, mode]), 1)[0]
        assert 1.9 < order < 2.2, (mode, order)
    # vanishing shear flexibility gives back the Euler-Bernoulli element
    for A_, B_ in zip(bending_element(0.2, 3e6, 100.0, kGA=1e30), bending_element(0.2, 3e6, 100.0)):
        np.testing.assert_allclose(A_, B_, rtol=1e-12, atol=1e-9)
