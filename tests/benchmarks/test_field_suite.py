"""The field suite's scenarios all parse, and one tiny run of one field is paired and tabled."""

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


@pytest.fixture(scope="module")
def suite():
    spec = importlib.util.spec_from_file_location("field_suite", BENCHMARKS / "field_suite.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["field_suite"] = module
    spec.loader.exec_module(module)
    return module


def _stand_in_truth(path):
    """A coarse CF truth covering the suite's 100² domain for 300 time units."""
    axis = np.array([0.0, 33.0, 66.0, 99.0])
    frames = np.ones((2, 4, 4))
    xr.Dataset({"concentration": (("time", "y", "x"), frames)},
               coords={"time": [0.0, 300.0], "x": axis, "y": axis}).to_netcdf(path)
    return path


def test_every_field_of_the_suite_parses(suite, tmp_path):
    _stand_in_truth(tmp_path / suite.PYPDE_FILE)  # what the benchmark writes with py-pde
    assert len(suite.FIELDS) >= 13
    for name in suite.FIELDS:
        sc = suite.load_field(name, tmp_path, 300)
        assert sc is not None and sc.run.steps == 300, name
        sc.truth_stepper()
    assert suite.load_field("switch-on", tmp_path, 300).field.sources[0].start == 100.0


def test_one_tiny_run_is_paired_and_tabled(suite, tmp_path):
    sc = suite.load_field("switch-on", tmp_path, 6)
    rows = suite.run_seed(sc, "random", 3, ("paper", "plume"))
    assert [r["mapper"] for r in rows] == ["paper", "plume"] and all(r["paired"] for r in rows)
    rows += suite.run_seed(sc, "random", 4, ("paper", "plume"))
    table = {t["mapper"]: t for t in suite.aggregate(rows)}
    assert table["paper"]["ratio_median"] == 1.0 and table["paper"]["seeds"] == 2
    assert np.isnan(table["paper"]["calibration_median"])  # no σ
    plume = [r["e_m"] for r in rows if r["mapper"] == "plume"]
    assert table["plume"]["e_m_worst"] == max(plume)
    assert "| switch-on | random | plume |" in suite.markdown(list(table.values()))
