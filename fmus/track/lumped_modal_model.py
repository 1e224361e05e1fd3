"""Lumped track with the discrete rail's position dependence (track model ``lumped_modal``, FMI-free).

Under each wheel i an independent small modal model (complex, first-order) whose input and output vector
depends on the wheel's position within the sleeper bay, xi = (x - first_sleeper_x_m) mod l_s:

    s_j' = p_j s_j + psi_j(xi) F,     z = 2 Re sum_j psi_j(xi) s_j + d(xi) F,     j = 1..n

(p_j the poles, Re < 0; z positive downward from the unloaded track, F the wheel load). The frozen point
receptance is H(f; xi) = sum_j psi_j^2 / (i w - p_j) + conj(psi_j)^2 / (i w - conj(p_j)) + d, the static
flexibility g(xi) = H(0; xi). This is the structure of a non-proportionally damped beam's state-space
modes (residue = square of the complex mode shape at the load, input vector = output vector), reduced to
n pole pairs shared by every position, as a beam's modes are. psi_j and d are tabulated at positions across
half a bay (the bay is symmetric about mid-span) and interpolated by cubic Hermite polynomials (C1, zero
slope at mid-span), so the kink of the deflection line over a sleeper and all the harmonics of g(xi) along
the bay are kept. C1, not linear interpolation: a kink of the readout at every table position would excite
the modes at v / (table spacing), 0.7-1.3 kHz at 60-120 km/h, in the band of the contact forces.

The table comes from ``railcosim fit-lumped`` (fmus/track/lumped_modal_fit.py: vector fitting of the
target's receptances at several positions, exact statics); the default ships in
fmus/track/lumped_modal_default.py (fitted to the default discrete_beam: UIC60 on the reference sheet's
supports). Why this form, not harmonics of a two-mass oscillator: the beam's frozen-position receptance
has three resonances whose strength moves with xi (full track, rail on pad, pinned-pinned with a node over
the sleeper) and a high-frequency behaviour no single mass gives (lumped_periodic's P1 mass is twice the
beam's); shared poles with position-dependent participation fit them all (8 pairs: 0.2-0.4 % rms error
10-2500 Hz), the per-step work is elementwise (no BLAS call) and each step is exact.

``sleeper_passing = false`` replaces the residues psi_j^2 and d by their averages over the bay: a
position-free model with the bay-averaged receptance and static flexibility, no parametric excitation.

Time stepping follows the beam engine (fmus/track/modal_beam_model.py): the modal force psi(xi(t)) F(t) is
taken linear across each step between its values at the two ends and each mode is stepped exactly. The
rail rate output is the rate along the moving wheel: 2 Re sum psi s' plus the convective change of the
readout over the step, 2 Re sum (psi(x1) - psi(x0)) s / h + (d(x1) F1 - d(x0) F0) / h.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fmus.parameters import ParameterSpec, defaults, flag, real, require_valid
from fmus.track.wheels import DEFAULT_WHEELS, require_wheel_arrays, wheel_count

FIT_TABLE = "lumped_modal"  # the TOML table of a parameter set file


def lumped_modal_parameter_specs() -> dict[str, ParameterSpec]:
    """The lumped_modal track's parameters with their defaults (the fitted table in its file)."""
    return {
        "fit_file": ParameterSpec(
            "", "", "parameter set file written by railcosim fit-lumped (TOML); empty: the shipped fit to the "
                    "default discrete_beam (UIC60, reference sheet supports)"),
        "sleeper_passing": flag(True, "position dependence along the bay; false: the bay-averaged model"),
        "first_sleeper_x_m": real(
            0.0, "m", "position of a sleeper along the track (the others every sleeper spacing of the fit)"),
    }


def lumped_modal_parameters() -> dict:
    """Default lumped_modal track (units in the keys)."""
    return defaults(lumped_modal_parameter_specs())


@dataclass(frozen=True)
class ModalTable:
    """A fitted parameter set: shared poles and the modal participation at positions across half a bay.

    positions_m (K,) uniform from 0 (over a sleeper) to sleeper_spacing_m / 2; poles (n,) complex
    (rad/s, Re < 0, Im >= 0); mode_shapes (K, n) complex psi_j(xi_k), with residue psi_j^2 (a real pole
    carries half its residue: the pole and its conjugate coincide); residual_compliance_m_per_N (K,).
    H(s; xi) = sum_j psi_j^2 / (s - p_j) + conj(psi_j)^2 / (s - conj(p_j)) + d.
    """

    sleeper_spacing_m: float
    positions_m: np.ndarray
    poles: np.ndarray
    mode_shapes: np.ndarray
    residual_compliance_m_per_N: np.ndarray
    source: str = ""

    def static_flexibility(self) -> np.ndarray:
        """g at the tabulated positions (m/N)."""
        return (-2 * (self.mode_shapes**2 / self.poles).real).sum(axis=1) + self.residual_compliance_m_per_N

    def receptance(self, freqs) -> np.ndarray:
        """(K, nf) complex point receptance at the tabulated positions (m/N)."""
        s = 2j * math.pi * np.atleast_1d(np.asarray(freqs, float))[None, :, None]
        r = self.mode_shapes[:, None, :] ** 2
        return (r / (s - self.poles) + np.conj(r) / (s - np.conj(self.poles))).sum(axis=2) \
            + self.residual_compliance_m_per_N[:, None]

    def bay_averaged(self) -> "ModalTable":
        """The same poles with the residues psi_j^2 and d averaged over the bay (trapezoid over the half bay)."""
        wts = np.full(len(self.positions_m), 1.0)
        wts[0] = wts[-1] = 0.5
        wts /= wts.sum()
        psi = np.sqrt(wts @ self.mode_shapes**2)
        d = float(wts @ self.residual_compliance_m_per_N)
        K = len(self.positions_m)
        return ModalTable(self.sleeper_spacing_m, self.positions_m, self.poles, np.tile(psi, (K, 1)), np.full(K, d),
                          self.source + " (bay-averaged)")


def _array(table: dict, key: str, where: str, ndim: int) -> np.ndarray:
    if key not in table:
        raise ValueError(f"{where}: missing key {FIT_TABLE}.{key}")
    try:
        a = np.asarray(table[key], float)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: {FIT_TABLE}.{key}: expected an array of numbers") from None
    if a.ndim != ndim or a.size == 0 or not np.all(np.isfinite(a)):
        raise ValueError(f"{where}: {FIT_TABLE}.{key}: expected a {'list' if ndim == 1 else 'list of lists'} "
                         f"of finite numbers, got shape {a.shape}")
    return a


def parse_table(text: str, where: str) -> ModalTable:
    """A ModalTable from the TOML text of a parameter set file; ValueError naming ``where`` and the key."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{where}: not a TOML file: {exc}") from None
    t = doc.get(FIT_TABLE)
    if not isinstance(t, dict):
        raise ValueError(f"{where}: expected a [{FIT_TABLE}] table (written by railcosim fit-lumped)")
    ls = t.get("sleeper_spacing_m")
    if not isinstance(ls, (int, float)) or not ls > 0:
        raise ValueError(f"{where}: {FIT_TABLE}.sleeper_spacing_m: expected a positive number, got {ls!r}")
    pos = _array(t, "positions_m", where, 1)
    fn = _array(t, "natural_frequencies_Hz", where, 1)
    zeta = _array(t, "damping_ratios", where, 1)
    psr = _array(t, "mode_shapes_real_sqrt_s_per_kg", where, 2)
    psi = _array(t, "mode_shapes_imag_sqrt_s_per_kg", where, 2)
    d = _array(t, "residual_compliance_m_per_N", where, 1)
    n, K = len(fn), len(pos)
    if len(zeta) != n or psr.shape != (K, n) or psi.shape != (K, n) or len(d) != K:
        raise ValueError(f"{where}: {FIT_TABLE}: inconsistent sizes: {n} natural frequencies, {len(zeta)} damping "
                         f"ratios, {K} positions, mode shapes {psr.shape} and {psi.shape} (expected ({K}, {n})), "
                         f"{len(d)} residual compliances")
    if K < 2 or abs(pos[0]) > 1e-12 or abs(pos[-1] - ls / 2) > 1e-9 * ls \
            or np.any(np.abs(np.diff(pos) - pos[1]) > 1e-9 * ls):
        raise ValueError(f"{where}: {FIT_TABLE}.positions_m: expected uniform positions from 0 to sleeper_spacing_m/2 "
                         f"= {ls / 2:g} m, got {pos.tolist()}")
    if np.any(fn <= 0) or np.any(zeta <= 0) or np.any(zeta > 1):
        raise ValueError(f"{where}: {FIT_TABLE}: expected natural frequencies > 0 and damping ratios in (0, 1]")
    w = 2 * math.pi * fn
    poles = -zeta * w + 1j * w * np.sqrt(np.maximum(1 - zeta**2, 0.0))
    return ModalTable(float(ls), pos, poles, psr + 1j * psi, d, str(t.get("source", "")))


def default_table_text() -> str:
    from fmus.track.lumped_modal_default import DEFAULT_FIT_TOML
    return DEFAULT_FIT_TOML


def load_table(fit_file: str) -> ModalTable:
    """The parameter set of ``fit_file`` (TOML path), or the shipped default for ''."""
    if not fit_file:
        return parse_table(default_table_text(), "lumped_modal default fit")
    path = Path(fit_file)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ValueError(f"fit_file {fit_file}: cannot read: {exc.strerror}") from None
    return parse_table(text, f"fit_file {fit_file}")


def readout_polynomials(table: ModalTable) -> np.ndarray:
    """Piecewise-cubic coefficients (K - 1, 4, 2n + 1) of [Re psi, Im psi, d] over the half bay, in powers of
    the distance from each table position (highest first): cubic Hermite interpolation (C1) with slopes by
    central differences, zero slope at mid-span (the bay is symmetric about it) and a one-sided
    second-order difference at the sleeper, where the deflection line has its kink (the mirror image has
    the opposite slope). numpy only: an FMU starts without importing scipy.interpolate."""
    y = np.column_stack([table.mode_shapes.real, table.mode_shapes.imag, table.residual_compliance_m_per_N])
    h = float(table.positions_m[1])
    m = np.zeros_like(y)
    m[1:-1] = (y[2:] - y[:-2]) / (2 * h)
    m[0] = (-3 * y[0] + 4 * y[1] - y[2]) / (2 * h) if len(y) > 2 else (y[1] - y[0]) / h
    dy = (y[1:] - y[:-1]) / h
    a2 = (3 * dy - 2 * m[:-1] - m[1:]) / h
    a3 = (m[:-1] + m[1:] - 2 * dy) / h**2
    return np.stack([a3, a2, m[:-1], y[:-1]], axis=1)


def step_coefficients(lam: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(e^(lam h), g0, g1) of the exact step of s' = lam s + b(t), b linear across h:
    s1 = e^(lam h) s0 + g0 b0 + g1 (b1 - b0), g0 = (e^(lam h) - 1)/lam, g1 = (e^(lam h) - 1 - lam h)/(lam^2 h)
    (series where |lam h| is small), as in the beam engine."""
    xh = lam * h
    em1 = np.expm1(xh)
    small = np.abs(xh) < 1e-2
    safe = np.where(small, 1.0, xh)
    g1 = np.where(small, h * (0.5 + xh / 6 + xh**2 / 24 + xh**3 / 120 + xh**4 / 720), (em1 - xh) / safe**2 * h)
    g0 = np.where(small, h * (1 + xh / 2 + xh**2 / 6 + xh**3 / 24 + xh**4 / 120), em1 / safe * h)
    return em1 + 1, g0, g1


class LumpedModalTrack:
    """Independent position-dependent modal models, one under each of ``n_wheels`` wheels.

    ``state['x']`` is flat (n_wheels * 2n,): per wheel the real and the imaginary parts of the complex modal
    coordinates s_j (s_j' = p_j s_j + psi_j(xi) F, z = 2 Re sum_j psi_j(xi) s_j + d(xi) F); ``state['s']``
    holds the same as a complex (n_wheels, n) array (what the steps use; ``rail`` reads it when given
    state['x'] itself). The other entries are the last loads and positions (both ends of the last step),
    step length and speeds, for the rate, and ``affine``: the end-of-step outputs as affine functions of
    the present loads (computed once per step; the coupling iterations then evaluate them for new loads).
    """

    def __init__(self, params: dict, n_wheels: int = DEFAULT_WHEELS):
        p = {**lumped_modal_parameters(), **params}
        require_valid(p, lumped_modal_parameter_specs(), "lumped_modal")
        self.p = p
        self.n_wheels = wheel_count(n_wheels, "lumped_modal")
        self.fitted = load_table(str(p["fit_file"]))
        self.table = self.fitted if p["sleeper_passing"] else self.fitted.bay_averaged()
        self.sleeper_spacing = self.table.sleeper_spacing_m
        self.lam = self.table.poles
        self.n_modes = len(self.lam)
        self.dxi = float(self.table.positions_m[1])
        self._coef = readout_polynomials(self.table)  # (K - 1, 4, 2n + 1)
        self._readout_cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
        self._steps: dict[float, tuple] = {}
        self.state = self._rest_state(np.zeros(self.n_wheels), np.zeros(self.n_wheels))

    # ----------------------------------------------------------------- position dependence
    def readout(self, x) -> tuple[np.ndarray, np.ndarray]:
        """psi (len(x), n) complex and d (len(x),) in m/N at track positions x (m), from the table (cubic Hermite).

        A pure function of x, cached for the last few position sets (they repeat across the coupling
        iterations of a step and between a step's end and the next step's start)."""
        x = np.asarray(x, float)
        key = x.tobytes()
        hit = self._readout_cache.get(key)
        if hit is not None:
            return hit
        ls = self.sleeper_spacing
        xi = np.mod(x - self.p["first_sleeper_x_m"], ls)
        u = np.minimum(xi, ls - xi)  # folded into the half bay
        k = np.minimum((u / self.dxi).astype(int), len(self._coef) - 1)
        t = (u - k * self.dxi)[:, None]
        c = self._coef[k]  # (len(x), 4, 2n + 1)
        vals = ((c[:, 0] * t + c[:, 1]) * t + c[:, 2]) * t + c[:, 3]
        n = self.n_modes
        hit = (vals[:, :n] + 1j * vals[:, n:2 * n], vals[:, 2 * n])
        if len(self._readout_cache) >= 6:
            self._readout_cache.pop(next(iter(self._readout_cache)))
        self._readout_cache[key] = hit
        return hit

    def static_flexibility(self, x) -> np.ndarray:
        """Static flexibility under wheels at x (m/N)."""
        psi, d = self.readout(x)
        return (-2 * (psi**2 / self.lam).real).sum(axis=1) + d

    def static_stiffness(self, x) -> np.ndarray:
        """Static stiffness under wheels at x (N/m)."""
        return 1.0 / self.static_flexibility(x)

    def receptance(self, x: float, freqs) -> np.ndarray:
        """Point receptance (m/N, complex) at a frozen load position x (m)."""
        s = 2j * math.pi * np.atleast_1d(np.asarray(freqs, float))[:, None]
        psi, d = self.readout([x])
        r = psi[0] ** 2
        return (r / (s - self.lam) + np.conj(r) / (s - np.conj(self.lam))).sum(axis=1) + d[0]

    # ----------------------------------------------------------------- TrackModel protocol
    def _rest_state(self, x: np.ndarray, F: np.ndarray) -> dict:
        nw = self.n_wheels
        return {"x": np.zeros(nw * 2 * self.n_modes), "s": np.zeros((nw, self.n_modes), complex),
                "F": F.copy(), "xw": x.copy(), "x_prev": x.copy(), "affine": np.zeros((4, nw)),
                "F_prev": F.copy(), "h": np.zeros(1), "v": np.zeros(nw)}

    def _complex(self, y: np.ndarray) -> np.ndarray:
        Y = np.asarray(y).reshape(self.n_wheels, 2, self.n_modes)
        return Y[:, 0] + 1j * Y[:, 1]

    @staticmethod
    def _real(S: np.ndarray) -> np.ndarray:
        return np.stack([S.real, S.imag], axis=1).ravel()

    def initialize(self, x: np.ndarray, F: np.ndarray) -> None:
        """Static equilibrium under loads F (N) at wheel positions x (m), one per wheel, at rest."""
        x, F = np.asarray(x, float), np.asarray(F, float)
        require_wheel_arrays("lumped_modal", self.n_wheels, x=x, F=F)
        self.state = self._rest_state(x, F)
        S = -self.readout(x)[0] * F[:, None] / self.lam
        self.state["x"], self.state["s"] = self._real(S), S
        self.state["affine"] = self._end_of_step_affine()

    def derivative(self, t: float, y: np.ndarray, x: np.ndarray, F: np.ndarray) -> np.ndarray:
        """d state['x']/dt for wheel positions x (m) and loads F (N)."""
        return self._real(self.lam * self._complex(y) + self.readout(x)[0] * np.asarray(F, float)[:, None])

    def rail(self, y: np.ndarray, x: np.ndarray, F: np.ndarray | None = None,
             v: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Rail displacement (m) and its rate along the moving wheel (m/s) under each wheel for state y.

        F: the present loads (default: the last given to initialize/advance). Rate: the material rate
        2 Re sum psi s' plus, at the end of a step (x = state['xw'], v not given), the change of the readout
        over the step, 2 Re sum (psi(x1) - psi(x0)) s / h + (d(x1) F1 - d(x0) F0) / h; otherwise the
        convective rate v d/dx of the readout (speeds v, default state['v']; central differences over a
        hundredth of a table interval).
        """
        x = np.asarray(x, float)
        F = self.state["F"] if F is None else np.asarray(F, float)
        if y is self.state["x"] and v is None and np.array_equal(x, self.state["xw"]):
            z0, z_F, vz0, vz_F = self.state["affine"]
            return z0 + z_F * F, vz0 + vz_F * F
        S = self.state["s"] if y is self.state["x"] else self._complex(y)
        psi, d = self.readout(x)
        PS = psi * S
        dF = d * F
        z = 2 * PS.sum(axis=1).real + dF
        material = psi * (self.lam * S + psi * F[:, None])
        h = float(self.state["h"][0])
        if v is None and h > 0 and np.array_equal(x, self.state["xw"]):
            psi0, d0 = self.readout(self.state["x_prev"])
            total = material + (PS - psi0 * S) / h
            return z, 2 * total.sum(axis=1).real + (dF - d0 * self.state["F_prev"]) / h
        v = self.state["v"] if v is None else np.asarray(v, float)
        e = 0.01 * self.dxi
        (psip, dp), (psim, dm) = self.readout(x + e), self.readout(x - e)
        conv = v * (2 * ((psip - psim) * S).sum(axis=1).real + (dp - dm) * F) / (2 * e)
        return z, 2 * material.sum(axis=1).real + conv

    def _end_of_step_affine(self) -> np.ndarray:
        """(4, n_wheels): the outputs at the end of the last step as affine functions of the present loads,
        z = z0 + z_F F and vz = vz0 + vz_F F (the general formulas of ``rail`` with x = state['xw'])."""
        st = self.state
        S = st["s"]
        psi, d = self.readout(st["xw"])
        PS = psi * S
        h = float(st["h"][0])
        vz0 = psi * self.lam * S
        vz_F = 2 * (psi * psi).sum(axis=1).real
        if h > 0:
            psi0, d0 = self.readout(st["x_prev"])
            vz0 = 2 * (vz0 + (PS - psi0 * S) / h).sum(axis=1).real - d0 * st["F_prev"] / h
            vz_F = vz_F + d / h
        else:
            vz0 = 2 * vz0.sum(axis=1).real
        return np.stack([2 * PS.sum(axis=1).real, d, vz0, vz_F])

    def advance(self, t: float, h: float, x0: np.ndarray, x1: np.ndarray, F0: np.ndarray, F1: np.ndarray) -> None:
        """Advance by h (s) with positions and loads linear from (x0, F0) to (x1, F1): the modal forces
        psi(x) F are taken linear across the step between their end values and integrated exactly."""
        x0, x1, F0, F1 = (np.asarray(a, float) for a in (x0, x1, F0, F1))
        h = float(h)
        if h not in self._steps:
            self._steps[h] = step_coefficients(self.lam, h)
        E, g0, g1 = self._steps[h]
        b0 = self.readout(x0)[0] * F0[:, None]
        b1 = self.readout(x1)[0] * F1[:, None]
        S = E * self.state["s"] + g0 * b0 + g1 * (b1 - b0)
        self.state = {"x": self._real(S), "s": S, "F": F1.copy(), "xw": x1.copy(), "x_prev": x0.copy(), "F_prev": F0.copy(),
                      "h": np.array([h]), "v": (x1 - x0) / h}
        self.state["affine"] = self._end_of_step_affine()
