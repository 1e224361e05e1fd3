"""The monolithic reference (railway.monolithic, railway.reference_blocks) and ``railcosim verify`` with creep forces.

References: each built FMU's own modelDescription.xml for the blocks' port tables; for the tangential
coupling of orchestrator/scenarios/tangential.toml and the lateral one of lateral.toml (creep forces on
the laterally flexible track), the monolithic reference itself (the same FMI-free
models as one ODE, DOP853 at rtol 1e-9, no coupling error), which the co-simulation must meet within
1 % of the static load for the normal force and 2 % of the peak for each creep force, as issue 13 asks.
"""
import fmpy
import numpy as np
import pytest

from fmus.build import FMU_SPECS, structured, wheel_count
from orchestrator.cli import main
from orchestrator.scenario import DEFAULT_SCENARIO, load_scenario
from railway.monolithic import MonolithicSystem, fmu_parameters
from railway.reference_blocks import make_block
from railway.verification import verify

TANGENTIAL = DEFAULT_SCENARIO.parent / "tangential.toml"
LATERAL = DEFAULT_SCENARIO.parent / "lateral.toml"
# the dip 0.3 m ahead of wheelset 1, passed at 0.018 s; 0.04 s covers the passage and its transient
PASS_THE_DIP = ["fmus.vehicle.parameters.leading_wheelset_x0_m=1.5"]


@pytest.mark.parametrize("name", sorted(FMU_SPECS))
def test_every_block_has_exactly_its_fmus_ports_and_parameters(built_fmus, name):
    md = fmpy.read_model_description(str(built_fmus[name]), validate=False)
    ports = {c: [v.name for v in md.modelVariables if v.causality == c] for c in ("input", "output")}
    block = make_block(FMU_SPECS[name].role, name, {}, wheel_count(FMU_SPECS[name]))  # each FMU's default count
    assert block.input_names == ports["input"]
    assert block.output_names == ports["output"]
    assert set(fmu_parameters(name)) == {v.name for v in md.modelVariables if v.causality == "parameter"}


@pytest.mark.parametrize("name", ["lumped_modal", "discrete_beam", "hertz"])
def test_blocks_for_eight_wheels_have_the_eight_wheel_fmus_ports(name):
    from fmus.build import ensure_built

    (path, _), = ensure_built([structured(name, {"wheels": 8})]).values()
    md = fmpy.read_model_description(str(path), validate=False)
    block = make_block(FMU_SPECS[name].role, name, {}, 8)
    assert block.input_names == [v.name for v in md.modelVariables if v.causality == "input"]
    assert block.output_names == [v.name for v in md.modelVariables if v.causality == "output"]


def test_the_reference_assembles_what_the_scenario_connects():
    """Default: the normal contact only; tangential.toml: the creep forces and the slip kinematics as well.
    An input the scenario leaves open keeps its FMU start value (the vehicle's Fx = 0, the contact's V = 0)."""
    default = MonolithicSystem(load_scenario(stop_time=0.001))
    tangential = MonolithicSystem(load_scenario(TANGENTIAL, stop_time=0.001))
    assert len(tangential.connections) == len(default.connections) + 28  # 7 more patterns x 4 wheels
    for system, coupled in ((default, ["Fz"]), (tangential, ["Fx", "Fy", "Fz", "Mz"])):
        names = system.blocks["wheel_rail"].output_names
        assert sorted({names[g - system.offsets["wheel_rail"]].split(".")[1] for g in system.tear}) == coupled
        system.initialize(0.0)
    assert np.all(default.input_of("vehicle", "Fx", default.guess) == 0.0)
    assert np.all(default.input_of("wheel_rail", "V", default.guess) == 0.0)
    np.testing.assert_allclose(tangential.input_of("wheel_rail", "V", tangential.guess), 60 / 3.6)


def test_tangential_coupling_verifies_within_the_issue_tolerances():
    result = verify(load_scenario(TANGENTIAL, stop_time=0.04, overrides=PASS_THE_DIP))
    print(result.line(), result.creep_peaks)
    assert result.max_force_error < 0.01  # of the static load
    assert set(result.creep_errors) == {"Fx", "Fy", "Mz"}
    assert max(result.creep_errors.values()) < 0.02  # of each component's peak
    assert result.creep_peaks["Fy"] > 100.0  # the dip really drives lateral creep (N)
    assert np.min(result.reference_forces[:, 0]) < 114e3  # and the dip is passed


def test_the_reference_wires_the_lateral_track_as_the_scenario_does():
    """lateral.toml: the creep force Fy also loads the track, whose lateral rail velocity feeds the contact."""
    system = MonolithicSystem(load_scenario(LATERAL, stop_time=0.001))
    tangential = MonolithicSystem(load_scenario(TANGENTIAL, stop_time=0.001))
    assert len(system.connections) == len(tangential.connections) + 8
    for i in range(1, 5):
        assert ("wheel_rail", f"wheel[{i}].Fy", "track", f"wheel[{i}].Fy") in system.connections
        assert ("track", f"rail[{i}].vy", "wheel_rail", f"rail[{i}].vy") in system.connections
    system.initialize(0.0)
    tangential.initialize(0.0)
    assert np.all(system.input_of("track", "Fy", system.guess) == 0.0)  # no creep at rest
    assert np.all(tangential.input_of("track", "Fy", tangential.guess) == 0.0)  # unconnected: its start value


@pytest.mark.parametrize("track", ["lumped_periodic", "discrete_beam"])
def test_lateral_coupling_verifies_within_the_issue_tolerances(track):
    """Over the dip with the creep forces on the laterally flexible rails; discrete_beam from 1.74 m for 9 ms, the
    leading wheelset over the whole 60 mm dip (its reference costs about 7 s per simulated millisecond)."""
    stop = 0.04 if track == "lumped_periodic" else 0.009
    overrides = PASS_THE_DIP if track == "lumped_periodic" else ["fmus.vehicle.parameters.leading_wheelset_x0_m=1.74"]
    result = verify(load_scenario(LATERAL, stop_time=stop, overrides=overrides, track=track))
    print(track, result.line())
    assert result.max_force_error < 0.01  # of the static load
    assert set(result.creep_errors) == {"Fx", "Fy", "Mz"}
    assert max(result.creep_errors.values()) < 0.02  # of each component's peak
    assert result.creep_peaks["Fy"] > 100.0
    assert np.min(result.reference_forces[:, 0]) < 114e3


def test_verify_cli_reports_and_gates_the_creep_forces(capsys):
    """4 ms from rest: the creep forces are still tiny (Fx ~ 0.01 N, under its coupling tolerance), so only the
    report and the gate are checked here; the test above checks the tolerances over the dip."""
    args = ["verify", str(TANGENTIAL), "--stop-time", "0.004"]
    assert main([*args, "--creep-tol", "1"]) == 0
    out = capsys.readouterr()
    assert "max_Fx_error=" in out.out and "max_Fy_error=" in out.out and "max_Mz_error=" in out.out
    assert main([*args, "--creep-tol", "1e-12"]) == 5
    assert "creep tol" in capsys.readouterr().err


def test_the_wagon_verifies_within_one_percent():
    """wagon.toml (8 wheels) with its trailing bogie 0.3 m before the dip (leading wheelset at 15.7 m), passed at
    0.018 s: every wheel's normal force within 1 % of the static load of the monolithic reference (issue 15).
    The track is lumped_periodic: the subject is the wheel count and the wagon, not the track (wagon.toml's
    lumped_modal verifies too: the closing note of issue 15)."""
    scenario = load_scenario(DEFAULT_SCENARIO.parent / "wagon.toml", stop_time=0.04, track="lumped_periodic",
                             overrides=["fmus.vehicle.parameters.leading_wheelset_x0_m=15.7"])
    result = verify(scenario)
    print(result.line())
    assert result.reference_forces.shape[1] == 8
    assert result.max_force_error < 0.01
    assert np.min(result.reference_forces[:, 4]) < 114e3  # wheel 5, the trailing bogie's, passes the dip
