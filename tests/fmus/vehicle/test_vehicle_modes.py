"""``railcosim modes vehicle`` (fmus.vehicle.cli) called through its argparse interface.

References: the lines must carry the frequencies computed by fmus.vehicle.modes (itself checked in
test_flexible_bogie.py against the paper's ranges) and the rigid bogie's frequencies from an
independent eigen-solve of rigid_bogie_system; PNGs are written on request.
"""
import argparse
import re

import numpy as np
from scipy.linalg import eigh

from fmus.vehicle import cli


def parse(*argv):
    parser = argparse.ArgumentParser()
    cli.add_arguments(parser)
    return parser.parse_args(list(argv))


def hz_lines(text):
    """(frequency, line) of every mode line '<index> <value> Hz  <description>'."""
    return [(float(m.group(1)), line) for line in text.splitlines() if (m := re.match(r"\s+\d+\s+(\d+\.\d+) Hz\s+\S", line))]


def test_flexible_bogie_modes_listed_with_descriptions(capsys):
    assert cli.run(parse("--max-frequency", "400")) == 0
    lines = hz_lines(capsys.readouterr().out)
    freqs = [f for f, _ in lines]
    assert max(freqs) <= 400 and len(freqs) > 20
    assert any("one-nodal-diameter" in line and 80 <= f <= 100 for f, line in lines)
    assert any("zero-nodal-diameter" in line and 230 <= f <= 350 for f, line in lines)
    assert any("torsion" in line for _, line in lines)


def test_paper_wheel_modes_printed_in_their_bands(capsys):
    """The summary lines name the source paper's wheel modes; both bands (seed, Part II) are pinned here."""
    assert cli.run(parse("--max-frequency", "50")) == 0
    out = capsys.readouterr().out
    f = {m.group(1): float(m.group(2)) for m in re.finditer(r"^  ([a-z -]+, rims [a-z ]+): (\d+\.\d+) Hz$", out, re.MULTILINE)}
    assert 80 <= f["one-nodal-diameter, rims in opposite senses"] <= 100
    assert 230 <= f["zero-nodal-diameter, rims in opposition"] <= 350
    assert f["one-nodal-diameter, rims in the same sense"] > 100 and f["zero-nodal-diameter, rims in phase"] > 230


def test_rigid_bogie_modes_match_an_independent_eigen_solve(capsys):
    from fmus.vehicle.rigid_bogie_model import (
        freight_bogie_rigid_parameters,
        rigid_bogie_system,
    )

    assert cli.run(parse("--model", "rigid_bogie")) == 0
    freqs = sorted(f for f, _ in hz_lines(capsys.readouterr().out))
    s = rigid_bogie_system(freight_bogie_rigid_parameters())
    free = np.sqrt(np.maximum(eigh(s.K, s.M, eigvals_only=True), 0)) / (2 * np.pi)
    # supported: wheels pinned -> the frame alone on primary + secondary springs (3 DOF)
    from scipy.linalg import null_space
    N = null_space(s.W)
    sup = np.sqrt(np.maximum(eigh(N.T @ s.K @ N, N.T @ s.M @ N, eigvals_only=True), 0)) / (2 * np.pi)
    np.testing.assert_allclose(freqs, np.sort(np.concatenate([free, sup])), atol=0.006)


def test_plots_and_bad_parameter(tmp_path, capsys):
    assert cli.run(parse("--max-frequency", "50", "--plot", str(tmp_path), "--parameter-set", "manchester")) == 0
    pngs = list(tmp_path.glob("*.png"))
    assert len(pngs) == len(hz_lines(capsys.readouterr().out)) > 0
    assert cli.run(parse("--set", "no_such_parameter=1")) == 2
    assert "unknown flexible_bogie parameter" in capsys.readouterr().out


def test_running_modes_are_damped_and_split_by_the_spin(capsys):
    """At 120 km/h every listed mode of the reduced model has positive damping (stability, as the eigenvalue
    test in test_flexible_bogie.py), and the gyroscopic coupling moves the one-nodal-diameter frequencies."""
    assert cli.run(parse("--max-frequency", "150", "--speed", str(120 / 3.6))) == 0
    out = capsys.readouterr().out
    running = out[out.index("running at"):]
    dampings = [float(x) for x in re.findall(r"damping (-?\d+\.\d+) %", running)]
    assert len(dampings) > 10 and min(dampings) > 0
    # the same reduced bogie almost at rest: the spin moves the rim-tilt (one-nodal-diameter) frequencies
    from fmus.vehicle.modes import running_modes

    def one_nd(speed):
        return np.array(sorted(m.frequency_Hz for m in running_modes(None, speed, 250) if "one-nodal-diameter" in m.description))

    slow, fast = one_nd(1e-3), one_nd(120 / 3.6)
    assert len(slow) == len(fast) >= 4 and np.abs(fast - slow).max() > 0.5  # Hz


def test_wagon_modes_listed_and_plot_refused(capsys, tmp_path):
    """--model wagon lists the car body's modes at the frequencies of fmus.vehicle.modes.wagon_supported_modes
    (checked against the lumped estimate in test_wagon.py) and the bogie frames' own; --plot has no wagon view."""
    from fmus.vehicle.modes import wagon_supported_modes

    assert cli.run(parse("--model", "wagon", "--max-frequency", "12")) == 0
    lines = hz_lines(capsys.readouterr().out)
    bounce = next(m.frequency_Hz for m in wagon_supported_modes(max_frequency=12) if m.description.startswith("car body bounce"))
    assert any("car body bounce" in line and abs(f - bounce) < 0.006 for f, line in lines)
    assert any("bogie 1 frame pitch" in line for _, line in lines)
    assert cli.run(parse("--model", "wagon", "--plot", str(tmp_path))) == 2
    assert "no wagon view" in capsys.readouterr().out
