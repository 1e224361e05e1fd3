"""P2 plane-strain finite elements (scikit-fem) and compliance (flexibility) matrices.

Generalised forces: a contact quantity (surface normal/tangential force at a node, crack-pair normal/
tangential force) is a column of a sparse operator B (n_dofs × n_gen) mapping it to nodal forces; its
conjugate generalised displacement is Bᵀu. The compliance matrix is C = Bᵀ K⁻¹ B (m/(N/m) = m²/N per unit
thickness), computed once per model: with CHOLMOD (scikit-sparse, when installed) as WᵀW, W = L⁻¹PB by
sparse forward solves, otherwise with SuperLU by block right-hand-side solves (:func:`compliance`).
:func:`rail_compliance` is the whole chain for one rail mesh.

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
    # load every BLAS the solves use before limiting them
    import scipy.linalg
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
    free = free_dofs(model)
    Kff = model.K[free][:, free].tocsc()
    lu = splu(Kff, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    return Factorised(lu, free, model.n_dofs, time.perf_counter() - t0)


def free_dofs(model: Model) -> np.ndarray:
    """Indices of the dofs that are not clamped, ascending."""
    return np.setdiff1d(np.arange(model.n_dofs), model.fixed)


FACTORISATIONS = ("cholmod", "superlu")
FACTORISATION_NAMES = {
    "cholmod": "CHOLMOD supernodal Cholesky (scikit-sparse), sparse forward solves",
    "superlu": "SuperLU sparse LU, block solves (scipy)",
}


def cholmod_available() -> bool:
    """True when scikit-sparse's CHOLMOD binding imports (it needs SuiteSparse's libcholmod)."""
    try:
        import sksparse.cholmod  # noqa: F401
    except ImportError:
        return False
    return True


def resolve_factorisation(name: str) -> str:
    """'auto' -> 'cholmod' if available else 'superlu'; 'cholmod' without scikit-sparse is a ValueError."""
    if name == "auto":
        return "cholmod" if cholmod_available() else "superlu"
    if name not in FACTORISATIONS:
        raise ValueError(f"factorisation {name!r}: expected auto, {' or '.join(FACTORISATIONS)}")
    if name == "cholmod" and not cholmod_available():
        raise ValueError("factorisation 'cholmod' needs scikit-sparse (pip install -e \".[cholmod]\" after "
                         "apt-get install libsuitesparse-dev); use 'auto' or 'superlu'")
    return name


@dataclasses.dataclass
class Compliance:
    """C = Bᵀ K⁻¹ B (m²/N per unit thickness, dense, symmetric), the factorisation that computed it and
    the seconds of its two stages ('factorisation', 'compliance')."""

    C: np.ndarray
    factorisation: str
    seconds: dict


def compliance(model: Model, B: sp.spmatrix, factorisation: str = "auto") -> Compliance:
    """Compliance of the generalised forces B (n_dofs × n) of a clamped model.

    ``factorisation``: 'cholmod' (sparse forward solves, see :func:`_cholmod_compliance`), 'superlu'
    (one LU, block solves of 96 right-hand sides) or 'auto' (CHOLMOD when scikit-sparse is installed).
    Both give the same matrix to round-off.
    """
    method = resolve_factorisation(factorisation)
    free = free_dofs(model)
    Bf = sp.csc_matrix(B)[free]
    if method == "cholmod":
        C, seconds = _cholmod_compliance(model.K[free][:, free].tocsc(), Bf.tocsc())
    else:
        C, seconds = _superlu_compliance(factorise(model), Bf)
    return Compliance(C, method, seconds)


def _superlu_compliance(fac: Factorised, Bf: sp.csc_matrix, block: int = 96) -> tuple[np.ndarray, dict]:
    t0 = time.perf_counter()
    BfT = Bf.T.tocsr()
    n = Bf.shape[1]
    C = np.empty((n, n))
    for j0 in range(0, n, block):
        j1 = min(n, j0 + block)
        X = fac.lu.solve(np.asfortranarray(Bf[:, j0:j1].toarray()))
        C[:, j0:j1] = BfT @ X
    C = 0.5 * (C + C.T)
    return C, {"factorisation": fac.seconds, "compliance": time.perf_counter() - t0}


def _cholmod_compliance(Kff: sp.csc_matrix, Bf: sp.csc_matrix, block: int = 64) -> tuple[np.ndarray, dict]:
    """C = WᵀW with W = L⁻¹ P B, from CHOLMOD's supernodal Cholesky L Lᵀ = P K Pᵀ (METIS ordering).

    W is sparse: column j is nonzero only on the elimination-tree ancestors of the rows P B[:, j] loads
    (≈2 % of the dofs here). Columns are taken in blocks of ``block`` whose loaded rows lie close in the
    tree; each block's forward solve runs on the principal submatrix of L over the ancestors of its
    loaded rows (closed under ancestors, so it is lower triangular and exact), dense, and the products
    WᵀW are formed block by block over the rows two blocks share.
    """
    from scipy.linalg import solve_triangular
    from sksparse.cholmod import CholmodNotInstalledError, cholesky

    t0 = time.perf_counter()
    try:
        factor = cholesky(Kff, mode="supernodal", ordering_method="metis")
    except CholmodNotInstalledError:  # SuiteSparse built without METIS
        factor = cholesky(Kff, mode="supernodal", ordering_method="amd")
    L = sp.csc_matrix(factor.L())
    L.sort_indices()
    PB = sp.csc_matrix(factor.apply_P(Bf))
    PB.sort_indices()
    t1 = time.perf_counter()
    N, n = PB.shape
    counts = np.diff(L.indptr)
    parent = np.where(counts > 1, L.indices[np.minimum(L.indptr[:-1] + 1, L.nnz - 1)], -1)
    first_row = np.array([PB.indices[PB.indptr[j]] if PB.indptr[j + 1] > PB.indptr[j] else N for j in range(n)])
    order = np.argsort(first_row, kind="stable")
    blocks = []
    for cols in (order[i:i + block] for i in range(0, n, block)):
        Bg = PB[:, cols].tocoo()
        rows = _ancestors(parent, Bg.row)
        local = np.full(N, -1, dtype=np.int64)
        local[rows] = np.arange(len(rows))
        Lg = L[:, rows]
        Lg = sp.csc_matrix((Lg.data, local[Lg.indices], Lg.indptr), shape=(len(rows), len(rows))).toarray()
        rhs = np.zeros((len(rows), len(cols)))
        rhs[local[Bg.row], Bg.col] = Bg.data
        blocks.append((cols, rows, solve_triangular(Lg, rhs, lower=True, check_finite=False)))
    C = np.empty((n, n))
    for a, (ca, ra, Wa) in enumerate(blocks):
        for cb, rb, Wb in blocks[a:]:
            _, ia, ib = np.intersect1d(ra, rb, assume_unique=True, return_indices=True)
            X = Wa[ia].T @ Wb[ib]
            C[np.ix_(ca, cb)] = X
            C[np.ix_(cb, ca)] = X.T
    C = 0.5 * (C + C.T)
    return C, {"factorisation": t1 - t0, "compliance": time.perf_counter() - t1}


def _ancestors(parent: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Sorted union of ``rows`` and all their ancestors in the elimination tree ``parent`` (−1 = root)."""
    seen = np.zeros(len(parent), dtype=bool)
    current = np.unique(rows)
    seen[current] = True
    while current.size:
        current = parent[current]
        current = np.unique(current[current >= 0])
        current = current[~seen[current]]
        seen[current] = True
    return np.flatnonzero(seen)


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


@dataclasses.dataclass
class RailCompliance:
    """Compliance of one rail model over [surface p (ns), surface q (ns), crack λ (nc), crack τ (nc)].

    x: contact-path node positions (m); crack_s, crack_r: face pairs' distances from the mouth and to the
    tip (m, empty for the tied rail); factorisation: the method that computed C; seconds: the stages of
    this run ('assembly', 'factorisation', 'compliance', or 'cache' when C was read from the cache).
    """

    x: np.ndarray
    C: np.ndarray
    crack_s: np.ndarray
    crack_r: np.ndarray
    n_dofs: int
    factorisation: str
    seconds: dict

    @property
    def ns(self) -> int:
        return len(self.x)

    @property
    def nc(self) -> int:
        return len(self.crack_s)

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The fields as named arrays (for the compliance cache); inverse of :meth:`from_arrays`."""
        return {"x": self.x, "C": self.C, "crack_s": self.crack_s, "crack_r": self.crack_r,
                "n_dofs": np.array(self.n_dofs), "factorisation": np.array(self.factorisation)}

    @classmethod
    def from_arrays(cls, a: dict[str, np.ndarray], seconds: dict) -> RailCompliance:
        return cls(a["x"], a["C"], a["crack_s"], a["crack_r"], int(a["n_dofs"]), str(a["factorisation"]), seconds)


def rail_compliance(rail: RailMesh, E: float, nu: float, factorisation: str = "auto") -> RailCompliance:
    """Assemble (base clamped) and compute the compliance of one rail mesh (E in Pa)."""
    t0 = time.perf_counter()
    base = np.flatnonzero(np.isclose(rail.mesh.p[1], -rail.depth))
    model = assemble(rail.mesh, E, nu, base)
    surf = surface_nodes(model, rail)
    if rail.cracked:
        pairs = crack_pairs(model, rail)
        B = sp.hstack([surf.B, pairs.B]).tocsc()
        s, r = pairs.s, pairs.r
    else:
        B, s, r = surf.B, np.zeros(0), np.zeros(0)
    t1 = time.perf_counter()
    comp = compliance(model, B, factorisation)
    return RailCompliance(surf.x, comp.C, s, r, model.n_dofs, comp.factorisation,
                          {"assembly": t1 - t0, **comp.seconds})
