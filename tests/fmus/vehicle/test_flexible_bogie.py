"""flexible_bogie model (FMI-free) against independent references.

References named per test: the paper's wheel-mode ranges (seed, Part II: one-nodal-diameter 80-100 Hz,
zero-nodal-diameter 230-350 Hz); a direct static solve of the unreduced FE model (load balance with
gravity and car body, static compliance); the unreduced FE eigenproblem; energy conservation of a
conservative gyroscopic system (G skew: q'^T G q' = 0); the work-energy theorem for the port maps.
"""
import numpy as np
import pytest
from scipy.linalg import eigh

from fmus.vehicle.flexible_bogie_fmu import default_parameters, make_model
from fmus.vehicle.flexible_bogie_model import (
    FlexibleBogie,
    build_bogie_fe,
    parameter_set,
    resolve_parameters,
    static_equilibrium,
)
from fmus.vehicle.modes import (
    bogie_supported_modes,
    paper_wheel_modes,
    wheel_ring_frequencies,
    wheelset_free_modes,
)


@pytest.fixture(scope="module")
def model():
    return FlexibleBogie(parameter_set("default"))


def undamped(p):
    p = dict(p)
    p["material_retardation_time_s"] = 0.0
    for key in p:
        if key.endswith("damping_N_s_per_m"):
            p[key] = 0.0
    return p


def test_wheel_modes_lie_in_the_papers_bands():
    """Paper (seed, Part II): the wheel's one-nodal-diameter mode at 80-100 Hz (rim rotating about a diameter) and
    its zero-nodal-diameter mode at 230-350 Hz (rim translating along the axle), here with the membrane springs
    from the web and rim geometry (fmus.vehicle.wheel_web), not fitted to these bands."""
    paper = paper_wheel_modes(wheelset_free_modes(max_frequency=1000))
    assert 80 <= paper["one-nodal-diameter, rims in opposite senses"].frequency_Hz <= 100
    assert 230 <= paper["zero-nodal-diameter, rims in opposition"].frequency_Hz <= 350
    # the second family (rims tilting the same way against an axle that hardly turns) lies above the band,
    # between the clamped wheel and the first family
    same = paper["one-nodal-diameter, rims in the same sense"].frequency_Hz
    assert 100 < same < wheel_ring_frequencies()["one_nodal_diameter_Hz"]
    # the same wheel modes survive in the bogie on rigid supports
    sup = bogie_supported_modes(max_frequency=400)
    assert any(230 <= m.frequency_Hz <= 350 and "zero-nodal-diameter" in m.description for m in sup)
    assert any(75 <= m.frequency_Hz <= 100 and "one-nodal-diameter" in m.description for m in sup)


def test_free_wheelset_bending_with_rigid_wheels_within_reference_range():
    """Reference sheet §4 [calc]: free bending of this wheelset with rigid wheels, 1st ~85-110 Hz, 2nd ~180-250 Hz."""
    from fmus.vehicle.flexible_bogie_model import axle_layout, wheel_inertias
    from fmus.vehicle.wheelset_beam import (
        UZ,
        Material,
        Ring,
        assemble_wheelset,
        mesh_nodes,
    )

    p = parameter_set("default")
    lay, wi = axle_layout(p), wheel_inertias(p)
    nodes = mesh_nodes(lay.segments, 0.05, (lay.hub_y, -lay.hub_y))
    rings = [Ring(s * lay.hub_y, wi["ring_mass"], wi["ring_I_diametral"], wi["ring_I_polar"], 1e12, 1e14,
                  wi["hub_mass"], wi["hub_I_diametral"], wi["hub_I_polar"]) for s in (1.0, -1.0)]  # rigid webs
    fe = assemble_wheelset(nodes, lay.segments, Material(2.1e11, 0.3, 7850.0), rings)
    iz = [fe.node_dof(j, c) for j in range(len(nodes)) for c in (UZ, UZ + 1)] + [t[1] for t in fe.ring_dofs]
    f = np.sqrt(np.maximum(eigh(fe.K[np.ix_(iz, iz)], fe.M[np.ix_(iz, iz)], eigvals_only=True), 0)) / (2 * np.pi)
    bending = f[f > 1.0]
    assert 85 <= bending[0] <= 110
    assert 180 <= bending[1] <= 250


def test_static_wheel_loads_from_full_fe_solve():
    """Gravity (230 kN per axle with the car body) on the unreduced model, wheels on rigid rails."""
    fe = build_bogie_fe(parameter_set("default"), speed=0.0)
    q, loads = static_equilibrium(fe)
    np.testing.assert_allclose(loads, 115e3, rtol=1e-3)
    assert np.all(np.isfinite(q)) and np.abs(q).max() < 0.1  # deflections of the springs, not of a mechanism


def test_no_drift_at_rest_over_one_second(model):
    m = FlexibleBogie(parameter_set("default"))
    F = np.concatenate([np.full(4, 115e3), np.zeros(12)])
    for _ in range(5000):
        m.advance(0.0, 2e-4, F, F)
    assert np.abs(m.state["x"]).max() == 0.0
    out = m.outputs(1.0, m.state["x"])
    assert np.abs(out["z"]).max() == 0.0 and np.all(out["Fz_static"] == 115e3)


def test_energy_conserved_without_damping_at_speed():
    """Gyroscopic (and no circulatory, tau = 0) forces do no work: E constant to round-off."""
    p = undamped(parameter_set("default"))
    p["speed_m_per_s"] = 120 / 3.6
    m = FlexibleBogie(p)
    assert np.abs(m.fe.G).max() > 0
    rng = np.random.default_rng(1)
    F = np.concatenate([115e3 + 20e3 * rng.standard_normal(4), 2e3 * rng.standard_normal(12)])
    for _ in range(50):  # excite with a 10 ms force pulse, then let it vibrate freely
        m.advance(0.0, 2e-4, F, F)
    E0 = m.energy(m.state["x"])
    Fs = np.concatenate([np.full(4, 115e3), np.zeros(12)])
    energies = []
    for _ in range(1000):
        m.advance(0.0, 1e-4, Fs, Fs)
        energies.append(m.energy(m.state["x"]))
    drift = np.max(np.abs(np.array(energies) - E0)) / E0
    assert E0 > 0 and drift < 1e-8, drift


def test_damped_free_vibration_loses_energy_monotonically():
    m = FlexibleBogie(parameter_set("default"))
    F = np.concatenate([np.full(4, 125e3), np.zeros(12)])
    Fs = np.concatenate([np.full(4, 115e3), np.zeros(12)])
    for _ in range(20):
        m.advance(0.0, 1e-4, F, F)
    E = []
    for _ in range(500):
        m.advance(0.0, 1e-4, Fs, Fs)
        E.append(m.energy(m.state["x"]))
    assert np.all(np.diff(E) <= 1e-12 * E[0]) and E[-1] < 0.9 * E[0]


def test_work_of_port_forces_equals_energy_gain():
    """Undamped: the energy gained equals the work of the inputs along the output velocities.

    Work = sum over steps of trapezoids of -dFz vz + Fx vx_slip + Fy (vy + V theta_z) + Mz (omega_z - omega_s theta_x).
    Only Fz and Fx are used, whose velocity maps are the plain outputs vz and vx_slip.
    """
    m = FlexibleBogie(undamped(parameter_set("default")))
    h, n = 2e-5, 2000
    t = np.arange(n + 1) * h
    dFz = 5e3 * np.sin(2 * np.pi * 90 * t)[:, None] * np.array([1, -0.5, 0.3, 0.8])
    Fx = 2e3 * np.sin(2 * np.pi * 40 * t)[:, None] * np.array([1, 1, -1, 0.5])
    U = np.hstack([115e3 + dFz, Fx, np.zeros((n + 1, 8))])
    power = []
    for k in range(n + 1):
        out = m.outputs(t[k], m.state["x"])
        power.append(-dFz[k] @ out["vz"] + Fx[k] @ out["vx_slip"])
        if k < n:
            m.advance(t[k], h, U[k], U[k + 1])
    work = np.trapezoid(power, t)
    assert m.energy(m.state["x"]) == pytest.approx(work, rel=2e-3)


def test_creep_force_feedback_through_the_ports_is_stabilising(model):
    """Close the loop with Kalker's linear creep law Fx = -k11 vx_slip/V, Fy = -k22 vy/V (reference sheet §5:
    k = G c^2 C, C11 = 4.62, C22 = 4.18, c^2 = ab = 7.50 mm x 5.64 mm, G = 80.8 GPa). With the port signs
    consistent the free wheelset spins become damped and every mode is stable; the wrong sign destabilises."""
    V = model.speed
    G, c2 = 2.1e11 / 2.6, 7.50e-3 * 5.64e-3
    k11, k22 = G * c2 * 4.62 / V, G * c2 * 4.18 / V  # N per (m/s)
    k_hertz = 1.51e9  # N/m, tangent Hertz stiffness at 115 kN (reference sheet §5), rigid rails
    Fz_cols, Fx_cols, Fy_cols = model.B[:, :4], model.B[:, 4:8], model.B[:, 8:12]
    for sign, stable in ((1.0, True), (-1.0, False)):
        Acl = model.A + k_hertz * Fz_cols @ model.O["z"] \
            - sign * (k11 * Fx_cols @ model.O["vx_slip"] + k22 * Fy_cols @ model.O["vy"])
        lam = np.linalg.eigvals(Acl)
        assert np.sum(np.abs(lam) < 1e-2) == 2  # only the two spin angles stay neutral
        lam = lam[np.abs(lam) >= 1e-2]
        assert (lam.real.max() < 0) == stable, (sign, lam.real.max())
    # and a constant braking-type force (rail pushing the wheel back) spins up the contact material backwards
    mm = FlexibleBogie(parameter_set("default"))
    F = np.concatenate([np.full(4, 115e3), [-1e3, -1e3, 0, 0], np.zeros(8)])
    for _ in range(100):
        mm.advance(0.0, 1e-4, F, F)
    assert mm.outputs(0.01, mm.state["x"])["vx_slip"][:2].mean() < 0


def test_lateral_creepage_includes_yaw_of_rolling_wheel(model):
    """vy = y' - R theta_x' - V theta_z: a pure static ring yaw gives vy = -V theta_z at zero velocity."""
    x = np.zeros(2 * model.n_coordinates)
    F = np.concatenate([np.full(4, 115e3), np.zeros(12)])
    F[12] = 500.0  # spin moment Mz on wheel 1 for a static yaw response
    # static response of the reduced model (spin modes excluded: Mz does not load them)
    A = model.A[model.n_coordinates:, :model.n_coordinates]
    Bm = model.B[model.n_coordinates:]
    eta = np.linalg.lstsq(-A, Bm @ (F - model.u_static), rcond=None)[0]
    x[:model.n_coordinates] = eta
    out = model.outputs(0.0, x)
    theta_z = model.TZ @ eta
    np.testing.assert_allclose(out["vy"], -model.speed * theta_z, rtol=1e-12, atol=1e-18)
    assert theta_z[0] > theta_z[2] > 0  # the loaded ring yaws on its membrane, the whole bogie on the secondary springs
    np.testing.assert_allclose(out["omega_z"], model.omega_s * (model.TX @ eta), rtol=1e-12, atol=1e-18)


def test_reduced_model_reproduces_full_fe_modes_and_static_compliance():
    p = parameter_set("default")
    m = FlexibleBogie(undamped(p) | {"speed_m_per_s": 1e-9})
    fe = build_bogie_fe(p, speed=0.0)
    f_full = np.sqrt(np.maximum(eigh(fe.K, fe.M, eigvals_only=True), 0)) / (2 * np.pi)
    Kr, Mr = m.K_elastic, m.M_reduced
    f_red = np.sqrt(np.maximum(eigh(Kr, Mr, eigvals_only=True), 0)) / (2 * np.pi)
    sel = (f_full > 1.0) & (f_full < 1000)
    np.testing.assert_allclose(f_red[(f_red > 1.0) & (f_red < 1000)], f_full[sel], rtol=1e-6)
    # vertical static compliance at the contact points, direct solve of the full FE model. Zero-stiffness
    # motions with the wheels lifted: the two wheelset spins and the whole bogie pitching about the secondary
    # spring line; pin them (phi at one node per wheelset, frame pitch) and use the bounce, roll and twist
    # load patterns, which do no work on them, so neither the pins nor the reduction's handling of them matter.
    patterns = np.array([[1, 1, 1, 1], [1, -1, 1, -1], [1, -1, -1, 1]], float).T
    loads = fe.loads[:, :4] @ patterns
    pin = np.zeros((3, fe.n))
    pin[0, fe.offsets[0] + 4], pin[1, fe.offsets[1] + 4], pin[2, fe.frame + 4] = 1.0, 1.0, 1.0
    KKT = np.block([[fe.K, pin.T], [pin, np.zeros((3, 3))]])
    q = np.linalg.solve(KKT, np.vstack([loads, np.zeros((3, 3))]))[:fe.n]
    # observe the elastic deflection: contact point relative to the axle box on the same side (the
    # suspension compliance, ~1e3 times larger, would hide the wheelset's)
    rel = fe.rows["z"].copy()
    for i in range(4):
        rel[i, fe.journal_nodes[i] + 2] -= 1.0  # uz of the journal node of wheel i's side
    H_full = patterns.T @ rel @ q
    T = m.reduction.T
    eta = np.linalg.lstsq(T.T @ fe.K @ T, T.T @ loads, rcond=None)[0]
    H_red = patterns.T @ rel @ (T @ eta)
    np.testing.assert_allclose(H_red, H_full, rtol=1e-6, atol=1e-6 * np.abs(H_full).max())
    errors = {}
    for cutoff, corr in ((2000.0, False), (200.0, False), (200.0, True)):
        Tc = FlexibleBogie(undamped(p) | {"static_correction": corr, "mode_cutoff_Hz": cutoff}).reduction.T
        etac = np.linalg.lstsq(Tc.T @ fe.K @ Tc, Tc.T @ loads, rcond=None)[0]
        errors[cutoff, corr] = np.abs(patterns.T @ rel @ (Tc @ etac) - H_full).max() / np.abs(H_full).max()
    print("static compliance errors", errors)
    assert errors[2000.0, False] < 1e-5  # 2 kHz of modes alone already hold the vertical static compliance
    assert errors[200.0, False] > 1e-4  # a low cut-off loses some of it ...
    assert errors[200.0, True] < 1e-6  # ... and the static correction restores it


@pytest.mark.parametrize("kmh", [40, 120])
def test_stable_at_the_papers_speeds(kmh):
    p = parameter_set("default") | {"speed_m_per_s": kmh / 3.6}
    lam = np.linalg.eigvals(FlexibleBogie(p).A)
    lam = lam[np.abs(lam) > 1e-2]  # the two free wheelset spins (double zero eigenvalues)
    assert lam.real.max() < 0


def test_parameter_sets_and_overrides():
    assert resolve_parameters({"parameter_set": "worn_wheels"})["wheel_radius_m"] == 0.42
    man = resolve_parameters({"parameter_set": "manchester", "frame_mass_kg": 2000.0})
    assert man["frame_mass_kg"] == 2000.0 and man["frame_pitch_inertia_kg_m2"] == 1476.0
    worn = make_model(default_parameters() | {"parameter_set": "worn_wheels"})
    assert worn.omega_s == pytest.approx(-(60 / 3.6) / 0.42)
    with pytest.raises(ValueError, match="parameter_set"):
        resolve_parameters({"parameter_set": "nonsense"})


def test_steps_are_exact_for_inputs_linear_in_time(model):
    """First-order-hold steps at 2e-4 s and 1e-5 s agree for a ramp input, and both agree with an
    independent adaptive solve (scipy DOP853, rtol 1e-10) of model.derivative."""
    from scipy.integrate import solve_ivp

    def F(t):
        return np.concatenate([115e3 + 2e6 * t * np.array([1, 0.5, -0.3, 0.8]), 1e5 * t * np.ones(12)])

    T = 0.01
    finals = []
    for h in (2e-4, 1e-5):
        m = FlexibleBogie(parameter_set("default"))
        n = round(T / h)
        for k in range(n):
            m.advance(k * h, h, F(k * h), F((k + 1) * h))
        finals.append(m.outputs(T, m.state["x"])["z"])
    ref = solve_ivp(lambda t, x: model.derivative(t, x, F(t)), (0, T), np.zeros(2 * model.n_coordinates),
                    method="DOP853", rtol=1e-10, atol=1e-16)
    z_ref = model.outputs(T, ref.y[:, -1])["z"]
    scale = np.abs(z_ref).max()
    assert np.abs(finals[0] - finals[1]).max() < 1e-9 * scale
    assert np.abs(finals[0] - z_ref).max() < 1e-6 * scale
