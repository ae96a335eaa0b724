"""Every key is declared once, by the class that uses it; the listing and the README follow."""

from pathlib import Path

import pytest

import fieldseek as fs
from fieldseek.cli import main
from fieldseek.scenario.keys import key_rows, markdown_table, with_table

README = Path(__file__).resolve().parents[2] / "README.md"


def test_the_readme_key_table_is_the_generated_one():
    text = README.read_text(encoding="utf-8")
    assert with_table(text) == text, "run: python -m fieldseek.scenario.keys README.md"
    assert markdown_table() in text


def test_each_key_is_declared_once_per_table_and_documented():
    rows = key_rows()
    pairs = [(table, key) for table, key, *_ in rows]
    assert len(pairs) == len(set(pairs))
    undocumented = [f"{t}.{k}" for t, k, _, _, doc in rows if not doc]
    assert not undocumented, undocumented
    tables = {t for t, *_ in rows}
    assert {"planner.informative", "planner.lawnmower", "estimation.plume", "estimation.enkf",
            "estimation.paper"} <= tables


def _value(default: str):
    import ast

    if default == "(none)":
        return None
    return ast.literal_eval(default.replace("true", "True").replace("false", "False"))


def test_every_listed_key_takes_its_default_and_refuses_a_wrong_type():
    sc = fs.load_scenario("paper")
    for table, key, default, rule, _ in key_rows():
        if table.startswith("[") or default == "(none)":
            continue  # array-of-tables items and keys whose default is "absent"
        dotted = f"{table}.{key}"
        value = _value(default)
        moved = sc.with_overrides({dotted: value})
        assert moved.raw is not sc.raw
        bad = "text" if not isinstance(value, str) else 12345
        with pytest.raises(fs.ScenarioError) as refused:
            sc.with_overrides({dotted: bad})
        assert str(refused.value) == f"{dotted} = {bad!r}: must be {rule}"


def test_the_command_prints_the_same_keys(capsys):
    assert main(["scenarios", "--keys"]) == 0
    out = capsys.readouterr().out
    for table, key, *_ in key_rows():
        assert f"[{table}]" in out and f"  {key} = " in out
