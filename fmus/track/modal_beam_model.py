"""Shared engine of the beam track models: FE rail beam, modal reduction, moving loads (FMI-free).

Rail: a uniform mesh of exact (interdependent-interpolation) Timoshenko beam elements, DOFs per node
[w, theta] (w positive downward, theta the cross-section rotation, ~ dw/dx). kGA = inf gives the
Euler-Bernoulli limit (cubic Hermite). Element stiffness is the exact static one (Przemieniecki),
the consistent mass is integrated from the same shape functions with translational (rho A) and
rotary (rho I) inertia. Supports are added by the caller: discrete pad-sleeper-ballast DOFs or a
distributed Winkler foundation. Damping: supports' dashpots, a stiffness-proportional rail loss,
optional graded "sponge" damping near the track ends.

Modal reduction: undamped modes of (K, M) up to a cut-off frequency, mass-normalised; the damping
matrix is projected (full, non-proportional C_r = Phi^T C Phi). The reduced system
q'' + C_r q' + Lambda q = Phi(x_w)^T F is linear time-invariant in the modal coordinates; the moving
loads enter only through the generalised force vector, treated as linear across a step between its
values at the two ends, so each step is integrated exactly: the first-order system is diagonalised
once (complex modes) and stepped per mode with the first-order-hold exponential (the same result as
Van Loan's augmented exponential of fmus.lti_integrator, tested to 1e-9), stable for every retained
mode at any step size, with only elementwise operations per step.

Displacement under a wheel (the contact point), exact for statics on any mesh:

    z = phi(x)^T q  +  sum_j R(x, x_j) F_j  +  g_cc(x) F

* phi(x): mode shapes interpolated with the element's exact static shape functions;
* R = K^-1 - Phi Lambda^-1 Phi^T: residual flexibility of the truncated modes (static correction);
* g_cc(x): the element-internal compliance, deflection under a unit load at x of the element
  clamped at both its nodes (exact Timoshenko, from two sub-elements). This is the "known
  modelling trap" of the reference sheet: the nodal interpolation alone misses the local shear
  (and bending) deflection inside the element, a spurious roughness with the element length as
  wavelength (about 9 um at 115 kN with the default 0.075 m elements, 17 um with 0.15 m). With it
  the static flexibility under a wheel is that of the continuous beam, whatever the mesh
  (tests/fmus/track).

The two correction terms are quasi-static (their dynamics lie far above the cut-off): evaluated with
the current loads, their rate from the values at the two ends of the step. The rail velocity output
is the time derivative of the displacement under the moving wheel (material rate plus the convective
change of the mode shapes over the step), the rate the contact law needs for its penetration.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fmus.parameters import ParameterSpec, flag, non_negative, positive
from fmus.track.wheels import DEFAULT_WHEELS, require_wheel_arrays, wheel_count, wheel_rails

_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(5)


def rail_parameter_specs() -> dict[str, ParameterSpec]:
    """The UIC60 rail parameters the beam tracks share (reference sheet section 2)."""
    return {
        "rail_EI_N_m2": positive(6.38e6, "N.m2", "bending stiffness EI of one rail"),
        "rail_mass_per_m_kg": positive(60.2, "kg/m", "mass of one rail per metre"),
        "rail_loss_factor": non_negative(0.02, "", "rail loss factor, as stiffness-proportional damping"),
        "rail_loss_reference_frequency_Hz": positive(
            1000.0, "Hz", "frequency at which the rail damping matches the loss factor"),
    }


def modal_numerics_parameter_specs() -> dict[str, ParameterSpec]:
    """The modal reduction and end-sponge parameters the beam tracks share."""
    return {
        "cutoff_frequency_Hz": positive(3000.0, "Hz", "highest natural frequency of the modes kept"),
        "static_correction": flag(True, "add the residual flexibility of the truncated modes under the wheels"),
        "end_damping_length_m": non_negative(3.0, "m", "length of the graded damping sponge at each rail end"),
        "end_damping_N_s_per_m2": non_negative(
            0.0, "N.s/m2", "peak viscous damping per metre of rail in the end sponges (0: off)"),
    }


@dataclass(frozen=True)
class BeamSection:
    """Rail cross-section: EI (N m^2), kGA (N; inf = Euler-Bernoulli), rho A (kg/m), rho I (kg m)."""

    EI: float
    kGA: float
    rhoA: float
    rhoI: float

    def phi(self, L: float) -> float:
        """Shear parameter 12 EI / (kGA L^2) of an element of length L."""
        return 0.0 if math.isinf(self.kGA) else 12 * self.EI / (self.kGA * L * L)


def element_stiffness(sec: BeamSection, L: float) -> np.ndarray:
    """Exact static Timoshenko element stiffness, DOFs [w1, th1, w2, th2]."""
    P = sec.phi(L)
    c = sec.EI / ((1 + P) * L**3)
    return c * np.array([[12, 6 * L, -12, 6 * L],
                         [6 * L, (4 + P) * L * L, -6 * L, (2 - P) * L * L],
                         [-12, -6 * L, 12, -6 * L],
                         [6 * L, (2 - P) * L * L, -6 * L, (4 + P) * L * L]])


def shape_w(xi, L: float, P: float) -> np.ndarray:
    """Interdependent Timoshenko shape functions of w at xi in [0, 1] (shape xi.shape + (4,))."""
    xi = np.asarray(xi, float)
    f = 1.0 / (1 + P)
    return f * np.stack([1 - 3 * xi**2 + 2 * xi**3 + P * (1 - xi),
                         L * (xi - 2 * xi**2 + xi**3 + 0.5 * P * (xi - xi**2)),
                         3 * xi**2 - 2 * xi**3 + P * xi,
                         L * (-xi**2 + xi**3 + 0.5 * P * (xi**2 - xi))], axis=-1)


def shape_w_dx(xi, L: float, P: float) -> np.ndarray:
    """d/dx of shape_w (1/m for the w columns, dimensionless for the theta columns)."""
    xi = np.asarray(xi, float)
    f = 1.0 / ((1 + P) * L)
    return f * np.stack([-6 * xi + 6 * xi**2 - P,
                         L * (1 - 4 * xi + 3 * xi**2 + 0.5 * P * (1 - 2 * xi)),
                         6 * xi - 6 * xi**2 + P,
                         L * (-2 * xi + 3 * xi**2 + 0.5 * P * (2 * xi - 1))], axis=-1)


def shape_theta(xi, L: float, P: float) -> np.ndarray:
    """Interdependent Timoshenko shape functions of the rotation theta at xi."""
    xi = np.asarray(xi, float)
    f = 1.0 / (1 + P)
    return f * np.stack([6 / L * (xi**2 - xi),
                         3 * xi**2 - (4 + P) * xi + 1 + P,
                         -6 / L * (xi**2 - xi),
                         3 * xi**2 - (2 - P) * xi], axis=-1)


def element_mass(sec: BeamSection, L: float) -> np.ndarray:
    """Consistent mass of the interdependent element (rho A on w, rho I on theta), 5-point Gauss."""
    xi = 0.5 * (_GAUSS_X + 1)
    w = 0.5 * L * _GAUSS_W
    P = sec.phi(L)
    Nw, Nt = shape_w(xi, L, P), shape_theta(xi, L, P)
    return sec.rhoA * np.einsum("g,gi,gj->ij", w, Nw, Nw) + sec.rhoI * np.einsum("g,gi,gj->ij", w, Nt, Nt)


def element_foundation(L: float, P: float, k: float) -> np.ndarray:
    """Consistent matrix of a distributed foundation k (N/m^2 or N s/m^2) acting on w."""
    xi = 0.5 * (_GAUSS_X + 1)
    w = 0.5 * L * _GAUSS_W
    Nw = shape_w(xi, L, P)
    return k * np.einsum("g,gi,gj->ij", w, Nw, Nw)


def clamped_compliance(sec: BeamSection, L: float, a) -> np.ndarray:
    """Deflection per unit load under a point load at distance a from node 1 of an element of length L
    clamped at both nodes (exact Timoshenko: the element split at the load into two exact sub-elements,
    the 2 x 2 stiffness of the load point inverted); 0 at the nodes."""
    a = np.atleast_1d(np.asarray(a, float))
    aa = np.clip(a, 1e-9 * L, L * (1 - 1e-9))
    bb = L - aa
    if math.isinf(sec.kGA):
        g = aa**3 * bb**3 / (3 * sec.EI * L**3)
    else:
        Pa, Pb = 12 * sec.EI / (sec.kGA * aa * aa), 12 * sec.EI / (sec.kGA * bb * bb)
        ca, cb = sec.EI / ((1 + Pa) * aa**3), sec.EI / ((1 + Pb) * bb**3)
        k11 = 12 * (ca + cb)
        k12 = 6 * (bb * cb - aa * ca)
        k22 = (4 + Pa) * aa * aa * ca + (4 + Pb) * bb * bb * cb
        g = k22 / (k11 * k22 - k12 * k12)
    return np.where((a <= 1e-9 * L) | (a >= L * (1 - 1e-9)), 0.0, g)


class BeamMesh:
    """Uniform rail mesh on [x_start, x_start + n_el * le]; global DOFs 2 j (w) and 2 j + 1 (theta)."""

    def __init__(self, x_start: float, le: float, n_el: int, sec: BeamSection):
        self.x_start, self.le, self.n_el, self.sec = float(x_start), float(le), int(n_el), sec
        self.x_end = self.x_start + self.n_el * self.le
        self.n_nodes = self.n_el + 1
        self.n_dof = 2 * self.n_nodes
        self.P = sec.phi(le)
        self.Ke, self.Me = element_stiffness(sec, le), element_mass(sec, le)
        # the cubic shape functions and their x-derivatives as [1, xi, xi^2, xi^3] @ coefficients (fast path)
        xs = np.array([0.0, 1 / 3, 2 / 3, 1.0])
        vander = xs[:, None] ** np.arange(4)
        self._cw = np.linalg.solve(vander, shape_w(xs, le, self.P))
        self._cdw = np.linalg.solve(vander, shape_w_dx(xs, le, self.P))

    @property
    def x_nodes(self) -> np.ndarray:
        return self.x_start + self.le * np.arange(self.n_nodes)

    def locate(self, x) -> tuple[np.ndarray, np.ndarray]:
        """Element index and local coordinate xi in [0, 1] of positions x; ValueError off the rail."""
        x = np.atleast_1d(np.asarray(x, float))
        s = (x - self.x_start) / self.le
        if s.min() < -1e-9 or s.max() > self.n_el + 1e-9:
            bad = x[(s < -1e-9) | (s > self.n_el + 1e-9)]
            raise ValueError(f"wheel position(s) {bad} m outside the modelled rail [{self.x_start:g}, {self.x_end:g}] m: "
                             "extend the track (parameters track_start_x_m / n_bays or track_length_m)")
        e = np.minimum(np.maximum(s.astype(int), 0), self.n_el - 1)  # s >= -1e-9: truncation is floor
        return e, s - e

    def dofs(self, e: np.ndarray) -> np.ndarray:
        """Global DOF indices (len(e), 4) of elements e."""
        return 2 * np.asarray(e)[:, None] + np.arange(4)[None, :]

    def interpolation(self, x) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(dofs (n,4), N (n,4), dN/dx (n,4)) for the rail displacement at positions x."""
        e, xi = self.locate(x)
        t = xi[:, None]
        cw, cd = self._cw, self._cdw  # Horner, elementwise: no BLAS call in the per-step path
        N = cw[0] + t * (cw[1] + t * (cw[2] + t * cw[3]))
        dN = cd[0] + t * (cd[1] + t * (cd[2] + t * cd[3]))
        return 2 * e[:, None] + np.arange(4), N, dN

    def internal_compliance(self, x) -> np.ndarray:
        """g_cc at positions x (m/N)."""
        e, xi = self.locate(x)
        return clamped_compliance(self.sec, self.le, xi * self.le)

    def assemble_beam(self) -> tuple[np.ndarray, np.ndarray]:
        """Dense K, M of the free rail (n_dof x n_dof)."""
        K = np.zeros((self.n_dof, self.n_dof))
        M = np.zeros_like(K)
        for e in range(self.n_el):
            d = slice(2 * e, 2 * e + 4)
            K[d, d] += self.Ke
            M[d, d] += self.Me
        return K, M

    def assemble_distributed(self, values_per_element: np.ndarray) -> np.ndarray:
        """Dense matrix of a distributed w-foundation with a value per element (N/m^2 or N s/m^2)."""
        unit = element_foundation(self.le, self.P, 1.0)
        A = np.zeros((self.n_dof, self.n_dof))
        for e, v in enumerate(values_per_element):
            if v:
                d = slice(2 * e, 2 * e + 4)
                A[d, d] += v * unit
        return A


def sponge_profile(mesh: BeamMesh, length: float, peak: float) -> np.ndarray:
    """Rail viscous damping per element (N s/m^2) rising quadratically to ``peak`` over ``length`` at each end."""
    if length <= 0 or peak <= 0:
        return np.zeros(mesh.n_el)
    xm = mesh.x_start + mesh.le * (np.arange(mesh.n_el) + 0.5)
    d = np.minimum(xm - mesh.x_start, mesh.x_end - xm)
    return peak * np.clip(1 - d / length, 0, None) ** 2


class ModalBeamTrack:
    """Two identical rails (right: the odd wheels 1, 3, ...; left: the even ones), each the same FE model,
    reduced modally; ``n_wheels`` wheels (fmus/track/wheels.py), all those of a rail superposed on it.

    Subclasses (or callers) give the FE matrices (K, M, C) of one rail with its supports, the mesh and
    the modal cut-off. The reduced first-order system y' = A y + B Phi(x)^T F, y = [q, q'], is
    diagonalised once, y = V s (complex modes of the damped reduced system, eigenvalues lam): each
    step is then exact and elementwise, s1 = e^(lam h) s0 + g0 b0 + g1 (b1 - b0) for the modal input
    b linear across the step, with no dense matrix product (nothing for BLAS threads to contend for).

    ``state``: 'x' flat real (2 rails x [Re s, Im s]) plus the last loads 'F', positions 'xw' (and
    'x_prev' at the start of the last step of length 'h'), wheel speeds 'v' and the rate of the
    quasi-static correction 'corr_rate' (one value per wheel each): complete for rollback.
    """

    model_name = "beam track"  # in error messages; the concrete tracks name themselves

    def __init__(self, mesh: BeamMesh, K: np.ndarray, M: np.ndarray, C: np.ndarray, cutoff_hz: float,
                 static_correction: bool = True, min_modes: int = 1, n_wheels: int = DEFAULT_WHEELS):
        from scipy.linalg import cho_factor, cho_solve, eigh

        self.n_wheels = wheel_count(n_wheels, self.model_name)
        self.mesh, self.K, self.M, self.C = mesh, K, M, C
        self.cutoff_hz = float(cutoff_hz)
        wc2 = (2 * math.pi * self.cutoff_hz) ** 2
        lam, Phi = eigh(K, M, subset_by_value=(-np.inf, wc2))
        if len(lam) < min_modes:
            lam, Phi = eigh(K, M, subset_by_index=(0, min_modes - 1))
        self.omega2 = lam
        self.Phi = Phi  # mass-normalised, (n_dof_total, n_modes)
        self.n_modes = len(lam)
        self.Cr = Phi.T @ C @ Phi
        nr = mesh.n_dof
        self.Phi_rail = Phi[:nr]
        self.static_correction = bool(static_correction)
        self._chol = None
        if self.static_correction:
            self._chol = cho_factor(K)
            flex = cho_solve(self._chol, np.eye(K.shape[0])[:, :nr])[:nr]
            self.R = flex - (Phi[:nr] / lam) @ Phi[:nr].T
        else:
            self.R = None
        n = self.n_modes
        A = np.zeros((2 * n, 2 * n))
        A[:n, n:] = np.eye(n)
        A[n:, :n] = -np.diag(lam)
        A[n:, n:] = -self.Cr
        B = np.zeros((2 * n, n))
        B[n:] = np.eye(n)
        self.A, self.B = A, B
        self.lam, V = np.linalg.eig(A)
        Vinv = np.linalg.inv(V)
        self.V = V
        # per rail DOF: displacement and velocity read-outs of the complex coordinates, and the
        # complex-coordinate input of a unit force on that DOF (nr, 3, 2n)
        self._readout = np.stack([self.Phi_rail @ V[:n], self.Phi_rail @ V[n:], self.Phi_rail @ Vinv[:, n:].T], axis=1)
        self._steps: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._kin_cache: dict[bytes, tuple] = {}
        nw = self.n_wheels
        self.state = {"x": np.zeros(2 * 4 * n), "F": np.zeros(nw), "xw": np.zeros(nw),
                      "x_prev": np.zeros(nw), "h": np.zeros(1), "v": np.zeros(nw), "corr_rate": np.zeros(nw)}

    # ----------------------------------------------------------------- modal evaluation
    def _kinematics(self, x) -> tuple[np.ndarray, ...]:
        """(cq, cv, dcq, psi (each nx x 2n complex), G (nx x nx)) at positions x: displacement and velocity
        read-outs of the complex coordinates, d cq/dx, the input vectors, and the quasi-static
        flexibility between the positions.

        A pure function of x, cached for the last few position sets (positions repeat across the
        coupling iterations of a step, and between a step's end and the next step's start)."""
        x = np.asarray(x, float)
        key = x.tobytes()
        hit = self._kin_cache.get(key)
        if hit is not None:
            return hit
        dofs, N, dN = self.mesh.interpolation(x)
        P = self._readout[dofs]  # (nx, 4, 3, 2n)
        # broadcast sums, not matmul: BLAS worker threads on the per-step path made a co-simulation
        # step 20x slower on a busy 2-core machine
        r = (N[:, :, None, None] * P).sum(axis=1)
        cq, cv, psi = r[:, 0], r[:, 1], r[:, 2]
        dcq = (dN[:, :, None] * P[:, :, 0]).sum(axis=1)
        G = np.diag(self.mesh.internal_compliance(x))
        if self.R is not None:
            Rb = self.R[dofs[:, None, :, None], dofs[None, :, None, :]]  # (nx, nx, 4, 4)
            rails = wheel_rails(len(x))
            G = G + np.where(rails[:, None] == rails[None, :], np.einsum("ia,ijab,jb->ij", N, Rb, N), 0.0)
        if len(self._kin_cache) >= 6:
            self._kin_cache.pop(next(iter(self._kin_cache)))
        hit = (cq, cv, dcq, psi, G)
        self._kin_cache[key] = hit
        return hit

    def mode_values(self, x) -> tuple[np.ndarray, np.ndarray]:
        """Real mode shapes (len(x), n_modes) and their x-derivatives at rail positions x."""
        dofs, N, dN = self.mesh.interpolation(x)
        P = self.Phi_rail[dofs]
        return np.einsum("wi,win->wn", N, P), np.einsum("wi,win->wn", dN, P)

    def generalized_forces(self, x: np.ndarray, F: np.ndarray) -> np.ndarray:
        """Modal forces Phi(x)^T F (2 rails, n_modes) of loads F at wheel positions x."""
        phi, _ = self.mode_values(x)
        pf = phi * np.asarray(F, float)[:, None]
        return np.stack([pf[0::2].sum(axis=0), pf[1::2].sum(axis=0)])

    def _inputs(self, x: np.ndarray, F: np.ndarray) -> np.ndarray:
        """Complex-coordinate inputs (2 rails, 2n) of loads F at wheel positions x (wheel i on rail (i - 1) % 2)."""
        psi = self._kinematics(x)[3] * np.asarray(F, float)[:, None]
        return np.stack([psi[0::2].sum(axis=0), psi[1::2].sum(axis=0)])

    def correction(self, x: np.ndarray, F: np.ndarray) -> np.ndarray:
        """Quasi-static part of the displacement under each wheel (m): residual flexibility of the truncated
        modes between the wheels of a rail plus the element-internal compliance under each wheel
        (wheels on one rail are assumed in different elements: elements shorter than the wheelbase)."""
        return (self._kinematics(x)[4] * np.asarray(F, float)).sum(axis=1)

    def modal_coordinates(self, y: np.ndarray) -> np.ndarray:
        """Real modal coordinates [q, q'] (2 rails, 2 n_modes) of a state vector y."""
        return (self._complex(y) @ self.V.T).real

    def flexibility(self, x: float) -> float:
        """Exact static point flexibility (m/N) of one rail at x from the full FE (no modal truncation)."""
        from scipy.linalg import cho_factor, cho_solve

        if self._chol is None:
            self._chol = cho_factor(self.K)
        dofs, N, _ = self.mesh.interpolation([x])
        f = np.zeros(self.K.shape[0])
        f[dofs[0]] = N[0]
        u = cho_solve(self._chol, f)
        return float(f @ u + self.mesh.internal_compliance([x])[0])

    # ----------------------------------------------------------------- TrackModel protocol
    def _complex(self, y: np.ndarray) -> np.ndarray:
        Y = np.asarray(y).reshape(2, 2, 2 * self.n_modes)
        return Y[:, 0] + 1j * Y[:, 1]

    @staticmethod
    def _real(S: np.ndarray) -> np.ndarray:
        return np.stack([S.real, S.imag], axis=1).ravel()

    def check_domain(self, x: np.ndarray) -> None:
        """ValueError unless every wheel position x (m) lies on the modelled rail (the mesh's own message;
        the concrete tracks name the parameters to change and the values needed)."""
        self.mesh.locate(x)

    def initialize(self, x: np.ndarray, F: np.ndarray) -> None:
        """Static equilibrium under loads F (N) at wheel positions x (m), track at rest; ValueError for arrays
        that are not one value per wheel or a wheel off the modelled rail."""
        x, F = np.asarray(x, float), np.asarray(F, float)
        require_wheel_arrays(self.model_name, self.n_wheels, x=x, F=F)
        self.check_domain(x)
        S = -self._inputs(x, F) / self.lam
        self.state = {"x": self._real(S), "F": F.copy(), "xw": x.copy(), "x_prev": x.copy(), "h": np.zeros(1),
                      "v": np.zeros(self.n_wheels), "corr_rate": np.zeros(self.n_wheels)}

    def derivative(self, t: float, y: np.ndarray, x: np.ndarray, F: np.ndarray) -> np.ndarray:
        """d state['x']/dt for wheel positions x and loads F (the modal part; see rail for the rest)."""
        return self._real(self.lam * self._complex(y) + self._inputs(x, F))

    def rail(self, y: np.ndarray, x: np.ndarray, F: np.ndarray | None = None,
             v: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Rail displacement (m) and its rate (m/s) under each wheel for modal state y at positions x.

        The quasi-static correction uses loads F (default: the last loads given to initialize/advance,
        state['F']). The rate is the material rate plus the convective one: at the end of a step
        (x = state['xw'], v not given) the change of the mode shapes over the step,
        (phi(x1) - phi(x0)) q / h, and of the correction, consistent with the displacements at both
        ends of the step even where dphi/dx jumps (element nodes, sleepers); otherwise v dphi/dx q
        with the wheel speeds v (default state['v']).
        """
        x = np.asarray(x, float)
        F = self.state["F"] if F is None else np.asarray(F, float)
        S = self._complex(y)[wheel_rails(len(x))]
        cq, cv, dcq, _, G = self._kinematics(x)
        z = np.einsum("wn,wn->w", cq, S).real + (G * F).sum(axis=1)
        h = float(self.state["h"][0])
        if v is None and h > 0 and np.array_equal(x, self.state["xw"]):
            cq0 = self._kinematics(self.state["x_prev"])[0]
            conv = np.einsum("wn,wn->w", cq - cq0, S).real / h
        else:
            v = self.state["v"] if v is None else np.asarray(v, float)
            conv = v * np.einsum("wn,wn->w", dcq, S).real
        vz = np.einsum("wn,wn->w", cv, S).real + conv + self.state["corr_rate"]
        return z, vz

    def step_coefficients(self, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(e^(lam h), g0, g1) of the exact step with inputs linear across it (cached per h):
        g0 = (e^(lam h) - 1)/lam, g1 = (e^(lam h) - 1 - lam h)/(lam^2 h) (series where lam h is small)."""
        if h not in self._steps:
            xh = self.lam * h
            em1 = np.expm1(xh)
            small = np.abs(xh) < 1e-2
            g1 = np.where(small, h * (0.5 + xh / 6 + xh**2 / 24 + xh**3 / 120 + xh**4 / 720),
                          (em1 - xh) / np.where(small, 1.0, xh) ** 2 * h)
            g0 = np.where(small, h * (1 + xh / 2 + xh**2 / 6 + xh**3 / 24 + xh**4 / 120), em1 / np.where(small, 1.0, self.lam))
            self._steps[h] = (em1 + 1, g0, g1)
        return self._steps[h]

    def advance(self, t: float, h: float, x0: np.ndarray, x1: np.ndarray, F0: np.ndarray, F1: np.ndarray) -> None:
        """Advance by h (s) with positions and loads linear from (x0, F0) to (x1, F1): the modal inputs
        are taken linear across the step and integrated exactly."""
        x0, x1, F0, F1 = (np.asarray(a, float) for a in (x0, x1, F0, F1))
        E, g0, g1 = self.step_coefficients(float(h))
        b0, b1 = self._inputs(x0, F0), self._inputs(x1, F1)
        S = E * self._complex(self.state["x"]) + g0 * b0 + g1 * (b1 - b0)
        self.state = {"x": self._real(S), "F": F1.copy(), "xw": x1.copy(), "x_prev": x0.copy(), "h": np.array([float(h)]),
                      "v": (x1 - x0) / h, "corr_rate": (self.correction(x1, F1) - self.correction(x0, F0)) / h}

    # ----------------------------------------------------------------- frequency domain
    def _banded_order(self) -> tuple[np.ndarray, int]:
        """A DOF permutation making K, C, M banded (support DOFs next to their rail node) and its half-bandwidth."""
        nr = self.mesh.n_dof
        A = (np.abs(self.K) + np.abs(self.C) + np.abs(self.M)) > 0
        key = np.arange(self.K.shape[0], dtype=float)
        for q in range(nr, self.K.shape[0]):  # an extra DOF goes right after the rail w DOF it couples to
            linked = np.nonzero(A[q, :nr])[0]
            key[q] = (linked.min() + 1.5) if len(linked) else key[q]
        perm = np.argsort(key, kind="stable")
        rows, cols = np.nonzero(A[np.ix_(perm, perm)])
        return perm, int(np.max(np.abs(rows - cols)))

    def receptance(self, x: float, freqs: np.ndarray, method: str = "full") -> np.ndarray:
        """Direct point receptance (m/N, complex) of one rail at x, frozen load position.

        method 'full': the FE equations (K + i w C - w^2 M) u = N(x) solved per frequency, plus g_cc;
        'modal': the retained modes with the projected damping plus the residual flexibility and g_cc
        (converges to 'full' as the cut-off rises).
        """

        freqs = np.atleast_1d(np.asarray(freqs, float))
        dofs, N, _ = self.mesh.interpolation([x])
        gcc = self.mesh.internal_compliance([x])[0]
        H = np.zeros(len(freqs), complex)
        if method == "full":
            from scipy.linalg import solve_banded

            f = np.zeros(self.K.shape[0])
            f[dofs[0]] = N[0]
            perm, bw = self._banded_order()
            fp = f[perm].astype(complex)
            Kp, Cp, Mp = (A[np.ix_(perm, perm)] for A in (self.K, self.C, self.M))
            n = len(perm)
            rows, cols = np.nonzero(np.abs(Kp) + np.abs(Cp) + np.abs(Mp))
            for k, fr in enumerate(freqs):
                w = 2 * math.pi * fr
                D = Kp[rows, cols] + 1j * w * Cp[rows, cols] - w * w * Mp[rows, cols]
                ab = np.zeros((2 * bw + 1, n), complex)
                ab[bw + rows - cols, cols] = D
                H[k] = fp @ solve_banded((bw, bw), ab, fp) + gcc
        elif method == "modal":
            phi, _ = self.mode_values([x])
            phi = phi[0]
            res = gcc + (N[0] @ self.R[np.ix_(dofs[0], dofs[0])] @ N[0] if self.R is not None else 0.0)
            lam, V = self.lam, self.V  # complex modes of the reduced first-order system
            n = self.n_modes
            left = np.concatenate([phi, np.zeros(n)]) @ V
            right = np.linalg.solve(V, np.concatenate([np.zeros(n), phi]))
            w = 2j * math.pi * freqs
            H[:] = (left * right) @ (1.0 / (w[None, :] - lam[:, None])) + res
        else:
            raise ValueError(f"receptance method must be 'full' or 'modal', got {method!r}")
        return H
