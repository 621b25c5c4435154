"""The ``capsulekit`` command line (typer)."""

from __future__ import annotations

import typer
from rich.console import Console
from rich.table import Table

import capsulekit as ck

app = typer.Typer(
    name="capsulekit",
    help="Mechanics of elastic microcapsules flowing through microfluidic channels.",
    no_args_is_help=True,
    add_completion=False,
)
console = Console()


def _version(value: bool) -> None:
    if value:
        console.print(f"capsulekit {ck.__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                 help="Print the version and exit."),
) -> None:
    """Mechanics of elastic microcapsules flowing through microfluidic channels."""


@app.command()
def laws() -> None:
    """List the registered membrane laws (built-ins and plugins) with their parameters."""
    table = Table(title="membrane laws")
    for column in ("name", "class", "parameters (defaults)", "aliases", "K_s/G_s"):
        table.add_column(column)
    for name in ck.available_laws():
        law = ck.get_law(name)
        params = ", ".join(f"{k}={v:g}" for k, v in law.parameters().items())
        aliases = ", ".join(f"{k}→{v}" for k, v in type(law).aliases.items())
        table.add_row(name, f"{type(law).__module__}.{type(law).__qualname__}", params, aliases,
                      f"{law.area_modulus / law.shear_modulus:.4g}")
    console.print(table)
