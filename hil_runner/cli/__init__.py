"""``hil-run``: closed-loop validation of a generated package (SIL, PIL, HIL).

One module per command (``sil``, ``link``: pil and hil, ``compare``, ``tune``: tune and
export-config, ``sweep``); what they share, declared once, is in ``common``. Exit codes
(also in --help and the README): 0 done (a diverged run is a finding, still 0 unless
--fail-on-diverge); 1 the run could not be completed (link lost, firmware died, build
failed; what was simulated is written); 2 bad input (package, scenario, paths, ports);
3 diverged with --fail-on-diverge; 130 SIGINT; 143 SIGTERM (both write what was
simulated first).
"""

from __future__ import annotations

import click

from .common import EXIT_CODES
from .compare import compare
from .identify import calibrate, excite, identify
from .link import hil, pil
from .scenarios import scenario, scenarios
from .sil import sil
from .sweep import sweep
from .tune import export_config, tune


@click.group(context_settings={"help_option_names": ["-h", "--help"]}, epilog=EXIT_CODES)
@click.version_option(package_name="manipgen")
def main() -> None:
    """Close the loop between a generated controller and its plant.

    \b
    sil      controller compiled as a shared library (ctypes), plant in C or Python
    pil      host-built firmware on a pseudo-terminal, the real wire protocol
    hil      the board's firmware over a serial port, real-time pacing
    compare  side-by-side tables, figures and the paper's claims for several runs
    sweep    robustness: many SIL runs with gains, estimates, payload, noise varied
    tune     the gains a scenario resolves to on an arm (normalised forms, gains: auto)
    export-config  a scenario's controller config as C (firmware) or JSON (FMU)
    scenarios      the shipped scenarios; `scenario show NAME` prints one
    identify       the arm's base parameters from logged runs or a CSV (least squares)
    calibrate      its uncertain lengths from joint angles and measured tool positions
    excite         a scenario whose motion excites every base parameter (Fourier series)

    \b
    Examples:
      hil-run sil --robot generated/planar3 --scenario paper --controller rv
      hil-run scenario show scara4-circle > mine.yaml

    Reads only generated/<name>/ (manifest.json, C sources, plant.py), never the
    generator's internals. Every run writes runs/<name>/: log.npz, summary.json,
    tables.md and figures (fig4..fig7 *.png).
    """


for command in (sil, pil, hil, compare, export_config, tune, sweep, scenarios, scenario,
                identify, calibrate, excite):
    main.add_command(command)


if __name__ == "__main__":  # pragma: no cover
    main()
