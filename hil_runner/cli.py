"""``hil-run``: closed-loop validation of a generated package (SIL, PIL, HIL)."""

from __future__ import annotations

import click


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="manipgen")
def main() -> None:
    """Close the loop between a generated controller and its plant.

    Reads only generated/<name>/ (manifest.json, kernels, plant.py), never the
    generator's internals.
    """
