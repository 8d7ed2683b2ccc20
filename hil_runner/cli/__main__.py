"""``python -m hil_runner.cli``: the same as ``hil-run``."""

from . import main

main()
