"""Exact discretisation of linear time-invariant ODEs with inputs linear across each step.

x' = A x + B u(t), u(t) = u0 + (u1 - u0) s/h on [0, h]:
x(h) = Phi x0 + G0 u0 + G1 (u1 - u0), from the exponential of the augmented matrix
[[A, B, 0], [0, 0, I/h], [0, 0, 0]] h (Van Loan 1978). Exact for any h, so it is stable for
every retained mode and its only error is the input interpolation. The exponential is scipy's, memoized on
disk (contact_model.array_cache): a run whose matrices are cached does not import scipy.
"""
from __future__ import annotations

import numpy as np

from contact_model.array_cache import memoized


def expm(M: np.ndarray) -> np.ndarray:
    """scipy.linalg.expm(M), memoized."""
    def compute():
        from scipy.linalg import expm as scipy_expm

        return {"E": scipy_expm(M)}

    return memoized("expm", (M,), compute)["E"]


class FirstOrderHoldIntegrator:
    """Steps x' = A x + B u with u linear in time across the step; matrices cached per step size."""

    def __init__(self, A: np.ndarray, B: np.ndarray):
        self.A = np.asarray(A, float)
        self.B = np.asarray(B, float)
        self._cache: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def matrices(self, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Phi, G0, G1) for step h (s)."""
        if h not in self._cache:
            n, m = self.B.shape
            M = np.zeros((n + 2 * m, n + 2 * m))
            M[:n, :n] = self.A * h
            M[:n, n:n + m] = self.B * h
            M[n:n + m, n + m:] = np.eye(m)
            E = expm(M)
            self._cache[h] = (E[:n, :n], E[:n, n:n + m], E[:n, n + m:])
        return self._cache[h]

    def step(self, x: np.ndarray, u0: np.ndarray, u1: np.ndarray, h: float) -> np.ndarray:
        """State after a step h from x with inputs u0 at the start and u1 at the end."""
        Phi, G0, G1 = self.matrices(h)
        return Phi @ x + G0 @ u0 + G1 @ (u1 - u0)
