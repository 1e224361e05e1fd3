"""Model set-up (rail compliance, wheel kernel) and the quasi-static rolling history.

Contract: :func:`build_models` meshes, assembles, factorises and computes the compliance matrices once
(tied and cracked rail, FE wheel). :func:`roll` then runs the wheel centre over ``cfg.positions``; every
position starts from the previous state (forces, contact/stick sets, tangential displacements), so the
friction history is carried position to position. The first position is loaded from the unloaded state.
:func:`run_variants` runs the tied reference and the requested crack variants and returns Δz(x) =
δ_cracked − δ_tied (m, positive = wheel lower, i.e. a dip) with K_I, K_II (Pa√m).
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Callable

import numpy as np
import scipy.sparse as sp

from . import contact, fe, geometry, sif
from .config import CrackConfig
from .wheel import RimKernel, rim_kernel

VARIANTS = ("closed", "gap")


@dataclasses.dataclass
class RailCompliance:
    """Compliance of one rail model over [surface p (ns), surface q (ns), crack λ (nc), crack τ (nc)]."""

    x: np.ndarray
    C: np.ndarray
    crack_s: np.ndarray
    crack_r: np.ndarray
    n_dofs: int
    seconds: dict

    @property
    def ns(self) -> int:
        return len(self.x)

    @property
    def nc(self) -> int:
        return len(self.crack_s)


@dataclasses.dataclass
class Models:
    """Everything the rolling needs, computed once."""

    cfg: CrackConfig
    tied: RailCompliance
    cracked: RailCompliance | None
    wheel: RimKernel
    mesh_seconds: float


def rail_compliance(cfg: CrackConfig, rail: geometry.RailMesh) -> RailCompliance:
    """Assemble (base clamped), factorise and compute the compliance of one rail mesh."""
    t0 = time.perf_counter()
    base = np.flatnonzero(np.isclose(rail.mesh.p[1], -rail.depth))
    model = fe.assemble(rail.mesh, cfg.E, cfg.nu, base)
    t1 = time.perf_counter()
    fac = fe.factorise(model)
    surf = fe.surface_nodes(model, rail)
    if rail.cracked:
        pairs = fe.crack_pairs(model, rail)
        B = sp.hstack([surf.B, pairs.B]).tocsc()
        s, r = pairs.s, pairs.r
    else:
        B, s, r = surf.B, np.zeros(0), np.zeros(0)
    t2 = time.perf_counter()
    C = fe.compliance(fac, B)
    t3 = time.perf_counter()
    return RailCompliance(surf.x, C, s, r, model.n_dofs,
                          {"assembly": t1 - t0, "factorisation": fac.seconds, "compliance": t3 - t2})


def build_models(cfg: CrackConfig, with_crack: bool = True) -> Models:
    """Mesh (once, shared by the tied and cracked rail), assemble, factorise, compliance; FE wheel kernel.

    ``with_crack=False`` builds the tied (uncracked) rail only; ``Models.cracked`` is then None.
    """
    t0 = time.perf_counter()
    tied_mesh, cracked_mesh = geometry.mesh_rail(cfg)
    t_mesh = time.perf_counter() - t0
    with fe.single_threaded_blas():
        tied = rail_compliance(cfg, tied_mesh)
        cracked = rail_compliance(cfg, cracked_mesh) if with_crack else None
        window = int(math.ceil(cfg.contact_halfwidth / cfg.node_spacing))
        step_nodes = int(round(cfg.step / cfg.node_spacing))
        wheel = rim_kernel(cfg, 2 * window + step_nodes + 2)
    if cracked is not None and not np.allclose(tied.x, cracked.x):
        raise RuntimeError("tied and cracked contact paths differ")
    return Models(cfg, tied, cracked, wheel, t_mesh)


@dataclasses.dataclass
class History:
    """Per-position results of one model (tied or a crack variant).

    x: wheel-centre positions (m). Surface arrays are over all contact-path nodes (x_nodes):
    p, q (N/m on the rail), status (0 free, 1 stick, 2 slip), slip increment dv (m). Crack arrays over
    the face pairs (crack_s from the mouth, crack_r to the tip): lam, tau (N/m), opening (m, incl. the
    initial gap), sliding (m, u₊ − u₋ along mouth→tip), closed (bool). delta: wheel-centre approach (m);
    drho: rigid tangential shift increment of the wheel surface (m); KI, KII (Pa√m, NaN for the tied
    model); iterations; solve_seconds per position.
    """

    name: str
    x: np.ndarray
    x_nodes: np.ndarray
    delta: np.ndarray
    drho: np.ndarray
    p: np.ndarray
    q: np.ndarray
    status: np.ndarray
    dv: np.ndarray
    crack_s: np.ndarray
    crack_r: np.ndarray
    lam: np.ndarray
    tau: np.ndarray
    opening: np.ndarray
    sliding: np.ndarray
    closed: np.ndarray
    KI: np.ndarray
    KII: np.ndarray
    iterations: np.ndarray
    solve_seconds: np.ndarray


def crack_gap(cfg: CrackConfig, variant: str, s: np.ndarray) -> np.ndarray:
    """Unloaded face gap (m) at distance s from the mouth: 0 ('closed') or linear mouth→tip ('gap')."""
    if variant == "closed":
        return np.zeros_like(s)
    if variant == "gap":
        return cfg.gap_mouth * np.clip(1.0 - s / cfg.crack_length, 0.0, 1.0)
    raise ValueError(f"unknown crack variant {variant!r}; valid: {', '.join(VARIANTS)}")


def roll(models: Models, variant: str | None, progress: Callable[[int], None] | None = None) -> History:
    """Roll the wheel over the window. ``variant`` None = tied reference, else 'closed' or 'gap'."""
    with fe.single_threaded_blas():
        return _roll(models, variant, progress)


def _roll(models: Models, variant: str | None, progress: Callable[[int], None] | None) -> History:
    cfg = models.cfg
    rail = models.tied if variant is None else models.cracked
    ns, nc = rail.ns, rail.nc
    xs = np.array(cfg.positions)
    xn = rail.x
    R = cfg.wheel_radius
    g_crack = crack_gap(cfg, variant, rail.crack_s) if variant else np.zeros(0)
    mu_faces = cfg.mu_faces if variant else 0.0
    if variant:
        sel_fit, L_fit = sif.fit_matrix(rail.crack_r, cfg.sif_fit_radius, cfg.sif_fit_inner)
        k_scale = cfg.E / (1 - cfg.nu ** 2) / 8.0 * math.sqrt(2 * math.pi)
    n_pos = len(xs)
    out = {k: np.zeros((n_pos, ns)) for k in ("p", "q", "dv")}
    status = np.zeros((n_pos, ns), dtype=np.int8)
    crack = {k: np.zeros((n_pos, nc)) for k in ("lam", "tau", "opening", "sliding")}
    closed_h = np.zeros((n_pos, nc), dtype=bool)
    scal = {k: np.full(n_pos, np.nan) for k in ("delta", "drho", "KI", "KII", "solve_seconds")}
    iters = np.zeros(n_pos, dtype=np.int64)

    f_prev = np.zeros(2 * ns + 2 * nc)  # global forces [p, q, lam, tau]
    prev_idx = np.zeros(0, dtype=np.int64)
    contact_g = np.zeros(ns, dtype=bool)
    stick_g = np.zeros(ns, dtype=bool)
    closed_g = np.zeros(nc, dtype=bool)
    cstick_g = np.zeros(nc, dtype=bool)
    crack_g = np.arange(2 * ns, 2 * ns + 2 * nc)
    wheel_cache: dict = {}
    first = True
    for n, c in enumerate(xs):
        t0 = time.perf_counter()
        i0 = int(np.searchsorted(xn, c - cfg.contact_halfwidth - 1e-12))
        i1 = int(np.searchsorted(xn, c + cfg.contact_halfwidth + 1e-12))
        idx = np.arange(i0, i1)
        if i0 == 0 or i1 == ns:
            raise ValueError("wheel window leaves the meshed contact path")
        g_idx = np.concatenate([idx, ns + idx, crack_g])
        key = (len(idx), i0 % 2)
        if key not in wheel_cache:
            wheel_cache[key] = models.wheel.block(idx, idx)
        A = rail.C[np.ix_(g_idx, g_idx)]
        m = len(idx)
        A[:2 * m, :2 * m] += wheel_cache[key]
        # previous tangential displacements at the new candidates (rail + wheel parts)
        prev_all = np.concatenate([prev_idx, ns + prev_idx, crack_g])
        r_prev = rail.C[np.ix_(g_idx, prev_all)] @ f_prev[prev_all]
        if len(prev_idx):
            r_prev[:2 * m] += models.wheel.block(idx, prev_idx) @ np.concatenate([f_prev[prev_idx], f_prev[ns + prev_idx]])
        d = xn[idx] - c
        gap_s = R - np.sqrt(R * R - d * d)
        prob = contact.Problem(A, gap_s, g_crack, r_prev[m:2 * m], r_prev[2 * m + nc:], cfg.load, cfg.mu, mu_faces)
        if first:
            a_h = math.sqrt(8 * cfg.load * R * (1 - cfg.nu ** 2) / (math.pi * cfg.E))
            contact_g[idx] = np.abs(d) < 0.8 * a_h
            stick_g[idx] = contact_g[idx]
            first = False
        try:
            sol = contact.solve(prob, contact_g[idx], stick_g[idx], closed_g.copy(), cstick_g.copy(), cfg.max_iterations)
        except contact.ContactError as exc:
            raise contact.ContactError(f"{variant or 'tied'} model at x = {c * 1e3:.4f} mm: {exc}") from exc
        f_new = np.zeros_like(f_prev)
        f_new[idx], f_new[ns + idx] = sol.p, sol.q
        f_new[crack_g] = np.concatenate([sol.lam, sol.tau])
        f_prev, prev_idx = f_new, idx
        contact_g[:] = False
        stick_g[:] = False
        contact_g[idx] = sol.stick | sol.slip
        stick_g[idx] = sol.stick
        closed_g, cstick_g = sol.crack_closed, sol.crack_stick
        out["p"][n, idx], out["q"][n, idx], out["dv"][n, idx] = sol.p, sol.q, sol.dv
        status[n, idx] = np.where(sol.stick, 1, np.where(sol.slip, 2, 0))
        scal["delta"][n], scal["drho"][n] = sol.delta, sol.drho
        iters[n] = sol.iterations
        if variant:
            crack["lam"][n], crack["tau"][n] = sol.lam, sol.tau
            crack["opening"][n] = sol.opening
            crack["sliding"][n] = prob.w_prev + sol.dw
            closed_h[n] = sol.crack_closed
            du_n = sol.opening - g_crack
            scal["KI"][n] = k_scale * (L_fit @ du_n[sel_fit])
            scal["KII"][n] = k_scale * (L_fit @ crack["sliding"][n][sel_fit])
        scal["solve_seconds"][n] = time.perf_counter() - t0
        if progress is not None:
            progress(1)
    return History(variant or "tied", xs, xn, scal["delta"], scal["drho"], out["p"], out["q"], status, out["dv"],
                   rail.crack_s, rail.crack_r, crack["lam"], crack["tau"], crack["opening"], crack["sliding"], closed_h,
                   scal["KI"], scal["KII"], iters, scal["solve_seconds"])


@dataclasses.dataclass
class Result:
    """Δz(x) and K(x) per variant, with the full histories (tied reference included)."""

    x: np.ndarray
    dz: dict
    KI: dict
    KII: dict
    histories: dict
    seconds: dict


def run_variants(models: Models, variants: tuple[str, ...], progress: Callable[[int], None] | None = None) -> Result:
    """Tied reference plus each crack variant; Δz = δ_variant − δ_tied at the same positions and load."""
    for v in variants:
        crack_gap(models.cfg, v, np.zeros(1))
    seconds = {}
    t0 = time.perf_counter()
    tied = roll(models, None, progress)
    seconds["tied"] = time.perf_counter() - t0
    hist = {"tied": tied}
    dz, KI, KII = {}, {}, {}
    for v in variants:
        t0 = time.perf_counter()
        hv = roll(models, v, progress)
        seconds[v] = time.perf_counter() - t0
        hist[v] = hv
        dz[v] = hv.delta - tied.delta
        KI[v], KII[v] = hv.KI, hv.KII
    return Result(tied.x, dz, KI, KII, hist, seconds)
