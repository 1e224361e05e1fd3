"""No crack: 2-D Hertz line contact of the FE wheel on the tied prism.

Independent reference: Hertz line contact (Johnson, Contact Mechanics §4.3),
a = sqrt(4PR/(πE*)), p0 = 2P/(πa), E* = E/(2(1−ν²)) for two equal bodies.
"""

import math

import numpy as np
import pytest

from contact_model.crack import fe, rolling
from contact_model.crack.config import CrackConfig


def hertz_fit(cfg):
    models = rolling.build_models(cfg, with_crack=False)
    hist = rolling.roll(models, None)
    p = fe.nodal_pressure(hist.p[0], cfg.surface_size)
    sel = p > 0.3 * p.max()
    c2, c1, c0 = np.polyfit(hist.x_nodes[sel], p[sel] ** 2, 2)  # p² = p0²(1 − (x − xc)²/a²)
    xc = -c1 / (2 * c2)
    return math.sqrt(xc ** 2 - c0 / c2), math.sqrt(c0 - c1 ** 2 / (4 * c2)), xc, hist


def test_hertz_half_width_and_peak_pressure_converge_within_one_percent():
    base = CrackConfig().with_(crack_length=2e-3, x_start=-1e-3, x_end=-1e-3, mu=0.0, contact_halfwidth=9e-3,
                               sif_fit_radius=0.5e-3)
    E_star = base.E / (2 * (1 - base.nu ** 2))
    a_ref = math.sqrt(4 * base.load * base.wheel_radius / (math.pi * E_star))
    p0_ref = 2 * base.load / (math.pi * a_ref)
    assert a_ref == pytest.approx(6.458e-3, rel=1e-3) and p0_ref == pytest.approx(887e6, rel=1e-3)
    errors = []
    for h in (1.0e-3, 0.5e-3, 0.25e-3):
        a, p0, xc, hist = hertz_fit(base.with_(surface_size=h, step=h / 2))
        errors.append(max(abs(a / a_ref - 1), abs(p0 / p0_ref - 1)))
        assert xc == pytest.approx(-1e-3, abs=h / 4)
        assert hist.p[0].sum() == pytest.approx(base.load, rel=1e-12)
    print("Hertz max(|a err|, |p0 err|) for 1.0/0.5/0.25 mm elements:", errors)
    assert errors[-1] < 0.005 and errors[1] < 0.01
    assert errors[2] < errors[1] < errors[0]  # mesh convergence
