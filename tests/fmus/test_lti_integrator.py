"""Exact first-order-hold discretisation against a tight-tolerance ODE solve."""
import numpy as np
from scipy.integrate import solve_ivp

from fmus.lti_integrator import FirstOrderHoldIntegrator


def test_step_is_exact_for_inputs_linear_in_time():
    rng = np.random.default_rng(1)
    A = np.array([[0, 1, 0, 0], [-400, -2, 100, 0], [0, 0, 0, 1], [50, 0, -900, -1]], float)
    B = rng.normal(size=(4, 2))
    x0, u0, u1, h = rng.normal(size=4), np.array([1.0, -2.0]), np.array([3.0, 0.5]), 0.05
    sol = solve_ivp(lambda t, x: A @ x + B @ (u0 + (u1 - u0) * t / h), (0, h), x0, rtol=1e-12, atol=1e-14)
    x1 = FirstOrderHoldIntegrator(A, B).step(x0, u0, u1, h)
    assert np.allclose(x1, sol.y[:, -1], rtol=1e-9, atol=1e-12)


def test_matrices_are_cached_per_step():
    integ = FirstOrderHoldIntegrator(-np.eye(2), np.eye(2))
    assert integ.matrices(1e-3) is integ.matrices(1e-3)
