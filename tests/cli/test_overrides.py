"""``--set`` order and shape (issue 26): of two ``--set`` of one key the last wins, and a
``--set`` that treats a scalar as a table is bad input (exit 2, one line, nothing written)."""

import netCDF4
import pytest

from fieldseek.cli.commands import main
from fieldseek.cli.common import cli_scenario
from fieldseek.errors import ScenarioError

TINY = ["--set", "domain.size=[12, 12]", "--set", "robots.start=[5.0, 5.0]",
        "--set", "run.record_every=1",
        "--set", 'field.sources=[{position = [6.0, 6.0], amplitude = 5.0, width = 2.0}]']


def test_of_two_sets_of_one_key_the_last_wins():
    sc = cli_scenario("paper", ("run.steps=5", "robots.count=6", "run.steps=7"))
    assert sc.run.steps == 7 and sc.robots.count == 6
    sc = cli_scenario("paper", ('estimation.method="enkf"', 'estimation.method="paper"'))
    assert sc.estimation.method == "paper"
    # a flag is applied after every --set of its key
    sc = cli_scenario("paper", ("run.steps=5", "run.steps=9"), {"run.steps": 3})
    assert sc.run.steps == 3


def test_the_command_line_applies_the_last_set(tmp_path, capsys):
    out = tmp_path / "sim"
    code = main(["simulate", "paper", *TINY, "--set", "run.steps=2", "--set", "run.steps=3",
                 "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    with netCDF4.Dataset(out / "field.nc") as ds:
        assert ds.dimensions["time"].size == 4  # steps 0..3: the last --set


@pytest.mark.parametrize("dotted", ["run.steps.x", "robots.count.inner.x",
                                    "field.sources.amplitude"])
def test_a_set_into_a_scalar_as_a_table_is_bad_input(dotted, tmp_path, capsys):
    prefix = ".".join(dotted.split(".")[:2])
    with pytest.raises(ScenarioError, match=rf"^{dotted}: {prefix} is not a table$"):
        cli_scenario("paper", (f"{dotted}=1",))
    out = tmp_path / "r"
    code = main(["run", "paper", "--set", f"{dotted}=1", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and dotted in lines[0] and "not a table" in lines[0]
    assert not out.exists()
