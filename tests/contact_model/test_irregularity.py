"""Rail irregularity profiles: file format, placement, C1 continuity."""
import numpy as np
import pytest

from contact_model.irregularity import ProfileError, cosine_dip, profile_from_file, tabulated_profile


def test_cosine_dip_shape_and_slope_continuity():
    r = cosine_dip(depth=20e-6, length=0.06, centre=1.8)
    assert r(1.8) == pytest.approx(20e-6)
    assert r(np.array([1.77, 1.83, 0.0, 3.0])) == pytest.approx([0, 0, 0, 0], abs=1e-18)
    x = np.linspace(1.7, 1.9, 20001)
    slope = np.gradient(r(x), x)
    assert np.max(np.abs(np.diff(slope))) < 1e-5  # no kink anywhere (C1), ends included


def test_tabulated_profile_is_c1_and_placed_at_its_deepest_point():
    x = np.linspace(-0.02, 0.05, 30)
    z = 1e-5 * np.exp(-((x - 0.01) / 0.01) ** 2)
    prof = tabulated_profile(x, z, place_deepest_at=1.8)
    assert prof(1.8) == pytest.approx(z.max())
    knots = x + (1.8 - x[np.argmax(z)])
    eps = 1e-7  # one-sided slopes at every knot agree: no kink (C1)
    left = (prof(knots - eps) - prof(knots - 2 * eps)) / eps
    right = (prof(knots + 2 * eps) - prof(knots + eps)) / eps
    max_slope = np.max(np.abs(np.diff(z) / np.diff(x)))
    assert np.max(np.abs(right - left)[1:-1]) < 1e-3 * max_slope


def test_profile_file_formats(tmp_path):
    f = tmp_path / "dz.csv"
    f.write_text("x_m,dz_m\n-0.01,0\n0.0,5e-6\n0.01,0\n")  # the format Part I writes
    prof = profile_from_file(f, shift=1.0)
    assert prof(1.0) == pytest.approx(5e-6)
    assert prof(5.0) == 0.0


@pytest.mark.parametrize("text, match", [
    ("x,z\n0,0\n1,0\n", "header"),
    ("x_m,z_m\n0,0\n", "at least two"),
    ("x_m,z_m\n0,0\n0,1e-6\n", "increase"),
    ("x_m,z_m\n0,0\n1,abc\n", ":3: expected two numbers"),
])
def test_bad_profile_files_name_file_and_problem(tmp_path, text, match):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(ProfileError, match=match) as info:
        profile_from_file(f)
    assert "bad.csv" in str(info.value)


def test_missing_file():
    with pytest.raises(ProfileError, match="not found"):
        profile_from_file("/nonexistent/profile.csv")
