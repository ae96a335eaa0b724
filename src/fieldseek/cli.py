"""The ``fieldseek`` command line.

Every bad argument or scenario value ends in one line on stderr naming it, and exit status 2.
"""

from __future__ import annotations

import sys
from pathlib import Path

import click
import numpy as np

from fieldseek import __version__
from fieldseek.scenario import Scenario, ScenarioError, load_scenario

#: Exit status for bad input (as argparse and click use).
EXIT_BAD_INPUT = 2


def _scenario(name: str) -> Scenario:
    return load_scenario(name)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="fieldseek")
def cli() -> None:
    """Multi-robot source seeking and field reconstruction of advection-diffusion fields."""


@cli.command()
@click.argument("scenario", default="paper")
@click.option("--steps", type=click.IntRange(min=0), default=None,
              help="Steps of dt to simulate (default: the scenario's run.steps).")
@click.option("--every", "record_every", type=click.IntRange(min=1), default=None,
              help="Snapshot interval in steps (default: the scenario's run.record_every).")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Output folder (default: runs/<scenario>-simulate).")
def simulate(scenario: str, steps: int | None, record_every: int | None,
             out: Path | None) -> None:
    """Simulate the true field of SCENARIO (no robots); write netCDF snapshots and a PNG strip."""
    from fieldseek.experiment.netcdf import save_dataset, snapshots_dataset
    from fieldseek.field.simulation import make_truth_stepper, simulate_field, snapshot_steps
    from fieldseek.plotting import save_snapshot_strip

    sc = _scenario(scenario)
    steps = sc.run.steps if steps is None else steps
    every = sc.run.record_every if record_every is None else record_every
    out = Path("runs") / f"{sc.name}-simulate" if out is None else out
    stepper = make_truth_stepper(sc)
    if stepper.substeps > 1:
        click.echo(f"note: dt = {sc.field.dt:g} exceeds the stability limit "
                   f"{stepper.stability_limit:.3g}; taking {stepper.substeps} substeps per step",
                   err=True)
    frames = simulate_field(sc, steps, record_every=every)
    times = np.array(snapshot_steps(steps, every), dtype=np.float64) * sc.field.dt
    ds = snapshots_dataset(sc.grid, times, {"concentration": frames},
                           {"scenario": sc.name, "fieldseek_version": __version__,
                            "scheme": stepper.scheme, "substeps": stepper.substeps})
    save_dataset(ds, out / "field.nc")
    save_snapshot_strip(sc.grid, times, frames, out / "figures" / "snapshots.png",
                        title=f"{sc.name}: true field")
    click.echo(f"wrote {out / 'field.nc'} and {out / 'figures' / 'snapshots.png'} "
               f"({len(times)} snapshots, scheme {stepper.scheme})")


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit status (2 on bad input, with one line)."""
    try:
        cli.main(args=argv, prog_name="fieldseek", standalone_mode=False)
    except ScenarioError as err:
        click.echo(f"fieldseek: error: {err}", err=True)
        return EXIT_BAD_INPUT
    except click.exceptions.Abort:
        click.echo("fieldseek: aborted", err=True)
        return 130
    except click.ClickException as err:
        click.echo(f"fieldseek: error: {err.format_message()}", err=True)
        return EXIT_BAD_INPUT
    return 0


def entry_point() -> None:
    """Console-script entry point."""
    sys.exit(main())
