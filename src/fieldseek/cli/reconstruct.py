"""``fieldseek reconstruct``: a mapper run offline on logged readings."""

from __future__ import annotations

from pathlib import Path

import click

from fieldseek.cli.common import (
    OUT_FOLDER,
    failure,
    force_option,
    load_cli_plugins,
    override_option,
    parse_override,
    plugin_option,
    refuse_used_folder,
    staged_output,
)
from fieldseek.scenario import ScenarioError

__all__ = ["reconstruct"]


@click.command()
@click.argument("readings", type=click.Path(path_type=Path))
@click.option("--scenario", default=None,
              help="Scenario name or file for the domain, θ/v (or estimation.identify), team "
                   "and sensors (default: the run's own for a result.nc, else paper).")
@click.option("--method", default=None,
              help="Reconstruction method (mapper), e.g. paper, plume, enkf "
                   "(default: the scenario's estimation.method).")
@click.option("--out", required=True, type=OUT_FOLDER,
              help="Output folder: reconstruction.nc, summary.json, figures/ (a folder "
                   "holding files is refused unless --force).")
@override_option
@force_option
@plugin_option
def reconstruct(readings: Path, scenario: str | None, method: str | None, out: Path,
                overrides: tuple[str, ...], force: bool, plugins: tuple[str, ...]) -> None:
    """Map READINGS offline: a result.nc, or a CSV (or Parquet) time,robot,x,y,value[,noise_std].

    The readings are replayed through the sensor-health test, the cooperative filter and
    the mapper on the scenario's domain; the map is kept every run.record_every steps and at
    the last, and scored where READINGS holds the truth (a result.nc). Nothing is written
    when the file or the scenario is refused.
    """
    from fieldseek.experiment.io import write_json
    from fieldseek.experiment.reconstruct import (
        logged_readings,
        reconstruct_logged,
        reconstruction_scenario,
    )

    refuse_used_folder(out, force)  # before the work, not after it
    load_cli_plugins(plugins)
    logged = logged_readings(readings)
    pairs = dict(parse_override(text) for text in overrides)
    if method is not None:
        pairs["estimation.method"] = method
    sc = reconstruction_scenario(logged, scenario, pairs)
    try:
        rec = reconstruct_logged(logged, sc)
    except ScenarioError:
        raise
    except Exception as err:  # noqa: BLE001 - a failing mapper is one line, exit 1
        raise failure(f"the reconstruction of {readings} with {sc.estimation.method}",
                      err) from None
    summary = {**rec.summary(), "scenario_source": scenario, "overrides": list(overrides)}
    with staged_output(out, force, "reconstruct") as stage:
        rec.save(stage / "reconstruction.nc")
        figures = [out / "figures" / p.name for p in _save_figures(rec, stage / "figures")]
        write_json(stage / "summary.json", summary)
    score = ("" if summary["final_normalized_error"] is None else
             f", final mapping error {summary['final_mapping_error']:.1f} (normalised "
             f"{summary['final_normalized_error']:.3f})")
    counts = summary["readings"]
    click.echo(f"{sc.name} / {rec.method}: {summary['steps']} steps from {len(rec.readings)} "
               f"readings ({counts['used']} used, {counts['rejected']} rejected, "
               f"{counts['missing']} missing){score}")
    click.echo(f"wrote {out / 'reconstruction.nc'}, {out / 'summary.json'} and "
               f"{len(figures)} figures in {out / 'figures'}")


def _save_figures(rec: object, folder: Path) -> list[Path]:
    """The map's frames, their σ and (with a truth) their error, as snapshot strips."""
    import numpy as np

    from fieldseek.experiment.reconstruct import Reconstruction
    from fieldseek.plotting import save_snapshot_strip

    assert isinstance(rec, Reconstruction)
    title = f"{rec.scenario} / {rec.method} (offline)"
    paths = [save_snapshot_strip(rec.grid, rec.times, rec.estimate,
                                 folder / "reconstruction.png", title=f"{title}: map ẑ")]
    if rec.std is not None:
        paths.append(save_snapshot_strip(rec.grid, rec.times, rec.std,
                                         folder / "reconstruction_std.png",
                                         title=f"{title}: σ"))
    if rec.truth is not None:
        paths.append(save_snapshot_strip(rec.grid, rec.times, np.abs(rec.truth - rec.estimate),
                                         folder / "reconstruction_error.png",
                                         title=f"{title}: error |z − ẑ|"))
    return paths
