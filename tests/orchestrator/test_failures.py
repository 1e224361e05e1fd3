"""Failures mid-run: a clear error, every FMU freed, and a readable partial MCAP up to the failure."""
import pytest
from mcap.reader import make_reader

from orchestrator.errors import CouplingError, FmuError, ScenarioError
from orchestrator.execution import run_scenario
from orchestrator.log_reader import inspect_log, read_signal
from orchestrator.mcap_log import McapObserver
from orchestrator.observers import Observer

def messages(path):
    with open(path, "rb") as fh:
        return [(c.topic, m) for _, c, m in make_reader(fh).iter_messages()]


def test_fmu_failing_at_step_n(build_test_fmu, short_scenario, tmp_path, built_fmus):
    log = tmp_path / "fail.mcap"
    scenario = short_scenario(stop_time=0.01, track=str(build_test_fmu("faulty_track_fmu.py")),
                              overrides=["log.enabled=true", "fmus.track.parameters.fault=4",
                                         "fmus.track.parameters.fault_at_step=5"])
    with pytest.raises(FmuError) as info:
        run_scenario(scenario, [McapObserver(log)])
    err = info.value
    assert err.instance == "track" and err.function == "fmi2DoStep"
    assert any("deliberate failure in step 5" in m for m in err.messages)
    msgs = messages(log)
    steps = [m for t, m in msgs if t == "/cosim/coupling"]
    # the initial point and steps 1-4 accepted; the 5th failed in its first sweep, before any iteration ended
    assert [m.log_time for m in steps] == [k * scenario.step_ns for k in range(5)]
    logs = [m.data for t, m in msgs if t == "/cosim/log"]
    assert any(b"fmi2DoStep" in d for d in logs)


def test_a_foreign_fmus_parameter_of_the_wrong_fmi_type_is_refused_before_the_run(build_test_fmu, short_scenario,
                                                                                  built_fmus):
    """FMI 2.0 types: the master would have set int(5.5) = 5 and bool("false") = True silently."""
    scenario = short_scenario(track=str(build_test_fmu("faulty_track_fmu.py")))
    scenario.fmus["track"].parameters["fault_at_step"] = 5.5
    with pytest.raises(ScenarioError) as info:
        run_scenario(scenario)
    expected = "expected an Integer (a whole number, no decimal point), got 5.5"
    where = scenario.where("fmus.track.parameters.fault_at_step")  # the --track option that brought this FMU in
    assert where.startswith("--track ")
    assert info.value.problems == [f"{where}: fmus.track.parameters.fault_at_step: {expected}"]


def test_nonconvergence_is_an_error_with_a_partial_log(short_scenario, tmp_path, built_fmus):
    log = tmp_path / "nc.mcap"
    scenario = short_scenario(overrides=["coupling.max_iterations=1", "coupling.abs_tol=1e-9", "coupling.rel_tol=0.0",
                                         'coupling.acceleration="none"'])
    with pytest.raises(CouplingError, match="did not converge"):
        run_scenario(scenario, [McapObserver(log)])
    text = inspect_log(log)
    assert "/cosim/log" in text and "metadata:" in text
    # the failed step's iteration is in the log: a last coupling record, not converged, at the step's end
    t, converged = read_signal(log, "/cosim/coupling.converged")
    _, iterations = read_signal(log, "/cosim/coupling.iterations")
    assert converged[-1] == 0 and iterations[-1] == 1 and converged[:-1].all()
    assert t[-1] == pytest.approx(t[-2] + scenario.step_ns * 1e-9)


class InterruptAt(Observer):
    def __init__(self, n):
        self.n, self.count = n, 0

    def on_step(self, t_ns, values, report):
        self.count += 1
        if self.count == self.n:
            raise KeyboardInterrupt


def test_ctrl_c_closes_the_log_and_frees_the_fmus(short_scenario, tmp_path, built_fmus):
    log = tmp_path / "int.mcap"
    scenario = short_scenario(stop_time=0.01)
    with pytest.raises(KeyboardInterrupt):
        run_scenario(scenario, [McapObserver(log), InterruptAt(30)])
    msgs = messages(log)
    assert len([m for t, m in msgs if t == "/cosim/fmu/vehicle/outputs"]) == 30
    assert any(b"interrupted" in m.data for t, m in msgs if t == "/cosim/log")
