"""The ``impc-pipeline`` command line: parse, load the typed config, call a stage."""

from __future__ import annotations

import typer

import impc

app = typer.Typer(
    name="impc-pipeline",
    help="Imperative MPC for UAV attitude control: generate, ingest, train, eval.",
    no_args_is_help=True,
    add_completion=False,
)


@app.callback()
def _main() -> None:
    """Imperative MPC pipeline (He, Qiu, Geng, L4DC 2025), offline from flight logs."""


@app.command()
def version() -> None:
    """Print the package version."""
    typer.echo(impc.__version__)


if __name__ == "__main__":
    app()
