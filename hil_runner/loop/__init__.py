"""Stage: the closed loop. A controller stepped every Ts against the plant, in Python
(``pyloop``: any controller, the SIL's compiled one or the firmware behind a link) or in
C (``cloop``: no Python per period, the same numbers bit for bit) over the package's
bindings (the ``bind`` stage); what a run records (``record``) and an independent
numpy controller to check the C against (``reference``). Reads the scenario stage;
knows nothing of links or reports.
"""

from .record import Interrupted, Log

__all__ = ["Interrupted", "Log"]
