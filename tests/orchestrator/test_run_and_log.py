"""End to end: the default scenario through the CLI and the API, its MCAP log, verification."""
import subprocess
import sys

import numpy as np
import pytest
from mcap.reader import make_reader

from orchestrator.cli import main
from orchestrator.execution import run_scenario
from orchestrator.mcap_log import McapObserver
from orchestrator.observers import MemoryObserver
from orchestrator.scenario import load_scenario
from railway.verification import verify


@pytest.fixture(scope="module")
def short_log(tmp_path_factory, built_fmus):
    path = tmp_path_factory.mktemp("logs") / "run.mcap"
    scenario = load_scenario(stop_time=0.02, overrides=['log.t0="zero"'])
    summary = run_scenario(scenario, [McapObserver(path)])
    return path, scenario, summary


def test_log_has_every_signal_metadata_and_attachments(short_log, decode_mcap):
    path, scenario, summary = short_log
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summ = reader.get_summary()
        counts = {}
        for ch_id, n in summ.statistics.channel_message_counts.items():
            counts[summ.channels[ch_id].topic] = n
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        attachments = [a.name for a in reader.iter_attachments()]
    steps = scenario.n_steps
    for inst in ("vehicle", "track", "wheel_rail"):
        assert f"/cosim/fmu/{inst}/inputs" not in counts  # every input is an output or a coupling value
        assert counts[f"/cosim/fmu/{inst}/outputs"] == steps + 1
        assert f"fmu/{inst}" in metadata and len(metadata[f"fmu/{inst}"]["sha256"]) == 64
        assert f"{inst}/modelDescription.xml" in attachments
    assert counts["/cosim/coupling"] == steps + 1  # the initial point and every step
    coupling = [r for _, _, _, r in decode_mcap(path, topics=["/cosim/coupling"])]
    assert sum(r["iterations"] for r in coupling) == summary.total_iterations
    assert all(len(r["earlier_residual_norm"]) == max(r["iterations"] - 1, 0) for r in coupling)
    assert counts["/cosim/log"] >= 2 and counts["/cosim/log/history"] == counts["/cosim/log"]
    assert metadata["run"]["algorithm"] == "implicit" and metadata["run"]["step_s"] == "0.0001"
    assert metadata["wiring"]["vehicle.wheel[1].Fz"] == "wheel_rail.wheel[1].Fz iterate"
    assert metadata["wiring"]["wheel_rail.wheel[1].z"] == "vehicle.wheel[1].z same"
    assert "default.toml" in attachments


def test_log_times_are_simulation_time_and_fields_carry_units(short_log, decode_mcap):
    path, scenario, _ = short_log
    rows = decode_mcap(path, topics=["/cosim/fmu/wheel_rail/outputs"])
    assert [lt for _, lt, _, _ in rows] == [k * scenario.step_ns for k in range(scenario.n_steps + 1)]  # t0 = zero
    assert all(pt == lt for _, lt, pt, _ in rows)
    first = rows[0][3]
    assert first["wheel_1_Fz_N"] == pytest.approx(115e3) and "wheel_1_penetration_m" in first
    with open(path, "rb") as fh:
        fields = next(m.metadata for m in make_reader(fh).iter_metadata() if m.name == "fields/cosim/fmu/wheel_rail/outputs")
    assert fields["wheel_1_Fz_N"].startswith("wheel[1].Fz [N]")


def test_cli_run_inspect_plot(tmp_path, built_fmus, capsys):
    log = tmp_path / "cli.mcap"
    assert main(["run", "--stop-time", "0.01", "--out", str(log), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "run finished: 100 steps" in out and f"log: {log}" in out
    assert main(["inspect", str(log)]) == 0
    text = capsys.readouterr().out
    assert "/cosim/fmu/vehicle/outputs  101 messages" in text and "t0_ns" in text
    png = tmp_path / "f.png"
    # an output, an input that copies an output, an input set to the coupling iterate
    assert main(["plot", str(log), "wheel_rail.wheel[1].Fz", "wheel_rail.wheel[1].z", "vehicle.wheel[1].Fz",
                 "--out", str(png)]) == 0
    assert png.stat().st_size > 10_000
    assert main(["plot", str(log), "wheel_rail.wheel[9].Fz"]) == 2


def test_default_run_in_a_fresh_process_writes_under_logs(tmp_path, built_fmus):
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", "--stop-time", "0.005", "--no-progress"],
                          cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert list((tmp_path / "logs").glob("default_*.mcap"))


def test_verify_passes_at_the_default_step(built_fmus):
    # the default scenario with its wheelsets 0.6 m nearer the dip: both pass it by 0.144 s (default: 0.216 s)
    # and the transient has decayed by 0.18 s, at 60 % of the reference's cost over the default 0.3 s
    result = verify(load_scenario(stop_time=0.18, overrides=["fmus.vehicle.parameters.leading_wheelset_x0_m=0.6"]))
    assert result.max_force_error < 0.01  # issue requirement: within 1 % of the static load
    assert result.rms_force_error < 1e-3
    # lumped_modal's rail is damper-like at high frequency as the beam's is (docs/track_models.md): 6 measured
    assert result.max_iterations <= 6
    assert np.min(result.reference_forces[:, 0]) < 113e3  # the dip is really excited


def test_first_order_hold_is_second_order_and_hold_first_order(built_fmus):
    """Halving the step divides the error by ~4 with linear input interpolation, by ~2 with hold."""
    def error(h, mode):
        overrides = [f"simulation.step={h}"] + [f'fmus.{n}.parameters.input_interpolation="{mode}"'
                                                 for n in ("vehicle", "track")]
        # the master's input interpolation is under test, not the track: lumped_periodic, whose monolithic
        # reference solves ~4x faster than the default lumped_modal's
        return verify(load_scenario(stop_time=0.14, overrides=overrides, track="lumped_periodic")).rms_force_error

    lin = error(1e-4, "linear") / error(5e-5, "linear")
    hold = error(1e-4, "hold") / error(5e-5, "hold")
    assert 3.0 < lin < 5.0
    assert 1.5 < hold < 2.6


def test_jacobi_is_unstable_where_implicit_is_within_one_percent(built_fmus):
    scenario = load_scenario(stop_time=0.05, overrides=['coupling.algorithm="jacobi"', "log.enabled=false"])
    memory = MemoryObserver()
    run_scenario(scenario, [memory])
    F = memory.series("wheel_rail", "wheel[1].Fz")
    assert np.max(np.abs(F - 115e3)) > 0.05 * 115e3


@pytest.mark.parametrize("track", ["discrete_beam", "winkler"])
def test_verify_passes_with_each_beam_track(built_fmus, track):
    """The beam tracks feed the load through to the rail deflection (quasi-static correction): the
    reference solves that algebraic loop; the co-simulation's implicit iteration covers it."""
    # start 0.3 m before the dip so that the wheelset 1 passes it early, and stop after the transient
    scenario = load_scenario(track=track, stop_time=0.04, overrides=["fmus.vehicle.parameters.leading_wheelset_x0_m=1.5"])
    result = verify(scenario)
    assert result.max_force_error < 0.01
    assert np.min(result.reference_forces[:, 0]) < 112e3  # the dip is passed
