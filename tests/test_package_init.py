"""``import fieldseek`` stays light: heavy modules load with the code that needs them."""

import subprocess
import sys

import pytest

#: Modules of ~0.3-1 s each that neither the import nor a plain episode may load.
HEAVY = ("xarray", "pandas", "scipy.optimize", "scipy.stats", "matplotlib", "distributed")


def _loaded_after(code: str) -> list[str]:
    """The HEAVY modules in ``sys.modules`` after running ``code`` in a fresh interpreter."""
    probe = f"{code}\nimport sys\nprint(' '.join(m for m in {HEAVY!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=True)
    return out.stdout.split()


def test_import_fieldseek_loads_none_of_the_heavy_modules():
    assert _loaded_after("import fieldseek") == []


def test_the_public_names_resolve_and_unknown_ones_fail():
    import fieldseek as fs

    for name in fs.__all__:
        assert getattr(fs, name) is not None, name
    assert set(fs.__all__) <= set(dir(fs))
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        fs.nope  # noqa: B018


@pytest.mark.slow
def test_an_episode_and_the_command_line_load_them_only_when_used():
    episode = ("import fieldseek as fs\n"
               "fs.run_episode(fs.load_scenario('paper'), steps=3, method='paper')")
    assert _loaded_after(episode) == []
    assert _loaded_after("import fieldseek.cli") == []
    saved = episode.replace("fs.run_episode(", "r = fs.run_episode(") + (
        "\nimport tempfile, pathlib\n"
        "r.save(pathlib.Path(tempfile.mkdtemp()) / 'r.nc')")
    assert {"xarray", "pandas"} <= set(_loaded_after(saved))  # the probe can see them
