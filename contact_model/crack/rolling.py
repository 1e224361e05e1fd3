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
from collections.abc import Callable
from pathlib import Path

import numpy as np

from contact_model import array_cache

from . import cache, contact, fe, geometry, sif, wheel
from .config import CrackConfig
from .wheel import RimKernel

VARIANTS = ("closed", "gap")


@dataclasses.dataclass
class Models:
    """Everything the rolling needs, computed once (or read from the compliance cache).

    cache: the cache folder used (None when disabled); mesh_seconds: meshing the rail and the wheel.
    """

    cfg: CrackConfig
    tied: fe.RailCompliance
    cracked: fe.RailCompliance | None
    wheel: RimKernel
    mesh_seconds: float
    cache: Path | None = None

    def summary(self) -> list[str]:
        """One line per compliance: size, how it was obtained (factorisation or cache) and seconds."""
        parts = [(name, rc, f"{rc.C.shape[0]} columns", fe.FACTORISATION_NAMES[rc.factorisation])
                 for name, rc in (("tied rail", self.tied), ("cracked rail", self.cracked)) if rc is not None]
        parts.append(("FE wheel", self.wheel, f"kernel of ±{self.wheel.max_offset} nodes", "SuperLU, 4 solves"))
        lines = []
        for name, part, size, how in parts:
            if "cache" in part.seconds:
                lines.append(f"{name}: {size}, {part.n_dofs} dofs, read from the cache in "
                             f"{part.seconds['cache']:.2f} s (computed by {how})")
            else:
                lines.append(f"{name}: {size}, {part.n_dofs} dofs, {how}, {sum(part.seconds.values()):.1f} s")
        lines.append(f"compliance cache: {self.cache if self.cache is not None else 'disabled'}")
        return lines


def wheel_offsets(cfg: CrackConfig) -> int:
    """Largest node offset the rolling asks of the wheel kernel: the candidate window and one step."""
    window = math.ceil(cfg.contact_halfwidth / cfg.node_spacing)
    return 2 * window + round(cfg.step / cfg.node_spacing) + 2


def build_models(cfg: CrackConfig, with_crack: bool = True, factorisation: str = "auto",
                 cache_dir: str | Path | None = "auto") -> Models:
    """Mesh (once, shared by the tied and cracked rail), assemble, factorise, compliance; FE wheel kernel.

    ``with_crack=False`` builds the tied (uncracked) rail only; ``Models.cracked`` is then None.
    ``factorisation``: 'auto', 'cholmod' or 'superlu' (see :func:`fe.compliance`). ``cache_dir``: 'auto'
    (the default location, :mod:`.cache`), None (no cache) or a folder. A compliance is read from the
    cache when its key matches: the mesh (every array of the rail or wheel mesh), E, ν, the wheel
    kernel's size, the scikit-fem version and the source of the FE modules (fe.py, wheel.py).
    """
    fe.resolve_factorisation(factorisation)
    store = cache.resolve(cache_dir)
    code = cache.code_version(fe, wheel)
    t0 = time.perf_counter()
    tied_mesh, cracked_mesh = geometry.mesh_rail(cfg)
    max_offset = wheel_offsets(cfg)
    wheel_mesh = wheel.wheel_mesh(cfg, max_offset)
    t_mesh = time.perf_counter() - t0

    def rail(mesh):
        return _cached(store, "rail", (code, *_key_parts(mesh), cfg.E, cfg.nu), fe.RailCompliance.from_arrays,
                       lambda: fe.rail_compliance(mesh, cfg.E, cfg.nu, factorisation))

    with fe.single_threaded_blas():
        tied = rail(tied_mesh)
        cracked = rail(cracked_mesh) if with_crack else None
        rim = _cached(store, "wheel", (code, *_key_parts(wheel_mesh), cfg.E, cfg.nu, max_offset),
                      wheel.RimKernel.from_arrays, lambda: wheel.rim_kernel(wheel_mesh, cfg.E, cfg.nu, max_offset))
    if cracked is not None and not np.allclose(tied.x, cracked.x):
        raise RuntimeError("tied and cracked contact paths differ")
    return Models(cfg, tied, cracked, rim, t_mesh, store.root if store is not None else None)


def _key_parts(obj) -> list:
    """Every array, number and flag of a (nested) mesh dataclass, in field order, for the cache key."""
    import skfem

    parts: list = [type(obj).__name__, f"scikit-fem {skfem.__version__}"]
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            parts += _key_parts(value)
        else:
            parts += [f.name, np.asarray(value) if isinstance(value, (np.ndarray, list, tuple)) else value]
    return parts


def _cached(store: array_cache.ArrayCache | None, kind: str, parts, from_arrays, compute):
    """compute() unless the cache holds the entry for ``parts``; a computed entry is stored."""
    if store is None:
        return compute()
    entry_key = array_cache.key(*parts)
    t0 = time.perf_counter()
    arrays = store.load(kind, entry_key)
    if arrays is not None:
        return from_arrays(arrays, {"cache": time.perf_counter() - t0})
    result = compute()
    store.store(kind, entry_key, result.to_arrays())
    return result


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
    j0 = j1 = 0  # previous candidate window [j0, j1)
    contact_g = np.zeros(ns, dtype=bool)
    stick_g = np.zeros(ns, dtype=bool)
    sign_g = np.zeros(ns)
    closed_g = np.zeros(nc, dtype=bool)
    cstick_g = np.zeros(nc, dtype=bool)
    csign_g = np.zeros(nc)
    crack_g = slice(2 * ns, 2 * ns + 2 * nc)
    C = rail.C
    wheel_blocks: dict = {}
    shift = round(cfg.step / cfg.node_spacing)
    for n, c in enumerate(xs):
        t0 = time.perf_counter()
        i0 = int(np.searchsorted(xn, c - cfg.contact_halfwidth - 1e-12))
        i1 = int(np.searchsorted(xn, c + cfg.contact_halfwidth + 1e-12))
        if i0 == 0 or i1 == ns:
            raise ValueError("wheel window leaves the meshed contact path")
        idx = np.arange(i0, i1)
        m = i1 - i0
        # compliance over the candidates [p, q] and all crack pairs [lam, tau]: rail blocks by slices, plus the
        # wheel's kernel (which depends only on the window's length and parity)
        rows = (slice(i0, i1), slice(ns + i0, ns + i1), crack_g)
        local = (slice(0, m), slice(m, 2 * m), slice(2 * m, 2 * m + 2 * nc))
        A = np.empty((2 * m + 2 * nc, 2 * m + 2 * nc))
        for la, ra in zip(local, rows):
            for lb, rb in zip(local, rows):
                A[la, lb] = C[ra, rb]
        key = (m, i0 % 2)
        if key not in wheel_blocks:
            wheel_blocks[key] = models.wheel.block(idx, idx)
        A[:2 * m, :2 * m] += wheel_blocks[key]
        # tangential displacements (rail + wheel) at the new candidates and crack pairs due to the previous forces
        prev = (slice(j0, j1), slice(ns + j0, ns + j1), crack_g)
        v_prev = sum(C[rows[1], pc] @ f_prev[pc] for pc in prev)
        w_prev = sum(C[2 * ns + nc:, pc] @ f_prev[pc] for pc in prev)
        if j1 > j0:
            key = (m, i0 % 2, j1 - j0, j0 - i0)
            if key not in wheel_blocks:
                wheel_blocks[key] = models.wheel.block(idx, np.arange(j0, j1))[m:]
            v_prev = v_prev + wheel_blocks[key] @ np.concatenate([f_prev[j0:j1], f_prev[ns + j0:ns + j1]])
        d = xn[idx] - c
        gap_s = R - np.sqrt(R * R - d * d)
        prob = contact.Problem(A, gap_s, g_crack, v_prev, w_prev, cfg.load, cfg.mu, mu_faces)
        if n == 0:  # start from sticking Hertz contact
            a_h = math.sqrt(8 * cfg.load * R * (1 - cfg.nu ** 2) / (math.pi * cfg.E))
            start = (np.abs(d) < 0.8 * a_h, np.abs(d) < 0.8 * a_h, np.zeros(m))
        else:  # the previous position's sets and slip directions, moved with the wheel
            start = tuple(_moved(a, i0, i1, shift) for a in (contact_g, stick_g, sign_g))
        try:
            sol = contact.solve(prob, start[0], start[1], closed_g, cstick_g, cfg.max_iterations, start[2], csign_g)
        except contact.ContactError as exc:
            raise contact.ContactError(f"{variant or 'tied'} model at x = {c * 1e3:.4f} mm: {exc}") from exc
        f_prev = np.zeros_like(f_prev)
        f_prev[i0:i1], f_prev[ns + i0:ns + i1] = sol.p, sol.q
        f_prev[crack_g] = np.concatenate([sol.lam, sol.tau])
        j0, j1 = i0, i1
        contact_g[:] = False
        stick_g[:] = False
        sign_g[:] = 0.0
        contact_g[i0:i1] = sol.stick | sol.slip
        stick_g[i0:i1] = sol.stick
        sign_g[i0:i1] = sol.slip_sign
        closed_g, cstick_g, csign_g = sol.crack_closed, sol.crack_stick, sol.crack_slip_sign
        out["p"][n, i0:i1], out["q"][n, i0:i1], out["dv"][n, i0:i1] = sol.p, sol.q, sol.dv
        status[n, i0:i1] = np.where(sol.stick, 1, np.where(sol.slip, 2, 0))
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


def _moved(a: np.ndarray, i0: int, i1: int, shift: int) -> np.ndarray:
    """a[i0 − shift : i1 − shift], i.e. the values of window [i0, i1) moved ``shift`` nodes back, zero-padded."""
    lo = max(i0 - shift, 0)
    return np.concatenate([np.zeros(lo - (i0 - shift), dtype=a.dtype), a[lo:i1 - shift]])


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
