"""P2 plane-strain finite elements (scikit-fem) and compliance (flexibility) matrices.

Generalised forces: a contact quantity (surface normal/tangential force at a node, crack-pair normal/
tangential force) is a column of a sparse operator B (n_dofs × n_gen) mapping it to nodal forces; its
conjugate generalised displacement is Bᵀu. The compliance matrix is C = Bᵀ K⁻¹ B (m/(N/m) = m²/N per unit
thickness), computed once from one factorisation of the clamped stiffness by block right-hand-side solves.

Sign conventions (rail, z up): surface normal force p pushes the rail down (column −e_z), its conjugate is
the downward surface displacement; surface tangential force q acts along +x. Crack pair: normal force λ
(compression) acts as +n on face + and −n on face −, conjugate = opening (u₊ − u₋)·n; tangential force τ
acts as +e_t on face + and −e_t on face −, conjugate = sliding (u₊ − u₋)·e_t.
"""

from __future__ import annotations

import contextlib
import dataclasses
import time

import numpy as np
import scipy.sparse as sp

from .geometry import RailMesh, TriMesh


def single_threaded_blas():
    """Context limiting OpenBLAS to one thread (threadpoolctl, if installed).

    On this 2-core machine, shared with other jobs, OpenBLAS's spinning worker threads made the block
    solves and the per-position dense solves 5–10× slower; one thread is never much slower here.
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return contextlib.nullcontext()
    import scipy.linalg  # noqa: F401  (load every BLAS the solves use before limiting them)
    import scipy.sparse.linalg  # noqa: F401

    return threadpool_limits(1, user_api="blas")


@dataclasses.dataclass
class Model:
    """Assembled stiffness of one body with its mesh, basis and clamped dofs."""

    mesh: TriMesh
    basis: object
    K: sp.csr_matrix
    fixed: np.ndarray
    facet_of: dict

    @property
    def n_dofs(self) -> int:
        return self.K.shape[0]

    def vertex_dofs(self, v: np.ndarray) -> np.ndarray:
        """(len(v), 2) x/z dof indices of vertices v."""
        return self.basis.nodal_dofs[:, np.asarray(v)].T

    def edge_dofs(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(len(a), 2) x/z dof indices of the midside nodes of edges (a_i, b_i); KeyError if no such edge."""
        f = np.array([self.facet_of[(min(i, j), max(i, j))] for i, j in zip(np.asarray(a), np.asarray(b))], dtype=np.int64)
        return self.basis.facet_dofs[:, f].T


def assemble(mesh: TriMesh, E: float, nu: float, clamp_vertices: np.ndarray) -> Model:
    """Assemble the P2 plane-strain stiffness (N/m per unit thickness per m) of a linear-geometry mesh.

    ``clamp_vertices``: vertices whose boundary edges (both ends clamped) and nodes get u = 0.
    """
    from skfem import Basis, BilinearForm, ElementTriP2, ElementVector, MeshTri
    from skfem.models.elasticity import lame_parameters, linear_elasticity

    m = MeshTri(np.ascontiguousarray(mesh.p, dtype=float), np.ascontiguousarray(mesh.t))
    basis = Basis(m, ElementVector(ElementTriP2()), intorder=4)
    lam, mu = lame_parameters(E, nu)
    K = BilinearForm(linear_elasticity(lam, mu)).assemble(basis).tocsr()
    is_clamped = np.zeros(mesh.p.shape[1], dtype=bool)
    is_clamped[clamp_vertices] = True
    bf = m.boundary_facets()
    clamp_facets = bf[is_clamped[m.facets[0, bf]] & is_clamped[m.facets[1, bf]]]
    fixed = np.unique(np.concatenate([basis.get_dofs(clamp_facets).all(), basis.nodal_dofs[:, clamp_vertices].ravel()]))
    facet_of = {(int(a), int(b)): k for k, (a, b) in enumerate(np.sort(m.facets, axis=0).T)}
    return Model(mesh, basis, K, fixed, facet_of)


@dataclasses.dataclass
class Factorised:
    """Sparse LU of the free-free block of K (scipy SuperLU, symmetric mode)."""

    lu: object
    free: np.ndarray
    n_dofs: int
    seconds: float

    def solve(self, F: np.ndarray) -> np.ndarray:
        """Displacements (m) for nodal loads F (n_dofs,) or (n_dofs, k); clamped dofs are 0."""
        F = np.asarray(F, dtype=float)
        u = np.zeros_like(F)
        u[self.free] = self.lu.solve(np.ascontiguousarray(F[self.free]))
        return u


def factorise(model: Model) -> Factorised:
    """Factorise the clamped stiffness once (SuperLU with a symmetric ordering and diagonal pivots)."""
    from scipy.sparse.linalg import splu

    t0 = time.perf_counter()
    free = np.setdiff1d(np.arange(model.n_dofs), model.fixed)
    Kff = model.K[free][:, free].tocsc()
    lu = splu(Kff, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    return Factorised(lu, free, model.n_dofs, time.perf_counter() - t0)


def compliance(fac: Factorised, B: sp.spmatrix, block: int = 96) -> np.ndarray:
    """C = Bᵀ K⁻¹ B (dense, symmetrised) by block solves of ``block`` right-hand sides at a time."""
    Bf = sp.csc_matrix(B)[fac.free]
    BfT = Bf.T.tocsr()
    n = B.shape[1]
    C = np.empty((n, n))
    for j0 in range(0, n, block):
        j1 = min(n, j0 + block)
        X = fac.lu.solve(np.asfortranarray(Bf[:, j0:j1].toarray()))
        C[:, j0:j1] = BfT @ X
    return 0.5 * (C + C.T)


@dataclasses.dataclass(frozen=True)
class SurfaceNodes:
    """P2 nodes of the contact path, sorted by x (vertices at even, midsides at odd positions).

    x: positions (m); B: (n_dofs, 2n) operator, columns [normal forces of all nodes, tangential forces].
    The crack mouth is one node whose force is shared equally by the two mouth vertices of the cracked mesh.
    """

    x: np.ndarray
    B: sp.csc_matrix


def surface_nodes(model: Model, rail: RailMesh, tol: float = 1e-9) -> SurfaceNodes:
    """Operator of the contact-path nodes z = 0, x_lo ≤ x ≤ x_hi."""
    p = rail.mesh.p
    on = np.flatnonzero((np.abs(p[1]) < tol) & (p[0] > rail.x_lo - tol) & (p[0] < rail.x_hi + tol))
    mouth = {int(rail.crack_minus[0]), int(rail.crack_plus[0])}
    order = on[np.argsort(p[0, on], kind="stable")]
    verts: list[list[int]] = []
    for v in order:
        if verts and int(v) in mouth and verts[-1][0] in mouth:
            verts[-1].append(int(v))
        else:
            verts.append([int(v)])
    rows, cols, vals, xs = [], [], [], []
    node = 0

    def add(dof_pairs, weight, x):
        nonlocal node
        for dx, dz in dof_pairs:
            rows.extend([dz, dx])
            cols.extend([node, -1 - node])  # tangential columns fixed up below
            vals.extend([-weight, weight])
        xs.append(x)
        node += 1

    for i, group in enumerate(verts):
        add(model.vertex_dofs(group), 1.0 / len(group), p[0, group[0]])
        if i + 1 < len(verts):
            nxt = verts[i + 1]
            pair = next((a, b) for a in group for b in nxt if (min(a, b), max(a, b)) in model.facet_of)
            add(model.edge_dofs([pair[0]], [pair[1]]), 1.0, 0.5 * (p[0, pair[0]] + p[0, pair[1]]))
    n = node
    cols = np.array(cols)
    cols = np.where(cols >= 0, cols, n + (-1 - cols))
    B = sp.csc_matrix((vals, (rows, cols)), shape=(model.n_dofs, 2 * n))
    x = np.array(xs)
    h = np.diff(x)
    if np.ptp(h) > 1e-6 * h.mean():
        raise RuntimeError("contact-path nodes are not uniformly spaced")
    return SurfaceNodes(x, B)


@dataclasses.dataclass(frozen=True)
class CrackPairs:
    """Crack-face node pairs mouth → tip (tip excluded).

    s: distance from the mouth along the crack (m); r: distance to the tip (m); B: (n_dofs, 2n) operator,
    columns [normal (opening) forces, tangential (sliding) forces].
    """

    s: np.ndarray
    r: np.ndarray
    B: sp.csc_matrix


def crack_pairs(model: Model, rail: RailMesh) -> CrackPairs:
    """Operator of the crack-face pairs of a cracked mesh (vertices and edge midpoints)."""
    if not rail.cracked:
        raise ValueError("the tied mesh has no crack faces")
    p = rail.mesh.p
    minus = np.append(rail.crack_minus, rail.tip)
    plus = np.append(rail.crack_plus, rail.tip)
    dm = np.vstack([model.vertex_dofs(rail.crack_minus), model.edge_dofs(minus[:-1], minus[1:])])
    dp = np.vstack([model.vertex_dofs(rail.crack_plus), model.edge_dofs(plus[:-1], plus[1:])])
    xy = np.hstack([p[:, rail.crack_minus], 0.5 * (p[:, minus[:-1]] + p[:, minus[1:]])])
    s = xy.T @ rail.e_t
    order = np.argsort(s)
    dm, dp, s = dm[order], dp[order], s[order]
    n = len(s)
    rows, cols, vals = [], [], []
    for k in range(n):
        for vec, col in ((rail.n, k), (rail.e_t, n + k)):
            for comp in range(2):
                rows += [dp[k, comp], dm[k, comp]]
                cols += [col, col]
                vals += [vec[comp], -vec[comp]]
    B = sp.csc_matrix((vals, (rows, cols)), shape=(model.n_dofs, 2 * n))
    tip_s = float(p[:, rail.tip] @ rail.e_t)
    return CrackPairs(s, tip_s - s, B)


def nodal_pressure(forces: np.ndarray, h: float) -> np.ndarray:
    """Traction (Pa) at uniformly spaced P2 line nodes from consistent nodal forces (N/m), M p = f.

    ``forces``: (n,) or (n, k) with n odd (vertex, midside, vertex, ...); h is the element length (m).
    """
    from scipy.sparse.linalg import spsolve

    n = len(forces)
    if n % 2 == 0:
        raise ValueError("P2 line nodes come in odd numbers")
    me = h / 30.0 * np.array([[4.0, 2.0, -1.0], [2.0, 16.0, 2.0], [-1.0, 2.0, 4.0]])
    rows, cols, vals = [], [], []
    for e in range((n - 1) // 2):
        idx = [2 * e, 2 * e + 1, 2 * e + 2]
        for i in range(3):
            for j in range(3):
                rows.append(idx[i])
                cols.append(idx[j])
                vals.append(me[i, j])
    M = sp.csc_matrix((vals, (rows, cols)), shape=(n, n))
    return spsolve(M, np.asarray(forces, dtype=float))
