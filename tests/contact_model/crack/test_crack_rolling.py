"""Rolling history: convergence with step and crack-face mesh, the paper's gap-vs-closed finding, far field.

References: self-convergence (same model at half the step; crack faces meshed twice as coarse), the
source paper's Fig. 5 finding (a gapped crack gives a deeper dip than a closed one), and the definition of
Δz (crack effect relative to the tied model vanishes away from the crack).
"""

import dataclasses

import numpy as np

from contact_model.crack import rolling


def common(x_fine, x_coarse):
    return np.isin(np.round(x_fine * 1e7), np.round(x_coarse * 1e7))


def test_gap_dips_deeper_than_closed(coarse_result):
    dz_closed, dz_gap = coarse_result.dz["closed"].max(), coarse_result.dz["gap"].max()
    print(f"max dz: closed {dz_closed * 1e6:.2f} um, gap {dz_gap * 1e6:.2f} um")
    assert 0 < dz_closed < dz_gap
    assert dz_gap > 1.3 * dz_closed


def test_no_crack_effect_far_from_the_crack(coarse_result):
    for v, dz in coarse_result.dz.items():
        peak = dz.max()
        print(f"{v}: dz at the window ends {dz[0] / peak:.2%}, {dz[-1] / peak:.2%} of the peak; min {dz.min() / peak:.2%}")
        assert abs(dz[0]) < 0.01 * peak and abs(dz[-1]) < 0.03 * peak
        # Δz < 0 only marginally (seen just before the contact's leading edge reaches the mouth, also
        # without friction): the cracked prism is never markedly stiffer than the tied one
        assert dz.min() > -0.02 * peak


def test_step_convergence(coarse_models, coarse_result):
    coarse_step = dataclasses.replace(coarse_models, cfg=coarse_models.cfg.with_(step=0.5e-3))
    res2 = rolling.run_variants(coarse_step, rolling.VARIANTS)
    sel = common(coarse_result.x, res2.x)
    for v in rolling.VARIANTS:
        dz1, dz2 = coarse_result.dz[v][sel], res2.dz[v]
        err_dz = np.abs(dz1 - dz2).max() / dz1.max()
        k1, k2 = coarse_result.KII[v][sel], res2.KII[v]
        err_k = np.abs(k1 - k2).max() / np.ptp(k1)
        print(f"{v}: step 0.5 vs 0.25 mm: max |d dz| {err_dz:.2%} of max dz, max |d K_II| {err_k:.2%} of range")
        assert err_dz < 0.01 and err_k < 0.01


def test_crack_face_mesh_convergence(coarse_cfg, coarse_result):
    models = rolling.build_models(coarse_cfg.with_(face_size=0.5e-3, tip_size=0.02e-3))
    res = rolling.run_variants(models, rolling.VARIANTS)
    for v in rolling.VARIANTS:
        err_dz = np.abs(res.dz[v] - coarse_result.dz[v]).max() / coarse_result.dz[v].max()
        err_kii = np.abs(res.KII[v] - coarse_result.KII[v]).max() / np.ptp(coarse_result.KII[v])
        err_ki = np.abs(res.KI[v].max() - coarse_result.KI[v].max()) / coarse_result.KI[v].max()
        print(f"{v}: faces 0.5 vs 0.25 mm: max |d dz| {err_dz:.2%}, max |d K_II| {err_kii:.2%} of range, "
              f"max K_I {err_ki:.2%}")
        assert err_dz < 0.01 and err_kii < 0.02 and err_ki < 0.03


def test_outputs_per_position_are_complete(coarse_result):
    h = coarse_result.histories["gap"]
    n = len(h.x)
    assert h.p.shape == (n, len(h.x_nodes)) and h.opening.shape == (n, len(h.crack_s))
    assert np.isfinite(h.KI).all() and np.isfinite(h.KII).all() and np.isfinite(h.delta).all()
    # gap variant: faces near the mouth start open by the prescribed gap when the wheel is far away
    assert h.opening[0, 0] > 0.9 * 15e-6
    assert np.isnan(coarse_result.histories["tied"].KI).all()
