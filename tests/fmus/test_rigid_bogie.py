"""Rigid bogie: static equilibrium, no drift, energy conservation, wheel positions."""
import numpy as np
import pytest

from fmus.vehicle.rigid_bogie_model import (GRAVITY_M_PER_S2, RigidBogie, car_body_load_per_side,
                                            freight_bogie_rigid_parameters)


def test_static_loads_balance_weight_and_car_body():
    p = freight_bogie_rigid_parameters()
    total = 2 * car_body_load_per_side(p) + GRAVITY_M_PER_S2 * (p["frame_mass_kg"] + 2 * p["wheelset_mass_kg"])
    assert total == pytest.approx(4 * 115e3, rel=1e-12)  # 230 kN per axle (source paper)


def test_no_drift_over_one_second_under_static_loads():
    m = RigidBogie(freight_bogie_rigid_parameters())
    F = m.F_static.copy()
    for k in range(1000):
        m.advance(k * 1e-3, 1e-3, F, F)
    assert np.max(np.abs(m.state["x"])) == 0.0


def test_undamped_free_vibration_conserves_energy():
    p = freight_bogie_rigid_parameters() | {"primary_damping_N_s_per_m": 0.0, "secondary_damping_N_s_per_m": 0.0}
    m = RigidBogie(p)
    m.state["x"][:7] = [1e-3, 2e-4, -1e-4, 5e-4, 1e-4, -3e-4, 2e-4]
    e0 = m.energy(m.state["x"])
    F = m.F_static.copy()
    energies = []
    for k in range(2000):
        m.advance(k * 1e-3, 1e-3, F, F)
        energies.append(m.energy(m.state["x"]))
    assert np.max(np.abs(np.array(energies) - e0)) < 1e-9 * e0  # exact integrator: round-off only


def test_wheel_positions_follow_speed_and_wheelbase():
    p = freight_bogie_rigid_parameters() | {"leading_wheelset_x0_m": 2.0, "speed_m_per_s": 10.0}
    x = RigidBogie(p).wheel_positions(0.5)
    assert x == pytest.approx([7.0, 7.0, 5.2, 5.2])


def test_static_response_to_a_wheel_force_is_consistent():
    # a downward pull on wheel 1 (less contact force) lowers wheel 1 more than the others
    m = RigidBogie(freight_bogie_rigid_parameters())
    dF = np.array([-1000.0, 0, 0, 0])
    K = m.system.K
    q = np.linalg.lstsq(K, m.system.W.T @ (-dF), rcond=None)[0]
    z = m.system.W @ q
    assert z[0] > 0 and z[0] > abs(z[1])
