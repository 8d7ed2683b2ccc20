"""The example arms shipped with codegen (the source tree's robots/, installed as the
package data ``generator.robots``): ``codegen examples`` lists them, ``codegen example
NAME`` prints one to start a spec of your own from."""

from __future__ import annotations

import sys
from importlib import resources
from pathlib import Path

import click


def shipped_examples() -> dict[str, Path]:
    """{name: file} of every shipped spec (.yaml) and URDF (.urdf)."""
    folder = resources.files("generator.robots")
    return {p.name.rsplit(".", 1)[0]: Path(str(p)) for p in folder.iterdir()
            if p.name.endswith((".yaml", ".urdf"))}


def summary(path: Path) -> str:
    """The file's first comment line: what the example is."""
    for line in path.read_text().splitlines():
        text = line.strip()
        if text.startswith("#"):
            return text.lstrip("# ").rstrip()
        if text.startswith("<!--"):
            return text.removeprefix("<!--").removesuffix("-->").strip()
    return ""


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
def examples() -> None:
    """List the example arms shipped with codegen.

    \b
    Example:
      codegen examples
      codegen example puma560 > myarm.yaml
    """
    for name, path in sorted(shipped_examples().items()):
        click.echo(f"{name:14s} {path.suffix[1:]:5s} {summary(path)}")
    click.echo("\ncopy one with: codegen example NAME > myarm.yaml (a URDF: > myarm.urdf)")


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.argument("name")
def example(name: str) -> None:
    """Print the example arm NAME (see `codegen examples`) to standard output.

    \b
    Examples:
      codegen example puma560 > myarm.yaml
      codegen example example_arm > arm.urdf
    """
    shipped = shipped_examples()
    path = shipped.get(name.removesuffix(".yaml").removesuffix(".urdf"))
    if path is None:
        click.echo(f"codegen example: no example {name!r}; the examples are "
                   f"{', '.join(sorted(shipped))} (codegen examples)", err=True)
        sys.exit(2)
    click.echo(path.read_text(), nl=False)
