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


# a period after these ends no sentence (citations, initials are one capital letter)
_ABBREVIATIONS = ("Proc", "pp", "al", "e.g", "i.e", "vs", "Fig", "Eq", "no", "vol")


def _leading_comment(text: str) -> str:
    """The file's first comment block (YAML # lines, or an XML <!-- -->) as one line."""
    lines, inside = [], False
    for line in text.splitlines():
        s = line.strip()
        if inside or s.startswith("<!--"):
            inside = "-->" not in s
            lines.append(s.removeprefix("<!--").split("-->")[0].strip())
            if not inside:
                break
        elif s.startswith("#"):
            lines.append(s.lstrip("#").strip())
        elif lines or (s and not s.startswith("<?xml")):
            break
    return " ".join(x for x in lines if x)


def summary(path: Path) -> str:
    """What the example is: the first sentence of its leading comment, whole."""
    text = _leading_comment(path.read_text())
    at = 0
    while True:
        end = text.find(". ", at)
        if end < 0:
            return text
        word = text[:end].rsplit(" ", 1)[-1].lstrip("(")
        if not (len(word) == 1 and word.isupper()) and word not in _ABBREVIATIONS:
            return text[:end + 1]
        at = end + 2


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
def examples() -> None:
    """List the example arms shipped with codegen.

    \b
    Example:
      codegen examples
      codegen example puma560 > myarm.yaml
    """
    import shutil
    import textwrap

    width = max(60, min(100, shutil.get_terminal_size((100, 24)).columns))
    for name, path in sorted(shipped_examples().items()):
        lines = textwrap.wrap(summary(path), width - 21) or [""]
        click.echo(f"{name:14s} {path.suffix[1:]:5s} {lines[0]}")
        for more in lines[1:]:
            click.echo(f"{'':21s}{more}")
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
