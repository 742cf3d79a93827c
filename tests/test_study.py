"""Case studies: the Dask grid equals the in-process grid; the cache; bad input stops early."""

import json

import pytest

from motioncue.errors import InputDataError
from motioncue.study import grid, point_key, run_study

pytestmark = pytest.mark.acados


def _numbers(study):
    # timing differs between runs; everything the controller and plant computed must not
    return [json.dumps({"tracking": r["indicators"]["tracking"], "workspace": r["indicators"]["workspace"],
                        "events": r["indicators"]["events"]}, sort_keys=True) for r in study.results]


def test_horizon_study_on_dask_equals_in_process(tmp_path):
    local = run_study("horizon", quick=True, out_dir=tmp_path / "dask", workers=2, progress=False)
    here = run_study("horizon", quick=True, out_dir=tmp_path / "here", in_process=True, progress=False)
    assert local.backend.startswith("dask") and "2 workers" in local.backend
    assert here.backend == "in-process"
    assert [r["key"] for r in local.results] == [point_key(p) for p in grid("horizon", quick=True)]
    assert _numbers(local) == _numbers(here)
    # a rerun computes nothing: every point comes from the cache
    again = run_study("horizon", quick=True, out_dir=tmp_path / "here", in_process=True, progress=False)
    assert again.computed == 0 and _numbers(again) == _numbers(here)


def test_a_bad_scenario_file_stops_the_study_before_any_work(tmp_path):
    bad = tmp_path / "drive.csv"
    bad.write_text("time_s,f_x_mps2\n0.0,1.0\n0.01,nan\n")
    with pytest.raises(InputDataError, match="f_y_mps2|f_x_mps2"):
        run_study("horizon", scenario=str(bad), quick=True, out_dir=tmp_path / "out", in_process=True,
                  progress=False)
    assert not (tmp_path / "out").exists()


def test_grids_follow_appendix_e():
    assert [p["options"]["horizon"] for p in grid("horizon")] == [20, 50, 100, 200]
    assert [p["dt"] for p in grid("sampling")] == [0.05, 0.02, 0.01, 0.005]
    # E.1.3's two strategies, and the causal trend beside them
    assert {p["prediction"] for p in grid("prediction")} == {"constant", "known", "trend"}
    assert [p["scenario"] for p in grid("adaptive")] == ["slalom2x", "slalom2x"]
