"""Normal contact models against closed forms: Hertz on a smooth rail, patch filtering of short dips."""
import math

import numpy as np
import pytest

from contact_model.hertz import HertzGeometry, hertz_contact
from contact_model.irregularity import cosine_dip, dipped_joint, no_irregularity
from contact_model.normal_contact import NORMAL_MODELS, WheelRailNormalContact

F0 = 115e3
ZERO = np.zeros(4)


def contact(model, right=None):
    c = WheelRailNormalContact(HertzGeometry(), right or no_irregularity(), no_irregularity(), model=model)
    c.initialize(ZERO, ZERO, ZERO, np.full(4, F0))
    return c


@pytest.mark.parametrize("model", NORMAL_MODELS)
def test_every_model_is_hertz_on_a_smooth_rail(model):
    c = contact(model)
    C_H = hertz_contact(HertzGeometry(), 1.0).C_H  # Johnson 4.2: P = C_H delta^1.5
    delta0 = (F0 / C_H) ** (2 / 3)
    for dz in (-0.6 * delta0, -0.3 * delta0, 0.5 * delta0, 1.5 * delta0):
        F = c.evaluate(ZERO + dz, ZERO, ZERO, ZERO, ZERO, ZERO).force
        assert F == pytest.approx(C_H * (delta0 + dz) ** 1.5, rel=2e-3)
    assert np.all(c.evaluate(ZERO - 2 * delta0, ZERO, ZERO, ZERO, ZERO, ZERO).force == 0)  # loss of contact


def test_strip_patch_length_matches_hertz():
    c = contact("winkler_strip")
    a = c.evaluate(ZERO, ZERO, ZERO, ZERO, ZERO, ZERO).a[0]
    assert a == pytest.approx(hertz_contact(HertzGeometry(), F0).a, rel=0.05)  # halved radii (Remington-Webb)


@pytest.mark.parametrize("model", ["hertz_filtered", "winkler_strip"])
def test_long_dips_are_seen_as_by_the_point_contact(model):
    dip = cosine_dip(20e-6, 1.0, 0.0)
    point = contact("hertz", dip).evaluate(ZERO, ZERO, ZERO, ZERO, ZERO, ZERO).force[0]
    wide = contact(model, dip).evaluate(ZERO, ZERO, ZERO, ZERO, ZERO, ZERO).force[0]
    # the closures were set at x = 0 (dip bottom); compare the drop when the wheel is 0.2 m further on
    x = np.full(4, 0.2)
    p2 = contact("hertz", dip)
    w2 = contact(model, dip)
    dp = p2.evaluate(ZERO, ZERO, ZERO, ZERO, x, ZERO).force[0] - point
    dw = w2.evaluate(ZERO, ZERO, ZERO, ZERO, x, ZERO).force[0] - wide
    assert dw == pytest.approx(dp, rel=0.01)


def test_short_dip_is_filtered_as_closed_forms_say():
    depth, length = 2e-6, 3e-3  # much shorter than the 15 mm patch
    dip = cosine_dip(depth, length, 1.0)
    at_dip = np.full(4, 1.0)
    away = np.full(4, 0.0)
    drops = {}
    for model in NORMAL_MODELS:
        c = contact(model, dip)
        drops[model] = (c.evaluate(ZERO, ZERO, ZERO, ZERO, away, ZERO).force[0]
                        - c.evaluate(ZERO, ZERO, ZERO, ZERO, at_dip, ZERO).force[0])
    C_H = hertz_contact(HertzGeometry(), 1.0).C_H
    stiffness = 1.5 * F0 / (F0 / C_H) ** (2 / 3)
    assert drops["hertz"] == pytest.approx(stiffness * depth, rel=0.01)  # the point contact sees the full depth
    # strip model: dF = c_s * integral of r = c_s * depth * length / 2 (the dip lies inside the patch)
    c_s = 0.75 * C_H * math.sqrt(2 * HertzGeometry().curvatures[0])
    assert drops["winkler_strip"] == pytest.approx(c_s * depth * length / 2, rel=0.03)
    # filter: mean depth under the pressure weight 2/(pi a0) sqrt(1 - s^2/a0^2) ~ 2/(pi a0) * depth*length/2
    a0 = hertz_contact(HertzGeometry(), F0).a
    assert drops["hertz_filtered"] == pytest.approx(stiffness * 2 / (math.pi * a0) * depth * length / 2, rel=0.05)
    assert drops["winkler_strip"] < 0.3 * drops["hertz"]


def test_dipped_joint_depth_angle_and_slope_continuity():
    r = dipped_joint(angle=0.01, length=0.4, centre=2.0)
    x = np.linspace(1.7, 2.3, 600001)
    y = r(x)
    slope = np.gradient(y, x)
    assert np.max(np.abs(slope)) == pytest.approx(0.005, rel=1e-3)  # each side slopes at angle/2
    assert y.max() == pytest.approx(0.005 * 0.2 - 0.005 * 0.04 / 2, rel=1e-3)  # tip rounded over +-0.04 m
    assert np.max(np.abs(np.diff(slope))) < 1e-4  # C1
    assert r(np.array([1.7, 2.3])) == pytest.approx([0, 0], abs=1e-15)


def test_bad_model_name():
    with pytest.raises(ValueError, match="normal contact model must be one of"):
        WheelRailNormalContact(HertzGeometry(), no_irregularity(), no_irregularity(), model="kik")
