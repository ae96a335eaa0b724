"""The ``fieldseek`` command line.

Every bad argument or scenario value ends in one line on stderr naming it, and exit status 2.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import click
import numpy as np

from fieldseek._version import __version__
from fieldseek.cli.common import (
    EXIT_BAD_INPUT,
    EXIT_FAILURE,
    OUT_FOLDER,
    RunFailure,
    cli_scenario,
    default_output,
    failure,
    force_option,
    load_cli_plugins,
    note,
    one_line,
    override_option,
    overrides_tag,
    plugin_option,
    staged_output,
)
from fieldseek.experiment.limits import MAX_COMPARE_SEEDS, MAX_SEED
from fieldseek.experiment.metrics import ERROR_TARGETS
from fieldseek.scenario import ScenarioError

__all__ = ["EXIT_BAD_INPUT", "EXIT_FAILURE", "EXIT_INTERRUPTED", "cli", "entry_point", "main"]

#: Exit status after Ctrl-C (128 + SIGINT, as shells report it).
EXIT_INTERRUPTED = 130
#: Environment variable that, when set, lets an unexpected error end in its traceback.
TRACEBACK_ENV = "FIELDSEEK_TRACEBACK"


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="fieldseek")
def cli() -> None:
    """Multi-robot source seeking and field reconstruction of advection-diffusion fields."""


@cli.command()
@click.argument("scenario", default="paper")
@click.option("--steps", type=click.IntRange(min=1), default=None,
              help="Steps of dt to simulate (run.steps; default: the scenario's).")
@click.option("--every", "record_every", type=click.IntRange(min=1), default=None,
              help="Snapshot interval in steps (run.record_every; default: the scenario's).")
@click.option("--out", type=OUT_FOLDER, default=None,
              help="Output folder (default: runs/<scenario>-simulate, and -set<hash> of the "
                   "--set, --steps and --every values when given).")
@override_option
@force_option
def simulate(scenario: str, steps: int | None, record_every: int | None,
             out: Path | None, overrides: tuple[str, ...], force: bool) -> None:
    """Simulate the true field of SCENARIO (no robots); write netCDF snapshots and a PNG strip."""
    from fieldseek.experiment.limits import check_memory, simulation_bytes

    flags = {"run.steps": steps, "run.record_every": record_every}
    sc = cli_scenario(scenario, overrides, flags)
    steps, every = sc.run.steps, sc.run.record_every
    check_memory(simulation_bytes(sc, steps, every),
                 f"simulate: {steps} steps every {every} on domain.size = {list(sc.grid.shape)}",
                 hint="fewer --steps, a larger --every or a smaller domain.size")
    out = default_output(out, (sc.name, "name"), ("simulate", ""),
                         (overrides_tag(overrides, flags), ""))
    with staged_output(out, force, "simulate") as stage:
        snapshots, scheme = _simulate_into(sc, stage, steps, every)
    click.echo(f"wrote {out / 'field.nc'} and {out / 'figures' / 'snapshots.png'} "
               f"({snapshots} snapshots, scheme {scheme})")


def _simulate_into(sc: Any, out: Path, steps: int, every: int) -> tuple[int, str]:
    """Simulate ``sc``'s true field; write ``out/field.nc`` and its strip; (snapshots, scheme)."""
    from fieldseek.experiment.netcdf import save_dataset, snapshots_dataset
    from fieldseek.plotting import save_snapshot_strip
    from fieldseek.truth import make_truth_stepper, simulate_field, snapshot_steps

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
    return len(times), stepper.scheme


@cli.command()
@click.argument("name", required=False)
@click.option("--keys", is_flag=True,
              help="List every scenario key: its table, default, valid values and meaning "
                   "(the strategies' and mappers' own tables too, plugins included).")
@plugin_option
def scenarios(name: str | None, keys: bool, plugins: tuple[str, ...]) -> None:
    """List the built-in scenarios, or print NAME's file as a template to start from.

    A file of your own can build on one with a top-level ``base = "paper"`` line and change
    only the keys it gives.
    """
    from fieldseek.scenario import builtin_scenarios, scenario_summary, scenario_template

    load_cli_plugins(plugins)
    if keys:
        from fieldseek.scenario.keys import text_listing

        click.echo(text_listing(), nl=False)
        return
    if name is not None:
        click.echo(scenario_template(name), nl=False)
        return
    names = builtin_scenarios()
    width = max(len(n) for n in names)
    for n in names:
        click.echo(f"{n:<{width}}  {scenario_summary(n)}")
    click.echo("(fieldseek scenarios NAME prints one as a template; a file may start from one "
               "with base = \"NAME\")")


def _progress_bar(total: int, label: str) -> Any:
    """A tqdm bar on stderr, shown only when stderr is a terminal."""
    from tqdm import tqdm

    return tqdm(total=total, desc=label, unit="step" if "episode" in label else "run",
                disable=not sys.stderr.isatty(), leave=False)


def _strategy_names(text: str, option: str = "--strategies") -> list[str]:
    from fieldseek.planning.registry import available_strategies

    names = [n.strip() for n in text.split(",") if n.strip()]
    known = available_strategies()
    for name in names:
        if name not in known:
            raise click.BadParameter(f"unknown strategy {name!r}; known: {', '.join(known)}",
                                     param_hint=option)
    for name in names:
        if names.count(name) > 1:
            raise click.BadParameter(f"strategy {name!r} given twice", param_hint=option)
    if not names:
        raise click.BadParameter("give at least one strategy", param_hint=option)
    return names


def _method_names(text: str, option: str = "--methods") -> list[str]:
    from fieldseek.estimation.registry import available_mappers

    names = [n.strip() for n in text.split(",") if n.strip()]
    known = available_mappers()
    for name in names:
        if name not in known:
            raise click.BadParameter(f"unknown method {name!r}; known: {', '.join(known)}",
                                     param_hint=option)
    if not names:
        raise click.BadParameter("give at least one method", param_hint=option)
    if len(set(names)) != len(names):
        raise click.BadParameter(f"a method is named twice in {text!r}", param_hint=option)
    return names


def _strategy_name(text: str) -> str:
    names = _strategy_names(text, "--strategy")
    if len(names) > 1:
        raise click.BadParameter(f"give one strategy, got {', '.join(names)} (compare takes "
                                 "several)", param_hint="--strategy")
    return names[0]


def _method_name(text: str) -> str:
    names = _method_names(text, "--method")
    if len(names) > 1:
        raise click.BadParameter(f"give one method, got {', '.join(names)} (compare --methods "
                                 "takes several)", param_hint="--method")
    return names[0]


@cli.command()
@click.argument("scenario", default="paper")
@click.option("--strategy", default=None, help="Strategy name (default: the scenario's).")
@click.option("--seed", type=click.IntRange(min=0, max=MAX_SEED), default=None,
              help="Seed, 0 to 2**63 - 1 (default: the scenario's run.seed).")
@click.option("--steps", type=click.IntRange(min=1), default=None,
              help="Step budget K (default: the scenario's run.steps).")
@click.option("--out", type=OUT_FOLDER, default=None,
              help="Output folder (default: runs/<scenario>-<strategy>-<method>-<seed>, and "
                   "-set<hash> of the --set and --steps values when given).")
@click.option("--method", default=None,
              help="Reconstruction method (mapper), e.g. paper, plume, enkf "
                   "(default: the scenario's estimation.method).")
@click.option("--no-animation", is_flag=True, help="Skip the GIF (it takes a few seconds).")
@override_option
@force_option
@plugin_option
def run(scenario: str, strategy: str | None, seed: int | None, steps: int | None,
        out: Path | None, method: str | None, no_animation: bool,
        overrides: tuple[str, ...], force: bool, plugins: tuple[str, ...]) -> None:
    """Run one episode on SCENARIO; write summary.json, result.nc and figures."""
    from fieldseek.experiment.io import write_json
    from fieldseek.experiment.limits import check_episode
    from fieldseek.experiment.runner import run_episode
    from fieldseek.plotting import save_run_figures

    load_cli_plugins(plugins)
    flags = {"planner.strategy": None if strategy is None else _strategy_name(strategy),
             "estimation.method": None if method is None else _method_name(method),
             "run.seed": seed, "run.steps": steps}
    sc = cli_scenario(scenario, overrides, flags)
    strategy, seed, budget = sc.planner.strategy, sc.run.seed, sc.run.steps
    budget_name = f"run.steps = {budget}" if steps is None else f"--steps {budget}"
    check_episode(sc, budget, what=f"run: {budget_name} on domain.size = "
                  f"{list(sc.grid.shape)} with run.record_every = {sc.run.record_every}")
    out = default_output(out, (sc.name, "name"), (strategy, "--strategy"),
                         (sc.estimation.method, "--method"), (str(seed), "--seed"),
                         (overrides_tag(overrides, flags, NAMED_RUN_KEYS), ""))
    with staged_output(out, force, "run") as stage:
        try:
            with _progress_bar(budget, "episode") as bar:
                res = run_episode(sc, progress=lambda done, total: bar.update(1))
        except ScenarioError:
            raise
        except Exception as err:  # noqa: BLE001 - a failing episode is one line, exit 1
            raise failure(f"the episode ({sc.name} / {strategy} / seed {seed})", err) from None
        summary = {**res.summary(), "scenario_source": scenario, "overrides": list(overrides)}
        res.save(stage / "result.nc")
        figs = save_run_figures(res, stage / "figures", animation=not no_animation)
        write_json(stage / "summary.json", summary)
    click.echo(f"{sc.name} / {strategy} / {res.estimation_method} / seed {seed}: "
               f"{res.steps} steps, final mapping error "
               f"{summary['final_mapping_error']:.1f} (normalised "
               f"{summary['final_normalized_error']:.3f}), coverage {summary['coverage']:.3f}, "
               f"{summary['sources_found']} sources declared, "
               f"{summary['steps_per_second']:.0f} steps/s")
    _echo_run_notes(summary)
    click.echo(f"wrote {out / 'summary.json'}, {out / 'result.nc'} and "
               f"{len(figs)} figures in {out / 'figures'}")


#: Scenario keys a run's default folder names (the others given go into its overrides tag).
NAMED_RUN_KEYS = ("planner.strategy", "estimation.method", "run.seed")


def _echo_run_notes(summary: dict[str, Any]) -> None:
    """The lines a run adds when it has a map's σ, learned parameters, or ended early."""
    if summary["final_calibration"] is not None:
        click.echo(f"  map: mean σ {summary['final_std_mean']:.3g}, "
                   f"|z - ẑ| <= 2σ on {100 * summary['final_calibration']:.1f}% of signal nodes "
                   f"({100 * summary['final_calibration_all']:.1f}% of all); "
                   f"θ = {summary['diffusion_estimate']:.4g}, v = "
                   f"[{summary['advection_estimate'][0]:.3g}, "
                   f"{summary['advection_estimate'][1]:.3g}]")
    if summary["speed_clamps"]:
        click.echo(f"  note: the planner asked for more than v_c on {summary['speed_clamps']} "
                   "steps; clamped to v_c", err=True)
    if summary["end_reason"] != "budget":
        click.echo(f"  note: the episode ended early: {summary['end_reason']}", err=True)


@cli.command()
@click.argument("scenario", default="paper")
@click.option("--strategies", default="proposed,lawnmower,random", show_default=True,
              help="Comma-separated strategy names; the first is compared with each other.")
@click.option("--seeds", type=click.IntRange(min=1, max=MAX_COMPARE_SEEDS), default=20,
              show_default=True, help="Number of seeds (0..N-1), the same for every strategy.")
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="Worker processes (default: the number of CPUs).")
@click.option("--methods", default=None,
              help="Comma-separated reconstruction methods to cross with the strategies, "
                   "e.g. paper,plume,enkf (default: the scenario's estimation.method).")
@click.option("--error-target", type=click.FloatRange(min=0.0, min_open=True), default=0.05,
              show_default=True,
              help="Normalised e_M whose steps-to-reach (median, 95% CI) is printed and added "
                   "to comparison.json (besides " + ", ".join(f"{x:g}" for x in ERROR_TARGETS)
                   + ").")
@click.option("--out", type=OUT_FOLDER, default=None,
              help="Output folder (default: runs/<scenario>-compare-<strategies>-<methods>-"
                   "<N>seeds, and -set<hash> of the --set values when given).")
@override_option
@force_option
@plugin_option
def compare(scenario: str, strategies: str, seeds: int, workers: int | None,
            methods: str | None, error_target: float, out: Path | None,
            overrides: tuple[str, ...], force: bool, plugins: tuple[str, ...]) -> None:
    """Compare strategies over many seeds on SCENARIO (the paper's Fig. 5 with statistics)."""
    import os

    from fieldseek.experiment.limits import check_memory, comparison_bytes, worker_count
    from fieldseek.studies.compare import arm_scenarios

    load_cli_plugins(plugins)
    sc = cli_scenario(scenario, overrides)
    strategy_list = _strategy_names(strategies)
    method_list = None if methods is None else _method_names(methods)
    variants = arm_scenarios(sc, strategy_list, method_list)  # bad input: before any output
    arms = len(strategy_list) * (1 if method_list is None else len(method_list))
    runs = arms * seeds
    if workers is None:
        workers = min(os.cpu_count() or 1, runs)
    else:
        workers, warning = worker_count(workers, runs)
        if warning:
            note(warning)
    check_memory(comparison_bytes(sc, runs, workers),
                 f"compare: {arms} strategies x methods x --seeds {seeds} of run.steps = "
                 f"{sc.run.steps} on domain.size = {list(sc.grid.shape)}",
                 hint="fewer --seeds or --workers, or a smaller scenario")
    out = default_output(out, (sc.name, "name"), ("compare", ""),
                         ("_".join(strategy_list), "--strategies"),
                         ("_".join(method_list or [sc.estimation.method]), "--methods"),
                         (f"{seeds}seeds", "--seeds"), (overrides_tag(overrides), ""))
    with staged_output(out, force, "compare") as stage:
        doc = _compare_into(stage, sc, strategy_list, method_list, seeds, workers, variants,
                            plugins, error_target, overrides)
    _echo_comparison(doc, out, error_target, sc.planner.confidence)
    if doc.get("failed"):
        from fieldseek.studies.compare import FailedRun, failed_list

        failures = [FailedRun(f["arm"], f["seed"], None, f["error"]) for f in doc["failed"]]
        raise RunFailure(f"{len(failures)} of {runs} runs failed (their seeds are left out of "
                         f"every arm; all listed in comparison.json \"failed\"): "
                         f"{failed_list(failures)}")


def _compare_into(out: Path, sc: Any, strategy_list: list[str], method_list: list[str] | None,
                  seeds: int, workers: int, variants: Any, plugins: tuple[str, ...],
                  error_target: float, overrides: tuple[str, ...]) -> dict[str, Any]:
    """Run the comparison; write ``out/comparison.json`` and its figures; return the doc."""
    from fieldseek.experiment.io import write_json
    from fieldseek.plotting import plot_mapping_error, plot_paired_differences
    from fieldseek.studies.compare import compare_strategies

    seed_list = list(range(seeds))
    runs = len(variants) * seeds
    if seeds == 1:
        note("note: --seeds 1 gives no confidence interval (it is the mean itself) and no "
             "paired test (its p-values are null in comparison.json)")
    try:
        with _progress_bar(runs, "episodes") as bar:
            doc = compare_strategies(sc, strategy_list, seed_list, workers,
                                     on_outcome=lambda _: bar.update(1), methods=method_list,
                                     plugins=plugins, error_targets=(error_target,),
                                     variants=variants)
    except ScenarioError:
        raise
    except Exception as err:  # noqa: BLE001 - a failing episode or a lost worker: exit 1
        raise failure("the comparison", err) from None
    names = list(doc["strategies"])
    curves = {n: np.array(doc["strategies"][n]["mean_curve"]) for n in names}
    bands = {n: (np.array(doc["strategies"][n]["band95"][0]),
                 np.array(doc["strategies"][n]["band95"][1])) for n in names}
    what = (f"{sc.name} / {', '.join(strategy_list)} / "
            + (f"mapper {sc.estimation.method}" if method_list is None
               else f"mappers {', '.join(method_list)}"))
    n_seeds = len(doc["seeds"])
    plot_mapping_error(curves, out / "figures" / "mapping_error.png", sc.field.dt, bands,
                       title=f"{what}:\nmean mapping error over {n_seeds} seeds (95% band)")
    pairs = {**doc["paired"], **doc.get("paired_methods", {})}
    values = {n: np.array(doc["strategies"][n]["final_mapping_error"]["values"]) for n in names}
    plot_paired_differences({p: values[p.split(" - ")[0]] - values[p.split(" - ")[1]]
                             for p in pairs}, out / "figures" / "paired_differences.png",
                            title=f"{what}:\npaired differences over {n_seeds} seeds")
    write_json(out / "comparison.json", {**doc, "overrides": list(overrides)})
    return doc


def _echo_comparison(doc: dict[str, Any], out: Path, error_target: float,
                     confidence: float) -> None:
    """Print each arm's line, the paired differences and where the files went."""
    names = list(doc["strategies"])
    pairs = {**doc["paired"], **doc.get("paired_methods", {})}
    width = max(len(n) for n in names)
    for n in names:
        f = doc["strategies"][n]["final_mapping_error"]
        e = doc["strategies"][n]["final_normalized_error"]
        t = doc["strategies"][n]["steps_to_error"][f"{error_target:g}"]
        click.echo(f"{n:>{width}s}: final mapping error {f['mean']:8.1f} ± {f['std']:6.1f}  "
                   f"95% CI [{f['ci95'][0]:.1f}, {f['ci95'][1]:.1f}]  normalised "
                   f"{e['mean']:.3f}; steps to {error_target:g}: median {_step(t['median'])} "
                   f"[{_step(t['ci95'][0])}, {_step(t['ci95'][1])}] ({t['reached']}/{t['n']} "
                   "reached)" + _confidence_note(doc["strategies"][n]["steps_to_confidence"],
                                                  confidence))
    for pair, p in pairs.items():
        click.echo(f"  {pair}: mean {p['mean_difference']:.1f}, 95% CI "
                   f"[{p['ci95'][0]:.1f}, {p['ci95'][1]:.1f}], paired t p = {p['t_pvalue']:.2g}")
    click.echo(f"wrote {out / 'comparison.json'} and {out / 'figures'}/"
               "{mapping_error,paired_differences}.png")


def _confidence_note(c: dict[str, Any], threshold: float) -> str:
    """``; confident at step median [CI] (k/n)`` when ``planner.confidence`` is set."""
    if threshold <= 0.0:
        return ""
    return (f"; confident (planner.confidence = {threshold:g}) at step median "
            f"{_step(c['median'])} [{_step(c['ci95'][0])}, {_step(c['ci95'][1])}] "
            f"({c['reached']}/{c['n']})")


def _step(k: float | None) -> str:
    return "never" if k is None else f"{k:.0f}"


def _register_study_commands() -> None:
    from fieldseek.cli.reconstruct import reconstruct
    from fieldseek.cli.sweep import report, sweep

    cli.add_command(sweep)
    cli.add_command(report)
    cli.add_command(reconstruct)


_register_study_commands()


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit status.

    Every outcome but success is one line on stderr: bad input exits with 2, a failure while
    working (an episode that raised, a lost worker, a disk that filled up) with 1, Ctrl-C with
    130. Set ``FIELDSEEK_TRACEBACK=1`` to see the traceback of an unexpected error.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after ``fieldseek`` (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status: 0, 1 (a run failed), 2 (bad input) or 130 (interrupted).
    """
    import os

    try:
        cli.main(args=argv, prog_name="fieldseek", standalone_mode=False)
    except ScenarioError as err:
        click.echo(f"fieldseek: error: {one_line(str(err), 1000)}", err=True)
        return EXIT_BAD_INPUT
    except (click.exceptions.Abort, KeyboardInterrupt):
        click.echo("fieldseek: interrupted (every file written so far is whole)", err=True)
        return EXIT_INTERRUPTED
    except RunFailure as err:
        click.echo(f"fieldseek: error: {one_line(err.format_message(), 1000)}", err=True)
        return EXIT_FAILURE
    except click.ClickException as err:
        click.echo(f"fieldseek: error: {one_line(err.format_message(), 1000)}", err=True)
        return EXIT_BAD_INPUT
    except Exception as err:
        if os.environ.get(TRACEBACK_ENV):
            raise
        click.echo(f"fieldseek: error: {failure('the command', err).format_message()} "
                   f"(set {TRACEBACK_ENV}=1 for the traceback)", err=True)
        return EXIT_FAILURE
    return 0


def entry_point() -> None:
    """Console-script entry point."""
    sys.exit(main())
