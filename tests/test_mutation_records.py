"""The mutation check's records still apply to the tree (``tools/mutation.py``; the check
itself is not part of the test suite): each original snippet occurs exactly once in its file,
its mutation changes it, and its test selection exists."""

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _module():
    spec = importlib.util.spec_from_file_location("fieldseek_mutation",
                                                  ROOT / "tools" / "mutation.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


MUTATION = _module()


@pytest.mark.parametrize("m", MUTATION.MUTATIONS, ids=[f"{m.area}:{m.what}"
                                                       for m in MUTATION.MUTATIONS])
def test_each_record_applies_once_and_its_tests_exist(m):
    assert MUTATION.check_record(m, ROOT) is None
    for selection in m.tests:
        assert (ROOT / selection.split("::")[0]).exists(), selection


def test_the_records_cover_the_areas_of_the_issue():
    areas = {m.area for m in MUTATION.MUTATIONS}
    assert {"plume", "enkf", "informative", "sensors", "envs", "cli", "limits"} <= areas
    assert len(MUTATION.MUTATIONS) >= 38
    assert len({(m.file, m.original) for m in MUTATION.MUTATIONS}) == len(MUTATION.MUTATIONS)
