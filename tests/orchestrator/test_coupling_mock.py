"""Coupling algorithms on mock slaves (no FMUs): a mass on a spring coupled to a stiff algebraic contact.

Mass:   m x'' = -k_a x + F, F the coupling input (interpolated linearly across each step, as our FMUs do)
Contact: F = -k_c x (algebraic, direct feed-through), like the wheel-rail FMU.
Monolithic reference (independent, closed form): x(t) = x0 cos(w t), w = sqrt((k_a + k_c)/m).
"""
import copy

import numpy as np
import pytest

from fmus.lti_integrator import FirstOrderHoldIntegrator
from orchestrator.coupling import GaussSeidel, Implicit, Jacobi
from orchestrator.errors import CouplingError, ScenarioError
from orchestrator.scenario import COUPLING_DEFAULTS, CouplingConfig
from orchestrator.wiring import Wiring

M, KA, KC, X0 = 2.0, 1.0e4, 4.0e5, 1e-3
OMEGA = np.sqrt((KA + KC) / M)


class MassSlave:
    name = "mass"
    can_get_set_state = True

    def __init__(self):
        self.integ = FirstOrderHoldIntegrator(np.array([[0, 1], [-KA / M, 0]]), np.array([[0], [1 / M]]))
        self.x = np.array([X0, 0.0])
        self.F_prev = np.array([-KC * X0])
        self.F = self.F_prev.copy()
        self.steps = 0

    def set_inputs(self, values):
        self.F = np.array(values, float)

    def get_outputs(self):
        return self.x.copy()

    def do_step(self, t, h, rollback_possible):
        self.steps += 1
        self.x = self.integ.step(self.x, self.F_prev, self.F, h)
        self.F_prev = self.F.copy()

    def get_state(self):
        return copy.deepcopy((self.x, self.F_prev, self.F))

    def set_state(self, state):
        self.x, self.F_prev, self.F = copy.deepcopy(state)

    def free_state(self, state):
        pass


class ContactSlave:
    name = "contact"
    can_get_set_state = True

    def __init__(self):
        self.x = X0

    def set_inputs(self, values):
        self.x = float(values[0])

    def get_outputs(self):
        return np.array([-KC * self.x])

    def do_step(self, t, h, rollback_possible):
        pass

    def get_state(self):
        return self.x

    def set_state(self, state):
        self.x = state

    def free_state(self, state):
        pass


def make(scheme_cls, **cfg):
    config = CouplingConfig(**(COUPLING_DEFAULTS | {"abs_tol": 1e-9, "rel_tol": 1e-9} | cfg))
    slaves = {"mass": MassSlave(), "contact": ContactSlave()}
    wiring = Wiring(order=["mass", "contact"], inputs={"mass": ["F"], "contact": ["x"]},
                    outputs={"mass": ["x", "v"], "contact": ["F"]},
                    connections=[("contact", "F", "mass", "F"), ("mass", "x", "contact", "x")],
                    offsets={"mass": 0, "contact": 2}, gather={"mass": np.array([2]), "contact": np.array([0])})
    scheme = scheme_cls(slaves, wiring, config)
    scheme.Y = np.array([X0, 0.0, -KC * X0])
    return scheme, slaves


def simulate(scheme, h, T):
    reports = []
    for n in range(int(round(T / h))):
        reports.append(scheme.step(n * h, h))
    return scheme.Y[0], reports


def exact(T):
    return X0 * np.cos(OMEGA * T)


def test_implicit_converges_to_the_closed_form_at_second_order():
    T = 0.05
    steps = [4e-4, 2e-4, 1e-4, 5e-5]
    errors = []
    for h in steps:
        scheme, _ = make(Implicit, acceleration="iqn-ils")
        x, reports = simulate(scheme, h, T)
        assert all(r.converged for r in reports)
        errors.append(abs(x - exact(T)))
    order = np.polyfit(np.log(steps), np.log(errors), 1)[0]
    assert order == pytest.approx(2.0, abs=0.2)
    assert errors[-1] < 2e-3 * X0


def test_hold_input_is_first_order():
    """Zero-order hold of the force over the step (interpolation off) loses one order."""

    class HoldMass(MassSlave):
        def do_step(self, t, h, rollback_possible):
            self.x = self.integ.step(self.x, self.F, self.F, h)

    T, steps, errors = 0.05, [2e-4, 1e-4, 5e-5], []
    for h in steps:
        scheme, slaves = make(Implicit)
        scheme.slaves["mass"] = HoldMass()
        errors.append(abs(simulate(scheme, h, T)[0] - exact(T)))
    assert np.polyfit(np.log(steps), np.log(errors), 1)[0] == pytest.approx(1.0, abs=0.25)


def test_iteration_counts_per_acceleration():
    h, T = 4e-3, 0.2  # contraction of the plain iteration ~ k_c h^2/(6 m) = 0.53
    mean_iters = {}
    for acc in ("none", "constant", "aitken", "iqn-ils"):
        scheme, slaves = make(Implicit, acceleration=acc, max_iterations=200, predictor="constant")
        _, reports = simulate(scheme, h, T)
        assert all(r.converged for r in reports), acc
        mean_iters[acc] = np.mean([r.iterations for r in reports])
        assert slaves["mass"].steps == sum(r.iterations for r in reports)  # one doStep per iteration
    assert mean_iters["iqn-ils"] < mean_iters["none"]
    assert mean_iters["aitken"] < mean_iters["none"]
    assert mean_iters["iqn-ils"] <= 4


def test_plain_fixed_point_diverges_and_raises_when_the_contraction_is_above_one():
    # h = 10 ms: contraction k_c h^2/(6 m) ~ 3.3 > 1, the plain iteration diverges...
    scheme, _ = make(Implicit, acceleration="none", max_iterations=20, predictor="constant")
    with pytest.raises(CouplingError, match="did not converge"):
        simulate(scheme, 1e-2, 0.1)
    # ...while IQN-ILS solves the same steps
    scheme, _ = make(Implicit, acceleration="iqn-ils", max_iterations=20, predictor="constant")
    _, reports = simulate(scheme, 1e-2, 0.1)
    assert all(r.converged for r in reports)


def test_nonconvergence_can_be_accepted_with_a_warning():
    scheme, _ = make(Implicit, acceleration="none", max_iterations=3, on_nonconvergence="warn")
    _, reports = simulate(scheme, 2e-4, 0.002)
    assert not reports[-1].converged and reports[-1].iterations == 3


def test_explicit_jacobi_is_unstable_where_implicit_is_accurate():
    h, T = 2e-4, 0.1
    x_j, _ = simulate(make(Jacobi)[0], h, T)
    x_gs, _ = simulate(make(GaussSeidel)[0], h, T)
    x_i, _ = simulate(make(Implicit)[0], h, T)
    assert abs(x_i - exact(T)) < 0.05 * X0
    assert abs(x_j) > 10 * X0  # the one-step delay of the stiff contact force pumps energy in
    assert abs(x_gs - exact(T)) > abs(x_i - exact(T))


def test_implicit_refuses_slaves_without_state():
    scheme_cls = Implicit
    config = CouplingConfig(**COUPLING_DEFAULTS)
    slaves = {"mass": MassSlave(), "contact": ContactSlave()}
    slaves["contact"].can_get_set_state = False
    wiring = Wiring(order=["mass", "contact"], inputs={"mass": ["F"], "contact": ["x"]},
                    outputs={"mass": ["x", "v"], "contact": ["F"]},
                    connections=[("contact", "F", "mass", "F"), ("mass", "x", "contact", "x")],
                    offsets={"mass": 0, "contact": 2}, gather={"mass": np.array([2]), "contact": np.array([0])})
    with pytest.raises(ScenarioError, match="'contact' cannot"):
        scheme_cls(slaves, wiring, config)


@pytest.mark.parametrize("predictor, order", [("constant", 0), ("linear", 1), ("quadratic", 2)])
def test_the_predictor_extrapolates_the_accepted_outputs_with_its_order(predictor, order):
    """Lagrange extrapolation through the last order + 1 accepted cut outputs is exact for a polynomial of that
    order: with a contact force whose history is one, the first iterate of the next step is that
    polynomial's value (the reference is the polynomial itself, not the scheme)."""
    scheme, _ = make(Implicit, predictor=predictor)
    polynomial = np.polynomial.Polynomial([-3.0, 2.0, -1.5][:order + 1])  # F(n), N
    for n in range(3):
        scheme.Y[2] = polynomial(n)
        scheme._history = (scheme._history + [scheme.Y[scheme.cut].copy()])[-3:]
    assert scheme._predict()[0] == pytest.approx(polynomial(3), rel=1e-14, abs=1e-14)


@pytest.mark.parametrize("tolerance_N, one_sweep", [(0.1, {"quadratic"}), (2.0, {"linear", "quadratic"}),
                                                   (40.0, {"constant", "linear", "quadratic"})])
def test_a_step_converges_in_one_sweep_when_the_extrapolation_error_is_below_the_tolerance(tolerance_N, one_sweep):
    """The contact force of the mass-spring-contact system is F0 cos(w t), F0 = k_c x0 = 400 N, w h = 0.045 at
    h = 1e-4 s. Extrapolating samples of it with order q misses by at most F0 (w h)^(q+1) (Taylor): 18 N, 0.82 N
    and 0.037 N for constant, linear and quadratic. The residual of the first sweep is that miss (the contact
    depends little on the force within one step), so a step takes one sweep exactly when the predictor's miss
    is below the tolerance, and two otherwise (IQN-ILS)."""
    for predictor in ("constant", "linear", "quadratic"):
        scheme, _ = make(Implicit, predictor=predictor, abs_tol=tolerance_N, rel_tol=0.0)
        _, reports = simulate(scheme, 1e-4, 0.02)
        mean = np.mean([r.iterations for r in reports[3:]])  # once the history holds three accepted steps
        assert all(r.converged for r in reports)
        assert (mean < 1.05) if predictor in one_sweep else (mean > 1.7), (predictor, mean)
