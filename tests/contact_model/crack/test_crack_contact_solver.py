"""The active-set contact solver against independent formulations, to solver tolerance.

Independent references (scipy): for a prescribed approach δ and rigid shift ρ the step is the convex
QP  min ½fᵀAf + bᵀf  (b = [g_s − δ, ρ − v_prev, g_c]); with A = LLᵀ it is the bounded least-squares
problem min ‖Lᵀf + L⁻¹b‖, solved by Lawson–Hanson NNLS (frictionless: p, λ ≥ 0) or by BVLS with the
friction box |q| ≤ g (frictional). Coulomb's bound g = μp is reached by fixed-point iteration on g,
starting from the frictionless NNLS solution. δ and ρ are the multipliers of Σp = P and Σq = 0: fed
the active-set solver's δ and ρ, the reference must return the same forces and satisfy both sums.
"""

import dataclasses

import numpy as np
import pytest
from scipy.linalg import cholesky, solve_triangular
from scipy.optimize import lsq_linear, nnls

from contact_model.crack import contact, rolling


@pytest.fixture(scope="module")
def captured(coarse_models):
    """A frictional step over the crack with face contact and slip, recorded during a real rolling run."""
    problems = []
    original = contact.solve

    def spy(prob, *args, **kwargs):
        sol = original(prob, *args, **kwargs)
        problems.append((dataclasses.replace(prob), sol))
        return sol

    cfg = coarse_models.cfg
    models = dataclasses.replace(coarse_models, cfg=cfg.with_(x_start=-6e-3, x_end=6e-3))
    contact.solve = spy
    try:
        rolling.roll(models, "gap")
    finally:
        contact.solve = original
    best = max(problems, key=lambda ps: (ps[1].crack_closed.sum() > 0) * ps[1].slip.sum())
    assert best[1].slip.sum() > 0 and best[1].crack_closed.sum() > 0
    return best


def reference(prob, delta, rho, mu):
    ns, nc = prob.ns, prob.nc
    keep = np.r_[0:2 * ns + nc]  # tau = 0 (mu_s = 0)
    L = cholesky(prob.A[np.ix_(keep, keep)], lower=True)
    b = np.concatenate([prob.gap_surface - delta, rho - prob.v_prev, prob.gap_crack])
    d = -solve_triangular(L, b, lower=True)
    G = L.T
    if mu == 0:
        cols = np.r_[0:ns, 2 * ns:2 * ns + nc]
        x, _ = nnls(G[:, cols], d - 0.0, maxiter=50 * len(cols))
        f = np.zeros(len(keep))
        f[cols] = x
        return f
    g = mu * reference(prob, delta, rho, 0.0)[:ns]
    for _ in range(200):
        qfree = np.flatnonzero(g > 0)
        cols = np.r_[0:ns, ns + qfree, 2 * ns:2 * ns + nc]
        lb = np.r_[np.zeros(ns), -g[qfree], np.zeros(nc)]
        ub = np.r_[np.full(ns, np.inf), g[qfree], np.full(nc, np.inf)]
        res = lsq_linear(G[:, cols], d, bounds=(lb, ub), method="bvls", tol=1e-15, max_iter=10000)
        f = np.zeros(len(keep))
        f[cols] = res.x
        g_new = mu * f[:ns]
        if np.abs(g_new - g).max() <= 1e-13 * g_new.max():
            break
        g = g_new
    return f


def test_frictionless_matches_nnls(captured):
    prob, _ = captured
    prob = dataclasses.replace(prob, mu=0.0)
    warm = contact.solve(prob, prob.gap_surface < 1e-5, prob.gap_surface < 1e-5, np.ones(prob.nc, bool))
    f_ref = reference(prob, warm.delta, 0.0, 0.0)
    ns, nc = prob.ns, prob.nc
    sol = contact.solve(dataclasses.replace(prob, load=f_ref[:ns].sum()), prob.gap_surface < 1e-5,
                        prob.gap_surface < 1e-5, np.ones(nc, bool))
    scale = f_ref.max()
    assert np.abs(sol.p - f_ref[:ns]).max() < 1e-8 * scale
    assert np.abs(sol.lam - f_ref[2 * ns:]).max() < 1e-8 * scale
    assert np.abs(sol.q).max() == 0.0
    assert sol.delta == pytest.approx(warm.delta, rel=1e-10)


def test_coulomb_friction_matches_bvls_fixed_point(captured):
    prob, sol = captured
    ns = prob.ns
    f_ref = reference(prob, sol.delta, sol.drho, prob.mu)
    scale = f_ref.max()
    diff = np.abs(np.r_[sol.p, sol.q, sol.lam] - f_ref).max() / scale
    print(f"frictional step: {int(sol.stick.sum())} stick, {int(sol.slip.sum())} slip, "
          f"{int(sol.crack_closed.sum())} closed pairs, max force difference {diff:.1e} of max force")
    assert sol.slip.sum() > 0
    assert diff < 1e-7
    assert f_ref[:ns].sum() == pytest.approx(prob.load, rel=1e-7)
    assert abs(f_ref[ns:2 * ns].sum()) < 1e-7 * prob.load


def test_coulomb_law_holds_along_the_history(coarse_result):
    for name, h in coarse_result.histories.items():
        mu = 0.4
        assert np.all(np.abs(h.q) <= mu * h.p * (1 + 1e-9) + 1e-6)
        slip = h.status == 2
        assert np.allclose(np.abs(h.q[slip]), mu * h.p[slip], rtol=1e-9)
        stick = h.status == 1
        assert np.abs(h.dv[stick]).max() < 1e-15
        assert np.allclose(h.p.sum(axis=1), 9e6, rtol=1e-12)
        assert np.abs(h.q.sum(axis=1)).max() < 1e-9 * 9e6
        if name != "tied":
            assert h.lam.min() >= -1e-6 and h.opening.min() >= -1e-12


def test_crack_face_friction_obeys_coulomb_and_restrains_sliding(coarse_models, coarse_result):
    cfg = coarse_models.cfg.with_(mu_faces=0.3)
    h = rolling.roll(dataclasses.replace(coarse_models, cfg=cfg), "closed")
    assert np.all(np.abs(h.tau) <= 0.3 * h.lam * (1 + 1e-9) + 1e-6)
    assert np.any(np.abs(h.tau) > 0.1 * 0.3 * h.lam.max())
    k_free = coarse_result.KII["closed"]
    print(f"K_II range: mu_s = 0: {np.ptp(k_free) / 1e6:.1f} MPa√m, mu_s = 0.3: {np.ptp(h.KII) / 1e6:.1f} MPa√m")
    assert np.ptp(h.KII) < 0.9 * np.ptp(k_free)


def test_solution_independent_of_complementarity_scaling(captured):
    """The restart scalings used against cycling (c × 4, 1/4, 16) reach the same solution: from a cold
    start for 4 and 1/4, and the solution is a fixed point for 16 (which cycles from this cold start)."""
    prob, sol = captured
    cold = (prob.gap_surface < 1e-5, prob.gap_surface < 1e-5, np.ones(prob.nc, bool), None, 60)
    own = (sol.stick | sol.slip, sol.stick, sol.crack_closed, None, 60)
    for c_scale, start in ((4.0, cold), (0.25, cold), (16.0, own)):
        other = contact._iterate(prob, *start, c_scale)
        assert other is not None
        assert np.abs(other.p - sol.p).max() < 1e-9 * sol.p.max()
        assert np.abs(other.q - sol.q).max() < 1e-9 * sol.p.max()
        assert np.abs(other.lam - sol.lam).max() < 1e-9 * sol.p.max()
