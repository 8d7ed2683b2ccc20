"""Stage: the scenario. A scenario file read strictly against a package (``load``:
every problem located, all at once), its tables (``reader``), what it becomes
(``model``: the trajectory — a circle, or a joint-space Fourier series
(``fourier``) — the initial state, one controller config per law, the
plant's options) and gains in normalised form turned into matrices from the model
(``gains``, ``tuning``). Reads only the package and the contract.
"""

from .definitions import Circle, ControllerConfig, PlantOptions, Scenario, ScenarioError
from .fourier import Fourier
from .load import load_scenario, resolve_scenario, shipped_scenarios

__all__ = ["Circle", "Fourier", "ControllerConfig", "PlantOptions", "Scenario", "ScenarioError",
           "load_scenario", "resolve_scenario", "shipped_scenarios"]
