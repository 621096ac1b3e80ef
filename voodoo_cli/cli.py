"""The command line: wires the stages together, nothing more.

Every command reads its settings with :func:`voodoo_cli.config.load_config`; bad input reaches
the user as one line on stderr and a non-zero exit code (see :class:`_Commands`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer
from typer.core import TyperGroup

from voodoo_cli import __version__
from voodoo_cli.config import load_config
from voodoo_cli.errors import VoodooError


class _Commands(TyperGroup):
    """Turns a VoodooError of any command into one line on stderr and its exit code."""

    def invoke(self, ctx):  # noqa: D102 - click's hook
        try:
            return super().invoke(ctx)
        except VoodooError as error:
            typer.echo(f"voodoo: error: {error}", err=True)
            raise typer.Exit(error.exit_code) from None


app = typer.Typer(
    cls=_Commands,
    help="Track the 3D posture of a person through recorded robot sensor sessions (VooDoo).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

ConfigOption = typer.Option(None, "--config", "-c", help="YAML settings (see configs/default.yaml).")


def _version(value: bool) -> None:
    if value:
        typer.echo(f"voodoo {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    """Track the 3D posture of a person through recorded robot sensor sessions (VooDoo)."""


@app.command()
def info(
    session: Path = typer.Argument(..., help="An MCAP file or a rosbag2 folder."),
    config: Optional[Path] = ConfigOption,
) -> None:
    """Describe a session: topics, cameras, what the tracker would use, ground truth, metadata."""
    from voodoo_cli.recording.info import describe_session

    typer.echo(describe_session(session, load_config(config).recording))


def main() -> None:
    """Entry point of the ``voodoo`` console script."""
    app()
