"""Rim compliance of the FE wheel as a shift-invariant kernel.

The wheel is a plane-strain disk (radius R, hub clamped) meshed with the same uniform P2 division along
its bottom arc as the rail's contact path. By rotational symmetry its surface compliance near the
bottom depends only on the node offset and on the parity of the loaded node (P2 vertex or midside), so
one set of kernel rows G[parity, offset] (2×2 blocks: normal, tangential) serves every rolling
position. Wheel forces are the reactions of the rail's: +p e_z and −q e_x; the conjugate displacements
(u_z, −u_x) then add directly to the rail's compliance in the node-to-node contact.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import scipy.sparse as sp

from . import fe, geometry
from .config import CrackConfig


@dataclasses.dataclass(frozen=True)
class RimKernel:
    """G[parity, a, b, offset + max_offset]: displacement a (0 normal, 1 tangential) at node j + offset
    due to unit force b at node j of the given parity (m²/N per unit thickness). n_dofs: FE wheel size;
    seconds: the stages of this run ('assembly', 'factorisation', 'compliance', or 'cache')."""

    G: np.ndarray
    max_offset: int
    n_dofs: int
    seconds: dict

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The fields as named arrays (for the compliance cache); inverse of :meth:`from_arrays`."""
        return {"G": self.G, "max_offset": np.array(self.max_offset), "n_dofs": np.array(self.n_dofs)}

    @classmethod
    def from_arrays(cls, a: dict[str, np.ndarray], seconds: dict) -> RimKernel:
        return cls(a["G"], int(a["max_offset"]), int(a["n_dofs"]), seconds)

    def block(self, dst: np.ndarray, src: np.ndarray) -> np.ndarray:
        """Wheel compliance between path nodes ``dst`` (rows) and ``src`` (columns), global node indices
        of a uniform row that starts with a vertex (parity = index % 2). Layout [[nn, nt], [tn, tt]];
        the kernel is symmetrised, W(i,a; k,b) = ½(G[k%2,a,b,i−k] + G[i%2,b,a,k−i]), so that
        block(i, k) = block(k, i)ᵀ holds exactly."""
        dst, src = np.asarray(dst), np.asarray(src)
        d = dst[:, None] - src[None, :]
        if np.abs(d).max(initial=0) > self.max_offset:
            raise ValueError("node offsets exceed the rim kernel; enlarge the kernel (max_offset)")
        pk = (src % 2)[None, :].repeat(len(dst), axis=0)
        pi = (dst % 2)[:, None].repeat(len(src), axis=1)
        m = self.max_offset
        W = np.empty((2 * len(dst), 2 * len(src)))
        for a in range(2):
            for b in range(2):
                W[a * len(dst):(a + 1) * len(dst), b * len(src):(b + 1) * len(src)] = 0.5 * (
                    self.G[pk, a, b, d + m] + self.G[pi, b, a, m - d])
        return W


def wheel_mesh(cfg: CrackConfig, max_offset: int) -> geometry.WheelMesh:
    """The FE wheel mesh whose uniform bottom arc covers offsets up to ``max_offset`` nodes (20 elements spare)."""
    return geometry.mesh_wheel(cfg, 2.0 * max_offset * cfg.node_spacing + 20 * cfg.surface_size)


def rim_kernel(wm: geometry.WheelMesh, E: float, nu: float, max_offset: int) -> RimKernel:
    """Assemble and factorise the wheel; solve for unit forces at the bottom vertex and the next midside
    node (4 right-hand sides); return the kernel for offsets |d| ≤ ``max_offset`` nodes (E in Pa)."""
    t0 = time.perf_counter()
    model = fe.assemble(wm.mesh, E, nu, wm.hub)
    t1 = time.perf_counter()
    fac = fe.factorise(model)
    verts = wm.bottom
    v_dofs = model.vertex_dofs(verts)
    e_dofs = model.edge_dofs(verts[:-1], verts[1:])
    dofs = np.empty((2 * len(verts) - 1, 2), dtype=np.int64)
    dofs[0::2], dofs[1::2] = v_dofs, e_dofs
    n = len(dofs)
    centre = n // 2
    if centre % 2:
        raise RuntimeError("wheel bottom point is not a vertex")
    if centre < max_offset + 1:
        raise ValueError("the wheel mesh's uniform arc is shorter than max_offset; mesh it with wheel_mesh()")
    # generalised operator: normal = +e_z, tangential = -e_x
    rows = np.concatenate([dofs[:, 1], dofs[:, 0]])
    cols = np.arange(2 * n)
    vals = np.concatenate([np.ones(n), -np.ones(n)])
    B = sp.csc_matrix((vals, (rows, cols)), shape=(model.n_dofs, 2 * n))
    loaded = [centre, centre + 1]
    rhs = B[:, [c for j in loaded for c in (j, n + j)]].toarray()
    U = B.T @ fac.solve(rhs)  # (2n, 4)
    G = np.empty((2, 2, 2, 2 * max_offset + 1))
    d = np.arange(-max_offset, max_offset + 1)
    for par, j in enumerate(loaded):
        for b in range(2):
            col = U[:, 2 * par + b]
            G[par, 0, b] = col[j + d]
            G[par, 1, b] = col[n + j + d]
    t2 = time.perf_counter()
    return RimKernel(G, max_offset, model.n_dofs,
                     {"assembly": t1 - t0, "factorisation": fac.seconds, "compliance": t2 - t1 - fac.seconds})
