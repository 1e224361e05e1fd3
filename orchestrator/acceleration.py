"""Acceleration of the fixed-point iteration x <- H(x) on the coupling values (preCICE's split).

Each scheme is used as: ``begin_step()``; then for every unconverged iterate
``x_next = update(x, Hx)``; finally ``end_step()``. ``relaxation`` is the last factor applied
(for diagnostics).
"""
from __future__ import annotations

import math

import numpy as np


class NoAcceleration:
    """Plain fixed point: x_next = H(x)."""

    relaxation = 1.0

    def begin_step(self) -> None:
        pass

    def update(self, x: np.ndarray, Hx: np.ndarray) -> np.ndarray:
        return Hx.copy()

    def end_step(self) -> None:
        pass


class ConstantRelaxation(NoAcceleration):
    """x_next = x + omega (H(x) - x)."""

    def __init__(self, omega: float):
        self.relaxation = omega

    def update(self, x, Hx):
        return x + self.relaxation * (Hx - x)


class AitkenRelaxation(NoAcceleration):
    """Dynamic Aitken Delta^2 relaxation (Irons and Tuck 1969; Kuettler and Wall 2008)."""

    def __init__(self, omega0: float):
        self.omega0 = omega0
        self.relaxation = omega0
        self._r_prev: np.ndarray | None = None

    def begin_step(self):
        self._r_prev = None
        self.relaxation = self.omega0

    def update(self, x, Hx):
        r = Hx - x
        if self._r_prev is not None:
            dr = r - self._r_prev
            denom = float(dr @ dr)
            if denom > 0:
                self.relaxation = -self.relaxation * float(self._r_prev @ dr) / denom
        self._r_prev = r
        return x + self.relaxation * r


class IQNILS(NoAcceleration):
    """Interface quasi-Newton with inverse Jacobian from a least-squares model (Degroote et al. 2009).

    With V = [r_k - r_(k-1), ...] and W = [H(x_k) - H(x_(k-1)), ...], the next iterate is
    x_(k+1) = H(x_k) + W c, c = argmin ||V c + r_k||. Columns of the last ``reuse`` time steps are
    kept; columns that make V nearly rank-deficient are dropped (QR2 filter of Haelterman et al. 2016,
    relative tolerance eps: a column is kept only if at least eps of its norm is new). eps bounds how much
    a residual outside the columns' span is amplified (about 1/eps per column): with eps = 1e-10, columns
    from many steps of steady running (nearly one direction) turned the first residual of a new event,
    the wagon's fifth wheel entering the dip, into a 1e9 N iterate; 1e-2 (the limit preCICE's tutorials
    use with QR2) keeps it bounded and saves iterations on every scenario (issue 15).
    The first iteration of a step without any columns is a constant relaxation omega0.
    """

    def __init__(self, omega0: float, reuse: int = 8, eps: float = 1e-2):
        self.omega0, self.reuse, self.eps = omega0, reuse, eps
        self.relaxation = omega0
        self._steps: list[tuple[list[np.ndarray], list[np.ndarray]]] = []  # past steps' (V cols, W cols)
        self._V: list[np.ndarray] = []
        self._W: list[np.ndarray] = []
        self._last: tuple[np.ndarray, np.ndarray] | None = None

    def begin_step(self):
        self._V, self._W, self._last = [], [], None

    def update(self, x, Hx):
        r = Hx - x
        if self._last is not None:
            r_prev, Hx_prev = self._last
            self._V.insert(0, r - r_prev)
            self._W.insert(0, Hx - Hx_prev)
        self._last = (r, Hx.copy())
        V_cols = self._V + [c for v, _ in self._steps for c in v]
        W_cols = self._W + [c for _, w in self._steps for c in w]
        if not V_cols:
            self.relaxation = self.omega0
            return x + self.omega0 * r
        V, W = np.column_stack(V_cols), np.column_stack(W_cols)
        Q, R, keep = self._filtered_qr(V)
        self.relaxation = 1.0
        if len(keep) == 0:  # every column vanished: no model of the Jacobian
            return Hx.copy()
        c = np.linalg.solve(R, -(Q.T @ r))  # argmin ||V c + r|| over the kept columns (R: small, triangular)
        return Hx + W[:, keep] @ c

    def _filtered_qr(self, V: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Q, R of the kept columns of V and their indices, after the QR filter: newest first, a column is
        dropped when its part orthogonal to the kept newer ones is at most eps times its norm (so old columns
        go first). Gram-Schmidt column by column, orthogonalised twice (CGS2: as accurate as Householder for
        these few columns), stopping once the kept columns span the rows; with four to sixteen cut variables
        this is a few small products per column, where refactoring after every dropped column cost up to
        three LAPACK QRs per update."""
        m, n = V.shape
        size = min(m, n)
        Q, R = np.empty((m, size)), np.zeros((size, size))
        keep: list[int] = []
        for j in range(n):
            k = len(keep)
            if k == m:  # the kept columns span the rows: every older column is dependent on them
                break
            column, Qk = V[:, j], Q[:, :k]
            coefficients = Qk.T @ column
            rest = column - Qk @ coefficients
            again = Qk.T @ rest
            rest -= Qk @ again
            norm = math.sqrt(rest @ rest)
            if norm > self.eps * math.sqrt(column @ column):
                Q[:, k] = rest / norm
                R[:k, k] = coefficients + again
                R[k, k] = norm
                keep.append(j)
        k = len(keep)
        return Q[:, :k], R[:k, :k], np.array(keep, dtype=int)

    def end_step(self):
        if self.reuse > 0 and self._V:
            self._steps.insert(0, (self._V, self._W))
            del self._steps[self.reuse:]


def make_acceleration(name: str, relaxation: float, reuse: int):
    """The acceleration scheme named in a scenario's coupling.acceleration."""
    if name == "none":
        return NoAcceleration()
    if name == "constant":
        return ConstantRelaxation(relaxation)
    if name == "aitken":
        return AitkenRelaxation(relaxation)
    if name == "iqn-ils":
        return IQNILS(relaxation, reuse)
    raise ValueError(f"unknown acceleration {name!r}")
