"""The ``impc-pipeline`` command line: parse, load the typed config, call a stage."""

from __future__ import annotations

import functools
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, ParamSpec, TypeVar

import typer
from typer.core import TyperCommand

import impc
from impc.errors import ConfigError, ImpcError

P = ParamSpec("P")
R = TypeVar("R")

app = typer.Typer(
    name="impc-pipeline",
    help="Imperative MPC for UAV attitude control: generate, ingest, train, eval.",
    no_args_is_help=True,
    add_completion=False,
    rich_markup_mode=None,  # click's plain help: rich loads only with a progress bar
)


@app.callback()
def _main() -> None:
    """Imperative MPC pipeline (He, Qiu, Geng, L4DC 2025), offline from flight logs."""


def user_errors(fn: Callable[P, R]) -> Callable[P, R]:
    """Turn an :class:`ImpcError` into ``error: <message>`` on stderr and exit code 1."""

    @functools.wraps(fn)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        try:
            return fn(*args, **kwargs)
        except ImpcError as err:
            typer.echo(f"error: {err}", err=True)
            raise typer.Exit(1) from None

    return wrapper


@app.command()
def version() -> None:
    """Print the package version."""
    typer.echo(impc.__version__)


def _config_keys(*sections: tuple[str, str]) -> type[TyperCommand]:
    """A command class whose ``--help`` epilog lists every key of its params sections.

    ``sections`` are (model name in :mod:`impc.stages.sections`, params section). The models
    load only when the help is shown, so neither ``--help`` of the app nor a command that
    runs pays for them; they import no torch, numba or simulator either way.
    """

    class _WithKeys(TyperCommand):
        @property
        def epilog(self) -> str:
            from impc.stages.sections import config_keys_help

            return config_keys_help(sections)

        @epilog.setter
        def epilog(self, _value: str | None) -> None:
            """click's constructor sets ``epilog``; the property computes it instead."""

    return _WithKeys


@app.command(cls=_config_keys(("IngestConfig", "ingest")))
@user_errors
def ingest(
    file: Annotated[
        Path | None, typer.Argument(help="one log to ingest; omitted: every source in sources.yaml")
    ] = None,
    kind: Annotated[str | None, typer.Option(help="with FILE: ros1, ros2 or ulog")] = None,
    out: Annotated[Path | None, typer.Option(help="with FILE: the flight folder to write")] = None,
    topic: Annotated[
        list[str] | None, typer.Option(help="with FILE: SOURCE_TOPIC=SCHEMA_TOPIC, repeatable")
    ] = None,
    select: Annotated[str, typer.Option(help="with FILE: all, armed or in_air")] = "all",
    strict: Annotated[
        bool, typer.Option(help="with FILE: refuse a damaged log instead of keeping what validates")
    ] = False,
    params: Annotated[Path, typer.Option(help="params file")] = Path("pipeline/params.yaml"),
    set_: Annotated[
        list[str] | None, typer.Option("--set", help="override ingest.KEY=VALUE, repeatable")
    ] = None,
) -> None:
    """Ingest real logs (ROS 1/2 bags, PX4 ULogs) into flight folders."""
    from impc.stages import ingest as stage

    if file is None:
        cfg, paths = stage.load_config(params, set_ or [])
        for done in stage.run(cfg, paths, Path.cwd()):
            typer.echo(f"wrote {done}")
        return
    if kind is None or out is None:
        raise ConfigError("ingest FILE needs --kind and --out", file)
    pairs = [t.split("=", 1) for t in topic or []]
    if any(len(p) != 2 for p in pairs):
        raise ConfigError("--topic takes SOURCE_TOPIC=SCHEMA_TOPIC", file)
    topics = {a: b for a, b in pairs} or None
    stage.ingest_file(file, kind, out, topics, select, strict=strict)  # type: ignore[arg-type]
    typer.echo(f"wrote {out}")


def _progress() -> Any:
    """A rich progress bar with elapsed and remaining time."""
    from rich import progress as rp

    return rp.Progress(
        rp.TextColumn("[bold]{task.description}"), rp.BarColumn(), rp.MofNCompleteColumn(),
        rp.TimeElapsedColumn(), rp.TimeRemainingColumn(),
    )  # fmt: skip


PARAMS_OPT = typer.Option(help="the pipeline's params file")
SET_OPT = typer.Option("--set", help="override a key of the stage's section: KEY=VALUE")


@app.command(cls=_config_keys(("GenerateConfig", "generate")))
@user_errors
def generate(
    params: Annotated[Path, PARAMS_OPT] = Path("pipeline/params.yaml"),
    set_: Annotated[list[str] | None, SET_OPT] = None,
) -> None:
    """Fly the scenarios with IMU+MPC (initial-guess parameters) and log every flight.

    Writes paths.sim_dir/{train,test}/<flight>/ and paths.sim_dir/flights.parquet.
    """
    from rich.console import Console
    from rich.table import Table

    from impc.stages import generate as stage

    cfg, paths = stage.load_config(params, set_ or [])
    flights = stage.plan(cfg, paths.scenarios_dir)  # validates before anything is shown
    with _progress() as bar:
        task = bar.add_task(f"generate {len(flights)} flights (control steps)", total=None)

        def tick(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        index = stage.run(cfg, paths, tick, flights)
    summary = stage.summarise(index)
    table = Table(title=f"generate: {len(index)} flights -> {paths.sim_dir}")
    for col in summary.columns:
        table.add_column(col, justify="right")
    for row in summary.iter_rows():
        table.add_row(*(f"{v:.3f}" if isinstance(v, float) else str(v) for v in row))
    Console().print(table)


MOVED_VARIANTS = {"ppo": "train-ppo", "effectiveness": "train-real"}  # now own commands


def moved(flag: str, command: str) -> ConfigError:
    """The one-line error of a removed flag: it names the command that replaced it."""
    return ConfigError(f"{flag} is now its own command: impc-pipeline {command}")


def _train_tick(bar: Any, task: Any, label: Callable[[int, dict[str, float], str], str]) -> Any:
    """Progress callback of a bi-level training; ``label(done, row, errors)`` describes it."""

    def tick(done: int, total: int, row: dict[str, float]) -> None:
        errs = " ".join(f"{k[:-4]} {100 * v:+.2f}%" for k, v in row.items() if k.endswith("_err"))
        bar.update(task, completed=done, total=total, description=label(done, row, errs))

    return tick


def _fly_tick(bar: Any, task: Any, label: str) -> Callable[[str, int, int], None]:
    """Progress callback of an evaluation: the variant or airframe flying, shards done."""

    def tick(name: str, done: int, total: int) -> None:
        bar.update(task, description=f"{label} {name} (control steps)", completed=done, total=total)

    return tick


@app.command(cls=_config_keys(("TrainStageConfig", "train")))
@user_errors
def train(
    variant: Annotated[str, typer.Option(help="imu_plus(_start) mpc_plus impc twin")] = "mpc_plus",
    objective: Annotated[
        str | None, typer.Option(help="bilevel or replay (default: train.trainer.objective)")
    ] = None,
    params: Annotated[Path, PARAMS_OPT] = Path("pipeline/params.yaml"),
    set_: Annotated[list[str] | None, SET_OPT] = None,
    rounds: Annotated[bool, typer.Option("--rounds", hidden=True)] = False,
    data: Annotated[Path | None, typer.Option(help="twin: an ingested flight folder")] = None,
    joint: Annotated[
        bool, typer.Option("--joint", help="impc: train jointly, not from mpc_plus + imu_plus")
    ] = False,
) -> None:
    """Learn a bi-level variant from the logged flights; writes paths.models_dir/<variant>/.

    impc: assembled from the trained mpc_plus + imu_plus where they match (same bytes).
    twin: --data datasets/real/NAME, section train_twin; writes paths.models_dir/twin/NAME/."""
    if rounds:
        raise moved("train --rounds", "train-rounds")
    if variant == "twin":
        from impc.stages import train_twin as twin

        if data is None:
            raise ConfigError("train --variant twin needs --data (an ingested flight folder)")
        return typer.echo(f"wrote {twin.run(*twin.load_config(params, set_ or []), data)}")
    if variant in MOVED_VARIANTS:
        raise moved(f"train --variant {variant}", MOVED_VARIANTS[variant])
    if variant not in (known := ("imu_plus", "imu_plus_start", "mpc_plus", "impc")):
        raise ConfigError(f"--variant must be {', '.join(known)} or twin, got {variant!r}")
    if objective not in (None, "bilevel", "replay"):
        raise ConfigError(f"--objective must be bilevel or replay, got {objective!r}")
    from impc.stages import train as stage

    cfg, paths = stage.load_config(params, set_ or [], variant, objective)  # type: ignore[arg-type]
    with _progress() as bar:
        task = bar.add_task(f"train {variant}", total=cfg.trainer.iterations)
        tick = _train_tick(bar, task, lambda _, r, e: f"train {variant} loss {r['loss']:.4g} {e}")
        out = stage.run(cfg, paths, tick, reuse=not joint, log=typer.echo)
    typer.echo(f"wrote {out}")


@app.command("train-rounds", cls=_config_keys(("TrainRoundsConfig", "train_rounds")))
@user_errors
def train_rounds(
    params: Annotated[Path, PARAMS_OPT] = Path("pipeline/params.yaml"),
    set_: Annotated[list[str] | None, SET_OPT] = None,
) -> None:
    """On-policy rounds: fly with the current belief, train, repeat (bi-level objective).

    Writes paths.models_dir/rounds_<variant>/; flies with generate.noise.
    """
    from impc.stages import train_rounds as stage

    cfg, noise, paths = stage.load_config(params, set_ or [])
    with _progress() as bar:
        task = bar.add_task("rounds", total=cfg.rounds.rounds)
        out = stage.run(cfg, noise, paths, _train_tick(bar, task, lambda d, _, e: f"round {d} {e}"))
    typer.echo(f"wrote {out}")


@app.command("train-real", cls=_config_keys(("TrainRealConfig", "train_real")))
@user_errors
def train_real(
    params: Annotated[Path, PARAMS_OPT] = Path("pipeline/params.yaml"),
    set_: Annotated[list[str] | None, SET_OPT] = None,
) -> None:
    """Fit gains and denoiser on the ingested real logs; writes paths.models_dir/effectiveness/."""
    from impc.stages import train_real as stage

    cfg, paths = stage.load_config(params, set_ or [])
    for name, rep in stage.run(cfg, paths).items():
        ini, fit = rep["heldout_initial"], rep["heldout_fitted"]
        typer.echo(f"{name}: held-out one-step errors, initial guess -> fitted: {ini} -> {fit}")


@app.command("train-ppo", cls=_config_keys(("PPOTrainConfig", "train_ppo")))
@user_errors
def train_ppo(
    params: Annotated[Path, PARAMS_OPT] = Path("pipeline/params.yaml"),
    set_: Annotated[list[str] | None, SET_OPT] = None,
) -> None:
    """Train the PPO baseline on the simulator; writes paths.models_dir/ppo/."""
    from impc.stages import train_ppo as stage

    cfg, paths = stage.load_config(params, set_ or [])
    res = stage.run(cfg, paths)
    typer.echo(
        f"wrote {res.out_dir}: {res.env_steps} env steps in {res.wall_s:.1f} s, reached its "
        f"final reward after {res.steps_to_final} steps ({res.wall_s_to_final:.1f} s)"
    )


@app.command("eval", cls=_config_keys(("EvalConfig", "eval")))
@user_errors
def evaluate(
    params: Annotated[Path, PARAMS_OPT] = Path("pipeline/params.yaml"),
    set_: Annotated[list[str] | None, SET_OPT] = None,
    plant: Annotated[str | None, typer.Option(hidden=True)] = None,
    compare: Annotated[bool, typer.Option("--compare", hidden=True)] = False,
) -> None:
    """Fly every variant through the paper's scenarios; write tables, figures and a report.

    Writes paths.reports_dir/ (metrics.json, table*.md/csv, *.png, report.md).
    """
    if plant is not None:
        raise moved("eval --plant", "eval-rotorpy")
    if compare:
        raise moved("eval --compare", "report-rotorpy")
    from impc.stages import eval as stage

    cfg, paths = stage.load_config(params, set_ or [])
    stage.plan_cells(cfg, paths.scenarios_dir)  # validates before anything is shown
    stage.check_models(cfg, paths)
    with _progress() as bar:
        stage.run(cfg, paths, _fly_tick(bar, bar.add_task("eval", total=None), "eval"))
    typer.echo(f"report: {paths.reports_dir / 'report.md'}")


@app.command("eval-rotorpy", cls=_config_keys(("EvalRotorPyConfig", "eval_rotorpy")))
@user_errors
def eval_rotorpy(
    params: Annotated[Path, PARAMS_OPT] = Path("pipeline/params.yaml"),
    set_: Annotated[list[str] | None, SET_OPT] = None,
) -> None:
    """Fly the variants in RotorPy; writes paths.rotorpy_dir/runs/ (RotorPy's flights)."""
    from impc.rotorpy import available

    if not available():
        raise ConfigError("eval-rotorpy needs RotorPy (pip install -e '.[dev]')")
    from impc.stages import eval_rotorpy as stage

    cfg, paths = stage.load_config(params, set_ or [])
    stage.plan_cells(cfg, paths.scenarios_dir)
    stage.check_models(cfg, paths)
    with _progress() as bar:
        stage.run(cfg, paths, _fly_tick(bar, bar.add_task("rotorpy", total=None), "eval rotorpy"))
    typer.echo(f"flights: {paths.rotorpy_runs_dir / 'flights.csv'}")


@app.command("eval-twin", cls=_config_keys(("EvalTwinConfig", "eval_twin")))
@user_errors
def eval_twin(
    twin: Annotated[Path, typer.Option(help="a twin folder of train --variant twin")],
    params: Annotated[Path, PARAMS_OPT] = Path("pipeline/params.yaml"),
    set_: Annotated[list[str] | None, SET_OPT] = None,
) -> None:
    """Fly IMU+MPC (nominal) and IMU+MPC⁺ (the twin) on a twin; writes paths.twin_dir/NAME/."""
    from impc.stages import eval_twin as stage

    cfg, paths, twin_file, nominal = stage.load_config(params, twin, set_ or [])
    with _progress() as bar:
        stage.run(cfg, paths, twin, twin_file, nominal, _fly_tick(bar, bar.add_task(""), "twin"))
    typer.echo(f"report: {paths.twin_dir / twin.resolve().name / 'report.md'}")


@app.command("report-rotorpy")
@user_errors
def report_rotorpy(params: Annotated[Path, PARAMS_OPT] = Path("pipeline/params.yaml")) -> None:
    """Tabulate RotorPy's flights beside ours (no flying); writes paths.rotorpy_dir/report/."""
    from impc.stages import report_rotorpy as stage

    paths = stage.load_config(params)
    stage.run(paths)
    typer.echo(f"report: {paths.rotorpy_report_dir / 'report.md'}")


@app.command()
@user_errors
def simulate(
    scenario: Annotated[
        Path | None,
        typer.Option(
            help="scenario YAML (e.g. pipeline/scenarios/step_20.yaml); default: 20° on"
            " all three axes, then hover"
        ),
    ] = None,
    seed: Annotated[int, typer.Option(help="flight seed (noise, IMU biases)")] = 0,
    controller: Annotated[str, typer.Option(help="pd or mpc")] = "pd",
    figure: Annotated[Path, typer.Option(help="PNG of attitude vs time")] = Path("simulate.png"),
    noise_free: Annotated[bool, typer.Option(help="switch all noise off")] = False,
    vehicle: Annotated[
        Path | None,
        typer.Option(help="vehicle file (e.g. pipeline/vehicles/iris.yaml); default: the Iris"),
    ] = None,
) -> None:
    """Fly one scenario closed loop; print settling time, RMSE, SSE; plot attitude vs time."""
    from rich.console import Console

    from impc.stages import simulate as stage

    try:
        kind = stage.ControllerKind(controller)
    except ValueError:
        raise ConfigError(f"--controller must be pd or mpc, got {controller!r}") from None
    res = stage.run(scenario, seed, kind, figure, noise_free, vehicle)
    Console().print(stage.summary_table(res, kind, seed))
    typer.echo(f"figure: {res.figure}")


@app.command()
@user_errors
def inspect(path: Annotated[Path, typer.Argument(help="flight folder, bag or ULog")]) -> None:
    """Print a table of a log's topics: types, counts, rates, duration, gaps."""
    from rich.console import Console

    from impc.ingest.inspect import inspect_log, render_summary

    Console().print(render_summary(inspect_log(path)))


if __name__ == "__main__":
    app()
