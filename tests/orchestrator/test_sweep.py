"""Sweeps on a local Dask cluster: a 10-case grid whose table matches the cases run one by one, a failed
case reported without stopping the others, the sweep-file parser."""
import pandas as pd
import pytest

from orchestrator.errors import ScenarioError
from orchestrator.sweep import load_sweep, run_case, run_sweep, summary_table

SWEEP = """
stop_time = 0.006
set = ['log.t0="zero"', 'log.iterations=false']
[grid]
"fmus.vehicle.parameters.speed_m_per_s" = [10.0, 20.0, 30.0, 40.0, 50.0]
dip = ["shallow", "deep"]
[choices.dip.shallow]
"fmus.wheel_rail.parameters.irregularity.right.depth_m" = 5e-6
"fmus.wheel_rail.parameters.irregularity.right.position_m" = 0.05
[choices.dip.deep]
"fmus.wheel_rail.parameters.irregularity.right.depth_m" = 40e-6
"fmus.wheel_rail.parameters.irregularity.right.position_m" = 0.05
[[cases]]
name = "broken"
set = {"fmus.vehicle.parameters.wheelset_mass_kg" = -1.0}
"""


@pytest.fixture(scope="module")
def sweep_run(tmp_path_factory, built_fmus):
    d = tmp_path_factory.mktemp("sweep")
    f = d / "grid.toml"
    f.write_text(SWEEP)
    sweep = load_sweep(f)
    df, csv, parquet = run_sweep(sweep, workers=2, progress=False)
    return sweep, df, csv, parquet


def test_grid_of_ten_runs_on_local_cluster_and_matches_serial_runs(sweep_run):
    sweep, df, csv, parquet = sweep_run
    assert len(sweep.cases) == 11
    ok = df[df.status == "ok"]
    assert len(ok) == 10
    serial = summary_table([run_case(c, None) for c in sweep.cases[:10]])
    cols = [c for c in ok.columns if c.startswith("wheel_rail.") or c.startswith("iterations") or c in ("steps", "nonconverged_steps")]
    assert len(cols) == 4 * 3 + 5
    pd.testing.assert_frame_equal(ok[cols].reset_index(drop=True), serial[cols].reset_index(drop=True),
                                  check_dtype=False)
    assert (ok["wheel_rail.wheel[1].Fz_range"] > 0).all()
    deep = ok[ok.dip == "deep"]["wheel_rail.wheel[1].Fz_min"].to_numpy()
    shallow = ok[ok.dip == "shallow"]["wheel_rail.wheel[1].Fz_min"].to_numpy()
    assert (deep < shallow).all()  # the deeper dip unloads wheel 1 more at every speed
    for log in ok["log"]:
        assert log.endswith(".mcap") and (sweep.out / "cases").exists()
    back_csv, back_pq = pd.read_csv(csv), pd.read_parquet(parquet)
    assert list(back_csv.case) == list(df.case) == list(back_pq.case)
    assert back_pq["wheel_rail.wheel[1].Fz_min"].to_numpy()[:10] == pytest.approx(ok["wheel_rail.wheel[1].Fz_min"].to_numpy())


def test_failed_case_is_reported_and_others_complete(sweep_run):
    _, df, *_ = sweep_run
    broken = df[df.case == "broken"].iloc[0]
    assert broken.status == "failed"
    assert "wheelset_mass_kg" in broken.error


def test_sweep_file_problems_reported_together(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text('bogus = 1\n[grid]\nspeed = [1.0]\n"fmus.vehicle.parameters.speed_m_per_s" = []\n')
    with pytest.raises(ScenarioError) as err:
        load_sweep(f)
    text = str(err.value)
    assert "bogus" in text and "grid.speed" in text and "non-empty" in text
