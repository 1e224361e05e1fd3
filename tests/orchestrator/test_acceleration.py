"""IQN-ILS's least-squares step with its QR filter, against the definition computed independently.

Reference (Degroote et al. 2009; the QR filter as in Haelterman et al. 2016): modified Gram-Schmidt over
the columns of V, newest first, dropping a column whose part orthogonal to the kept ones is at most eps
times its norm; then c = argmin ||V_kept c + r|| by numpy's SVD least squares and x_next = H(x) + W_kept c.
"""
import numpy as np
import pytest

from orchestrator.acceleration import IQNILS


def reference_keep(V, eps):
    keep, basis = [], []
    for j in range(V.shape[1]):
        v = V[:, j].copy()
        norm0 = np.linalg.norm(v)
        for q in basis:
            v -= (q @ v) * q
        if norm0 > 0 and np.linalg.norm(v) > eps * norm0:
            basis.append(v / np.linalg.norm(v))
            keep.append(j)
    return keep


def matrices(rng, n, k, dependent=()):
    V = rng.normal(size=(n, k))
    for j, (a, b) in dependent:  # column j a combination of two newer ones (plus round-off)
        V[:, j] = 0.3 * V[:, a] - 1.7 * V[:, b] + 1e-14 * rng.normal(size=n)
    return V


@pytest.mark.parametrize("n, k, dependent", [(4, 3, ()), (4, 4, ()), (4, 7, ()), (6, 5, [(2, (0, 1))]),
                                             (6, 6, [(3, (0, 2)), (5, (1, 4))]), (4, 2, [(1, (0, 0))])])
def test_filter_and_least_squares_match_the_definition(n, k, dependent):
    rng = np.random.default_rng(n * 100 + k)
    V, W, r = matrices(rng, n, k, dependent), rng.normal(size=(n, k)), rng.normal(size=n)
    acc = IQNILS(0.5)
    Q, R, keep = acc._filtered_qr(V)
    expected = reference_keep(V, acc.eps)
    assert keep.tolist() == expected
    c_ref, *_ = np.linalg.lstsq(V[:, expected], -r, rcond=None)
    c = np.linalg.solve(R, -(Q.T @ r))
    np.testing.assert_allclose(W[:, keep] @ c, W[:, expected] @ c_ref, rtol=1e-9, atol=1e-12)


def test_update_uses_the_columns_of_earlier_iterations_and_steps():
    # a linear map H(x) = A x + b: after n independent differences IQN-ILS hits the fixed point exactly
    rng = np.random.default_rng(3)
    n = 4
    A, b = 0.4 * rng.normal(size=(n, n)), rng.normal(size=n)
    fixed = np.linalg.solve(np.eye(n) - A, b)
    acc = IQNILS(0.5, reuse=2)
    acc.begin_step()
    x = np.zeros(n)
    for _ in range(n + 1):
        x = acc.update(x, A @ x + b)
    np.testing.assert_allclose(x, fixed, rtol=1e-10, atol=1e-12)
    acc.end_step()
    acc.begin_step()  # the next step reuses those columns: one update reaches the fixed point again
    x = acc.update(np.ones(n), A @ np.ones(n) + b)
    np.testing.assert_allclose(x, fixed, rtol=1e-10, atol=1e-12)


def test_all_columns_vanishing_falls_back_to_the_plain_fixed_point():
    acc = IQNILS(0.5)
    acc.begin_step()
    x, Hx = np.ones(3), np.full(3, 2.0)
    acc.update(x, Hx)
    assert np.array_equal(acc.update(x, Hx), Hx)  # the same residual again: a zero difference column


def test_nearly_dependent_history_cannot_amplify_a_new_residual_direction():
    # Reference: the least-squares definition. Past steps' columns all lie along e1 but for 1e-9 noise
    # (steady running); a new residual along e2 then has a least-squares coefficient of order 1/noise on
    # the noise direction unless the filter drops those columns. The filter must bound the update by
    # about 1/eps times the residual (the wagon scenario's 1e9 N iterate with eps = 1e-10).
    rng = np.random.default_rng(7)
    n = 8
    acc = IQNILS(0.5, reuse=8)
    e1 = np.eye(n)[0]
    for _ in range(8):
        acc.begin_step()
        x = np.zeros(n)
        for k in range(3):
            Hx = (1.0 + k) * e1 + 1e-9 * rng.normal(size=n)
            x = acc.update(x, Hx)
        acc.end_step()
    acc.begin_step()
    r = np.eye(n)[1]
    x_next = acc.update(np.zeros(n), r)
    assert np.linalg.norm(x_next - r) <= 10.0 / acc.eps * np.linalg.norm(r)
    assert np.linalg.norm(x_next) < 1e3
