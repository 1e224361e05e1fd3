"""Frictional contact in compliance form: wheel–rail surface and crack faces, one load step.

Unknowns (per unit thickness, N/m): surface normal forces p ≥ 0 and tangential forces q (on the rail,
+x) at the candidate nodes, crack-pair normal forces λ ≥ 0 (compression) and tangential forces τ, the
wheel-centre approach δ (m, downward) and the wheel's rigid tangential shift increment Δρ (m).

With the compliance A (ordering [p, q, λ, τ]) and r = A f:
  surface gap      h  = g_s − δ + r_p ≥ 0,  p ≥ 0,  p h = 0,  Σp = P (prescribed load)
  surface slip     Δv = r_q + Δρ − v_prev  (rail relative to wheel, increment from the previous position)
                   |q| ≤ μ p; |q| < μ p ⇒ Δv = 0 (stick); otherwise q = −μ p Δv/|Δv| (slip);  Σq = 0
                   (no traction or braking torque on the wheel)
  crack opening    g  = g_c + r_λ ≥ 0,  λ ≥ 0,  λ g = 0
  crack sliding    Δw = r_τ − w_prev,  |τ| ≤ μ_s λ, same stick/slip law (τ ≡ 0 when μ_s = 0).

Solved by a primal–dual active-set (semi-smooth Newton) iteration on the complementarity functions
p = max(0, p − c h), q = proj_[−μ p̃, μ p̃](q − c Δv) with p̃ = p − c h, c = 1/diag(A); each iteration
solves one dense linear system over the contact/stick unknowns, and the iteration stops when the sets
repeat (the solution of the last system is then exact to round-off).
"""

from __future__ import annotations

import dataclasses

import numpy as np


class ContactError(RuntimeError):
    """The active-set iteration did not settle (cycling or a degenerate set)."""


@dataclasses.dataclass
class Problem:
    """One contact step. Arrays over the candidate surface nodes (ns) and the crack pairs (nc)."""

    A: np.ndarray
    gap_surface: np.ndarray
    gap_crack: np.ndarray
    v_prev: np.ndarray
    w_prev: np.ndarray
    load: float
    mu: float
    mu_faces: float

    @property
    def ns(self) -> int:
        return len(self.gap_surface)

    @property
    def nc(self) -> int:
        return len(self.gap_crack)


@dataclasses.dataclass
class Solution:
    """Forces (N/m), approach δ (m), rigid shift Δρ (m), gaps/slips (m), status and iteration count.

    stick: True where the surface node sticks (in contact), slip: True where it slides; slip_sign: ±1 on
    slip nodes with q = μ p · slip_sign, 0 elsewhere; crack_closed: True where the crack pair is in contact;
    crack_stick, crack_slip_sign likewise for the faces.
    """

    p: np.ndarray
    q: np.ndarray
    lam: np.ndarray
    tau: np.ndarray
    delta: float
    drho: float
    h: np.ndarray
    dv: np.ndarray
    opening: np.ndarray
    dw: np.ndarray
    stick: np.ndarray
    slip: np.ndarray
    crack_closed: np.ndarray
    crack_stick: np.ndarray
    slip_sign: np.ndarray
    crack_slip_sign: np.ndarray
    iterations: int


def _sets(prob: Problem, f: np.ndarray, delta: float, drho: float, c_scale: float):
    ns, nc = prob.ns, prob.nc
    A = prob.A
    r = A @ f
    c = c_scale / np.diag(A)
    p, q, lam, tau = f[:ns], f[ns:2 * ns], f[2 * ns:2 * ns + nc], f[2 * ns + nc:]
    h = prob.gap_surface - delta + r[:ns]
    dv = r[ns:2 * ns] + drho - prob.v_prev
    g = prob.gap_crack + r[2 * ns:2 * ns + nc]
    dw = r[2 * ns + nc:] - prob.w_prev
    pt = p - c[:ns] * h
    contact = pt > 0
    zeta = q - c[ns:2 * ns] * dv
    stick = contact & (np.abs(zeta) < prob.mu * pt)
    sgn = np.sign(zeta)
    lt = lam - c[2 * ns:2 * ns + nc] * g
    closed = lt > 0
    zc = tau - c[2 * ns + nc:] * dw
    cstick = closed & (np.abs(zc) < prob.mu_faces * lt) if prob.mu_faces > 0 else np.zeros(nc, dtype=bool)
    return contact, stick, sgn, closed, cstick, np.sign(zc), (h, dv, g, dw, zeta, pt)


def _solve_sets(prob: Problem, contact, stick, sgn, closed, cstick, csgn):
    """Solve the linear system of one active-set iteration; returns (f, δ, Δρ)."""
    ns, nc, A = prob.ns, prob.nc, prob.A
    iP = np.flatnonzero(contact)
    iQ = np.flatnonzero(stick)
    slip = contact & ~stick
    iL = np.flatnonzero(closed)
    iT = np.flatnonzero(cstick)
    cslip = closed & ~cstick
    # columns: p_contact (with slip forces q = sgn*mu*p folded in), q_stick, lam_closed (+ slip tau), tau_stick
    wq = np.where(slip, sgn * prob.mu, 0.0)[iP]
    wt = np.where(cslip, csgn * prob.mu_faces, 0.0)[iL]
    rows = np.concatenate([iP, ns + iQ, 2 * ns + iL, 2 * ns + nc + iT])
    m = len(rows)
    nP, nQ = len(iP), len(iQ)
    # with no sticking node the wheel's rigid shift is free and sum q = 0 cannot be imposed (gross slip,
    # or mu = 0 where q = 0 anyway): drop that unknown and row
    k = 2 if nQ else 1
    M = np.zeros((m + k, m + k))
    j = 0
    for cols, folded, w in ((iP, ns + iP, wq), (ns + iQ, None, None), (2 * ns + iL, 2 * ns + nc + iL, wt),
                            (2 * ns + nc + iT, None, None)):
        block = A[np.ix_(rows, cols)]
        if folded is not None and w.any():  # slip forces folded into their normal force's column
            block += A[np.ix_(rows, folded)] * w
        M[:m, j:j + len(cols)] = block
        j += len(cols)
    M[:nP, m] = -1.0  # -delta in the gap rows
    M[m, :nP] = 1.0  # sum p = P
    rhs = np.concatenate([-prob.gap_surface[iP], prob.v_prev[iQ], -prob.gap_crack[iL], prob.w_prev[iT], [prob.load, 0.0][:k]])
    if nQ:
        M[nP:nP + nQ, m + 1] = 1.0  # +drho in the stick rows
        M[m + 1, :nP] = wq  # sum q = 0
        M[m + 1, nP:nP + nQ] = 1.0
    # scale unknowns (forces ~ load/n, displacements ~ A*load) for conditioning
    fs = prob.load / max(nP, 1)
    ds = np.abs(A[np.ix_(iP, iP)]).max() * prob.load
    D = np.concatenate([np.full(m, fs), [ds, ds][:k]])
    y = np.linalg.solve(M * D[None, :], rhs) * D
    f = np.zeros(2 * ns + 2 * nc)
    f[iP] = y[:nP]
    f[ns + iP] = wq * y[:nP]
    f[ns + iQ] = y[nP:nP + nQ]
    o = nP + nQ
    f[2 * ns + iL] = y[o:o + len(iL)]
    f[2 * ns + nc + iL] = wt * y[o:o + len(iL)]
    f[2 * ns + nc + iT] = y[o + len(iL):m]
    return f, y[m], (y[m + 1] if nQ else 0.0)


def solve(prob: Problem, contact: np.ndarray, stick: np.ndarray, closed: np.ndarray,
          cstick: np.ndarray | None = None, max_iterations: int = 60,
          sign: np.ndarray | None = None, crack_sign: np.ndarray | None = None) -> Solution:
    """Solve one step starting from the given sets (e.g. those of the previous position).

    ``sign``, ``crack_sign``: starting slip directions (the previous position's ``slip_sign`` and
    ``crack_slip_sign``; 0 = unknown, found by the first iteration). They only choose where the iteration
    starts; the settled sets are checked against the complementarity conditions either way.

    The complementarity parameter is c = 1/diag(A); should the sets cycle, the iteration restarts from
    the given sets with c scaled by 4, 1/4 and 16 (the solution does not depend on c). Raises
    ContactError when no attempt settles within ``max_iterations`` iterations.
    """
    for c_scale in (1.0, 4.0, 0.25, 16.0):
        sol = _iterate(prob, contact, stick, closed, cstick, max_iterations, c_scale, sign, crack_sign)
        if sol is not None:
            return sol
    raise ContactError(f"active-set iteration did not settle in {max_iterations} iterations for any "
                       f"complementarity scaling ({int(contact.sum())} contact, {int(closed.sum())} closed pairs "
                       "at the start)")


def _iterate(prob: Problem, contact, stick, closed, cstick, max_iterations: int, c_scale: float,
             sign=None, crack_sign=None) -> Solution | None:
    ns, nc = prob.ns, prob.nc
    contact = contact.copy()
    stick = stick.copy() & contact
    closed = closed.copy()
    cstick = np.zeros(nc, dtype=bool) if cstick is None or prob.mu_faces == 0 else cstick & closed
    sgn = np.zeros(ns) if sign is None else np.asarray(sign, dtype=float).copy()
    csgn = np.zeros(nc) if crack_sign is None or prob.mu_faces == 0 else np.asarray(crack_sign, dtype=float).copy()
    for it in range(1, max_iterations + 1):
        if not contact.any():
            contact[np.argmin(prob.gap_surface)] = True
        f, delta, drho = _solve_sets(prob, contact, stick, sgn, closed, cstick, csgn)
        new = _sets(prob, f, delta, drho, c_scale)
        same = (np.array_equal(new[0], contact) and np.array_equal(new[1], stick) and np.array_equal(new[3], closed)
                and np.array_equal(new[4], cstick)
                and np.array_equal(new[2][contact & ~stick], sgn[contact & ~stick])
                and (prob.mu_faces == 0 or np.array_equal(new[5][closed & ~cstick], csgn[closed & ~cstick])))
        if same:
            h, dv, g, dw, _zeta, _pt = new[6]
            slip, cslip = contact & ~stick, closed & ~cstick
            return Solution(f[:ns], f[ns:2 * ns], f[2 * ns:2 * ns + nc], f[2 * ns + nc:], float(delta), float(drho),
                            h, dv, g, dw, stick.copy(), slip, closed.copy(), cstick.copy(),
                            np.where(slip, sgn, 0.0), np.where(cslip, csgn, 0.0), it)
        contact, stick, sgn, closed, cstick, csgn = new[0], new[1], new[2], new[3], new[4], new[5]
    return None
