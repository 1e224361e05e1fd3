"""Wheelset unbalance (static and couple, per wheel) as rotating loads in the flexible bogie.

References: the closed-form synchronous whirl of a uniform free-free Rayleigh shaft carrying a rigid
disc (exact solution of EI W'''' - rho (I - J) Omega^2 W'' ... of the continuous rotor in forward
synchronous whirl, cosh/sinh/cos/sin on each side of the disc, the disc's mass and gyroscopic
inertia I_d - I_p in the jump conditions; derived here from Euler's equations of the spinning
sections, independently of the FE matrices); the exact periodic solution x_p = Re(X e^{i omega t}),
X = (i omega - A)^-1 B_u, of the reduced bogie's linear ODE; the unreduced bogie FE solved in the
frequency domain.
"""
import numpy as np
import pytest

from fmus.vehicle.flexible_bogie_model import FlexibleBogie, parameter_set
from fmus.vehicle.wheelset_beam import (
    UX,
    UZ,
    Material,
    Ring,
    ShaftSegment,
    assemble_wheelset,
)

STEEL = Material(E=2.1e11, nu=0.3, rho=7850.0)
L, D, Y_DISC = 2.2, 0.17, 1.83
DISC = {"m": 357.0, "I_d": 23.6, "I_p": 46.5}  # a wheel's mass and inertias (kg, kg m^2)


def closed_form_whirl(Omega, whirl=1):
    """Unit-force and unit-moment shapes (W_F, W_M: y -> complex amplitude per unit complex load) of the free-free
    uniform Rayleigh shaft with a rigid disc at Y_DISC, whirling at Omega in the sense of the spin (whirl = +1,
    forward) or against it (-1). Complex displacement w = u_x + i u_z, slope w', load F_x + i F_z, moment
    -M_z + i M_x; spinning sections and disc act with the rotary inertias (I_d - whirl I_p) Omega^2."""
    A, I = np.pi * D ** 2 / 4, np.pi * D ** 4 / 64
    EI, rA, rI_eff = STEEL.E * I, STEEL.rho * A, STEEL.rho * (I - whirl * 2 * I)
    W2 = Omega ** 2
    a, b = -rI_eff * W2 / EI, rA * W2 / EI  # EI W'''' + rI_eff W2 W'' - rA W2 W = 0 -> l^4 - a l^2 - b = 0
    l1, k2 = np.sqrt((a + np.sqrt(a * a + 4 * b)) / 2), np.sqrt((-a + np.sqrt(a * a + 4 * b)) / 2)

    def basis(s):  # rows: W, W', W'', W''' of [cosh, sinh, cos, sin] at local coordinate s
        ch, sh, c, sn = np.cosh(l1 * s), np.sinh(l1 * s), np.cos(k2 * s), np.sin(k2 * s)
        return np.array([[ch, sh, c, sn], [l1 * sh, l1 * ch, -k2 * sn, k2 * c],
                         [l1 ** 2 * ch, l1 ** 2 * sh, -k2 ** 2 * c, -k2 ** 2 * sn],
                         [l1 ** 3 * sh, l1 ** 3 * ch, k2 ** 3 * sn, -k2 ** 3 * c]])

    def end_rows(B):  # bending moment and shear-like force EI W''' + rI_eff W2 W' vanish at a free end
        return np.array([EI * B[2], EI * B[3] + rI_eff * W2 * B[1]])

    B1_0, B1_d, B2_d, B2_L = basis(0.0), basis(Y_DISC), basis(0.0), basis(L - Y_DISC)
    Z = np.zeros(4)
    S1, S2 = EI * B1_d[3] + rI_eff * W2 * B1_d[1], EI * B2_d[3] + rI_eff * W2 * B2_d[1]
    rows = [*[np.concatenate([r, Z]) for r in end_rows(B1_0)], *[np.concatenate([Z, r]) for r in end_rows(B2_L)],
            np.concatenate([B1_d[0], -B2_d[0]]), np.concatenate([B1_d[1], -B2_d[1]]),
            np.concatenate([-S1 - W2 * DISC["m"] * B1_d[0], S2]),  # = F: shear jump, disc's centrifugal inertia
            np.concatenate([EI * B1_d[2] - W2 * (DISC["I_d"] - whirl * DISC["I_p"]) * B1_d[1], -EI * B2_d[2]])]  # = mu
    M = np.array(rows)
    cF, cM = np.linalg.solve(M, [0, 0, 0, 0, 0, 0, 1, 0]), np.linalg.solve(M, [0, 0, 0, 0, 0, 0, 0, 1])

    def shape(c):
        return lambda y: np.where(y <= Y_DISC, basis(y)[0].T @ c[:4], basis(y - Y_DISC)[0].T @ c[4:])
    return shape(cF), shape(cM)


@pytest.mark.parametrize("Omega", [120 / 3.6 / 0.46, 400.0])  # wheel spin at 120 km/h; 64 Hz, where the gyroscopic terms count
def test_rotating_unbalance_gives_the_closed_form_synchronous_whirl(Omega):
    nodes = np.unique(np.concatenate([np.linspace(0.0, L, 45), [Y_DISC]]))
    disc = Ring(y_hub=Y_DISC, mass=0.0, I_diametral=0.0, I_polar=0.0, k_theta=1e7, k_axial=1e8,
                hub_mass=DISC["m"], hub_I_diametral=DISC["I_d"], hub_I_polar=DISC["I_p"])  # massless ring: load path only
    fe = assemble_wheelset(nodes, [ShaftSegment(0.0, L, D)], STEEL, [disc], rotary_inertia=True)
    omega_s = -Omega  # forward running, as in the bogie
    U, chi, Uc, chi_c = 0.2, 0.7, 0.05, -1.1
    P = fe.rotating_unbalance(0, U, chi, Uc, chi_c)
    Q = np.linalg.solve(fe.K - omega_s ** 2 * fe.M + 1j * omega_s * omega_s * fe.G1, omega_s ** 2 * (P[:, 0] - 1j * P[:, 1]))
    # the loads in complex form (e^{i Omega t}): u = (sin chi, cos chi) in (x, z) with chi = omega_s t + chi0
    F, mu = 1j * U * Omega ** 2 * np.exp(-1j * chi), 1j * Uc * Omega ** 2 * np.exp(-1j * chi_c)
    WF, WM = closed_form_whirl(Omega)
    w = F * WF(nodes) + mu * WM(nodes)
    ux, uz = [Q[[fe.node_dof(j, c) for j in range(len(nodes))]] for c in (UX, UZ)]
    for t in np.linspace(0.0, 2 * np.pi / Omega, 5):
        fe_x, fe_z = (np.real(u * np.exp(1j * omega_s * t)) for u in (ux, uz))
        ref = w * np.exp(1j * Omega * t)
        scale = np.abs(w).max()
        np.testing.assert_allclose(fe_x, ref.real, atol=1e-7 * scale)
        np.testing.assert_allclose(fe_z, ref.imag, atol=1e-7 * scale)
    # the reference tells the sense of the whirl apart: a load rotating against the spin would be far off
    WFb, WMb = closed_form_whirl(Omega, whirl=-1)
    backward = F * WFb(nodes) + mu * WMb(nodes)
    assert np.abs(backward - w).max() > 0.2 * np.abs(w).max()


def unbalanced_bogie(**extra):
    p = parameter_set("default") | {"speed_m_per_s": 120 / 3.6, "wheel[1].unbalance_kg_m": 0.125,
                                    "wheel[1].unbalance_phase_rad": 0.3, "wheel[2].unbalance_kg_m": 0.08,
                                    "wheel[2].unbalance_phase_rad": 2.5, "wheel[4].couple_unbalance_kg_m2": 0.05,
                                    "wheel[4].couple_unbalance_phase_rad": -0.8}
    return FlexibleBogie(p | extra)


def test_steps_follow_the_exact_periodic_solution_of_the_forced_bogie():
    """Started on the periodic solution x_p(t) = Re(X e^{i omega_s t}) of x' = A x + B_u [cos, sin](omega_s t) (static
    contact loads), the exact steps stay on it at any step size, and derivative() is its time derivative."""
    m = unbalanced_bogie()
    n = 2 * m.n_coordinates
    X = np.linalg.solve(1j * m.omega_s * np.eye(n) - m.A, m.B_unbalance @ np.array([1.0, -1j]))
    xp = lambda t: np.real(X * np.exp(1j * m.omega_s * t))
    F = np.concatenate([m.F_static, np.zeros(12)])
    for h in (2e-4, 1e-5):
        m.state["x"] = xp(0.0).copy()
        t = 0.0
        for _ in range(300):
            m.advance(t, h, F, F)
            t += h
        np.testing.assert_allclose(m.state["x"], xp(t), atol=1e-9 * np.abs(X).max())
    t = 0.0123
    np.testing.assert_allclose(m.derivative(t, xp(t), F), np.real(1j * m.omega_s * X * np.exp(1j * m.omega_s * t)),
                               atol=1e-9 * np.abs(m.omega_s * X).max())


def test_reduced_unbalance_response_matches_the_unreduced_fe():
    """Contact-point response to the unbalance at the spin frequency, reduced model vs direct solve of the full FE."""
    m = unbalanced_bogie()
    fe, w = m.fe, m.omega_s
    Q = np.linalg.solve(fe.K + fe.KC - w * w * fe.M + 1j * w * (fe.C + fe.G), w * w * (fe.unbalance @ np.array([1.0, -1j])))
    n = 2 * m.n_coordinates
    X = np.linalg.solve(1j * w * np.eye(n) - m.A, m.B_unbalance @ np.array([1.0, -1j]))
    np.testing.assert_allclose(m.O["z"] @ X, fe.rows["z"] @ Q, rtol=1e-6, atol=1e-6 * np.abs(fe.rows["z"] @ Q).max())
    # no unbalance: no exosystem, and the bogie rests exactly in equilibrium (as before)
    assert not FlexibleBogie(parameter_set("default")).unbalanced


def test_unbalance_scenario_shows_the_ripple_at_the_wheel_rotation_frequency(built_fmus):
    """orchestrator/scenarios/unbalance.toml through the master (flexible bogie, lumped track, Hertz contact) at
    120 km/h. Reference: at the rotation frequency (11.5 Hz), well below the wheel-on-track resonance and away
    from the frame modes, the unbalance force U Omega^2 passes to the rail almost unchanged, in phase with the
    unbalance passing the bottom of the wheel (quasi-static force balance of the wheelset)."""
    from orchestrator.execution import run_scenario
    from orchestrator.observers import MemoryObserver
    from orchestrator.scenario import DEFAULT_SCENARIO, load_scenario
    from railway.harmonics import fit_harmonics

    scenario = load_scenario(DEFAULT_SCENARIO.parent / "unbalance.toml", stop_time=0.35, overrides=["log.enabled=false"])
    memory = MemoryObserver()
    run_scenario(scenario, [memory])
    p = scenario.fmus["vehicle"].parameters
    V, R = p["speed_m_per_s"], 0.46
    Omega = V / R
    F = np.column_stack([memory.series("wheel_rail", f"wheel[{i}].Fz") for i in range(1, 5)])
    t = np.arange(len(F)) * 1e-4
    late = t >= 0.35 - 2 * (2 * np.pi / Omega)  # the last two revolutions
    sleepers = [2 * np.pi * k * V / 0.6 for k in (1, 2, 3)]  # sleeper passing and its harmonics, fitted alongside
    fit = fit_harmonics(t[late], F[late], [Omega, *sleepers])
    U = np.array([p[f"wheel[{i}].unbalance_kg_m"] for i in range(1, 5)])
    phase = np.array([p[f"wheel[{i}].unbalance_phase_rad"] for i in range(1, 5)])
    np.testing.assert_allclose(fit.amplitude[0], U * Omega ** 2, rtol=0.1)
    assert np.abs(np.angle(np.exp(1j * (fit.phase[0] - phase)))).max() < np.radians(10)
