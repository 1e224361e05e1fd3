"""The two factorisations of the compliance (CHOLMOD sparse forward solves, SuperLU block solves).

References: a dense LAPACK solve of the same small stiffness (an independent algorithm on a matrix small
enough to invert densely), and, for the rolling results, the SuperLU path against the CHOLMOD path on the
coarse test model. CHOLMOD needs scikit-sparse; without it those tests skip and the fallback test still runs.
"""

import numpy as np
import pytest
import scipy.sparse as sp

from contact_model.crack import fe, geometry, rolling


def small_block():
    """A 20 × 10 mm P2 block, base clamped, with generalised forces on top-surface and interior dofs."""
    from skfem import MeshTri

    m = MeshTri.init_tensor(np.linspace(0.0, 20e-3, 21), np.linspace(-10e-3, 0.0, 11))
    mesh = geometry.TriMesh(m.p, m.t)
    model = fe.assemble(mesh, 210e9, 0.3, np.flatnonzero(np.isclose(m.p[1], -10e-3)))
    top = np.flatnonzero(np.isclose(m.p[1], 0.0))
    dofs = model.vertex_dofs(top)
    inner = int(np.argmin(np.hypot(m.p[0] - 10e-3, m.p[1] + 5e-3)))
    rows = np.concatenate([dofs[:, 1], dofs[:, 0], model.vertex_dofs([inner])[0]])
    n = len(rows)
    vals = np.concatenate([-np.ones(len(top)), np.ones(len(top)), [1.0, -1.0]])
    B = sp.csc_matrix((vals, (rows, np.arange(n))), shape=(model.n_dofs, n))
    return model, B


@pytest.mark.parametrize("method", ["superlu", "cholmod"])
def test_compliance_matches_a_dense_solve(method):
    if method == "cholmod":
        pytest.importorskip("sksparse.cholmod", reason="CHOLMOD needs scikit-sparse (optional extra 'cholmod')")
    model, B = small_block()
    free = fe.free_dofs(model)
    K = model.K[free][:, free].toarray()
    Bf = B[free].toarray()
    C_ref = Bf.T @ np.linalg.solve(K, Bf)
    comp = fe.compliance(model, B, method)
    assert comp.factorisation == method
    assert np.array_equal(comp.C, comp.C.T)
    assert np.abs(comp.C - C_ref).max() <= 1e-11 * np.abs(C_ref).max()


def test_auto_falls_back_to_superlu_without_scikit_sparse(monkeypatch):
    monkeypatch.setattr(fe, "cholmod_available", lambda: False)
    assert fe.resolve_factorisation("auto") == "superlu"
    with pytest.raises(ValueError, match="scikit-sparse"):
        fe.resolve_factorisation("cholmod")
    with pytest.raises(ValueError, match="expected auto, cholmod or superlu"):
        fe.resolve_factorisation("lu")
    model, B = small_block()
    assert fe.compliance(model, B, "auto").factorisation == "superlu"


def test_rolling_results_agree_between_factorisations(coarse_cfg, coarse_models, coarse_result):
    """Δz and K_II agree to 1e-9 of their peaks. K_I agrees to 1e-8: where the faces are nearly closed its fit
    is ill-conditioned, and perturbing the compliance by one machine epsilon alone moves it by ~5e-9 of its
    peak at the production resolution (benchmarks/crack.py, setup 'floor')."""
    pytest.importorskip("sksparse.cholmod", reason="CHOLMOD needs scikit-sparse (optional extra 'cholmod')")
    other = "superlu" if coarse_models.tied.factorisation == "cholmod" else "cholmod"
    models = rolling.build_models(coarse_cfg.with_(step=0.5e-3), factorisation=other, cache_dir=None)
    models.cfg = coarse_cfg
    assert models.tied.factorisation == other
    result = rolling.run_variants(models, rolling.VARIANTS)
    for v in rolling.VARIANTS:
        for name, tol in (("dz", 1e-9), ("KII", 1e-9), ("KI", 1e-8)):
            ref, got = getattr(coarse_result, name)[v], getattr(result, name)[v]
            assert np.abs(got - ref).max() <= tol * np.abs(ref).max(), (v, name)
