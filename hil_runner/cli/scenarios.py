"""``hil-run scenarios`` and ``hil-run scenario show NAME``: the shipped scenarios, to
list and to copy one as the start of your own."""

from __future__ import annotations

import click

from ..scenario.load import shipped_scenarios
from .common import guard


def _summary(text: str) -> str:
    for line in text.splitlines():
        if line.strip().startswith("#"):
            return line.strip().lstrip("# ").rstrip()
    return ""


def _robot(text: str) -> str:
    for line in text.splitlines():
        if line.startswith("robot:"):
            return line.split(":", 1)[1].split("#")[0].strip()
    return "-"


@click.command("scenarios")
@guard
def scenarios() -> None:
    """List the scenarios shipped with hil-run: name, the robot it is for, what it is.

    \b
    Examples:
      hil-run scenarios
      hil-run scenario show scara4-circle > mine.yaml
    """
    for name, path in sorted(shipped_scenarios().items()):
        text = path.read_text()
        click.echo(f"{name:16s} {_robot(text):10s} {_summary(text)}")
    click.echo("\ncopy one with: hil-run scenario show NAME > mine.yaml (format: "
               "docs/scenario.md)")


@click.group("scenario")
def scenario() -> None:
    """A shipped scenario: `hil-run scenario show NAME` prints it."""


@scenario.command("show")
@click.argument("name")
@guard
def show(name: str) -> None:
    """Print the shipped scenario NAME (see `hil-run scenarios`) to standard output.

    \b
    Example:
      hil-run scenario show scara4-circle > mine.yaml
    """
    from ..package import RunnerError

    shipped = shipped_scenarios()
    path = shipped.get(name.removesuffix(".yaml"))
    if path is None:
        raise RunnerError(f"no shipped scenario {name!r}; they are "
                          f"{', '.join(sorted(shipped))} (hil-run scenarios)")
    click.echo(path.read_text(), nl=False)
