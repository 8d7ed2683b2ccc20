"""Stage: the package's compiled C, one ctypes binding per artefact. ``Controller``
(controller.c), ``PlantStep`` (plant_step.c over one period, with the plant's
integration rule), ``Kernels`` (kernels.c and the plant's forward dynamics, one state
or a batch per call), all built by ``build_library``. The runner's loops and
``hil_runner.model`` use these and no other binding. Reads only the package.
"""

from .build import build_library
from .controller import Controller
from .kernels import Kernel, Kernels, ShapeError
from .plant import PLANT_SOURCE, PlantStep, plant_cflags

__all__ = ["PLANT_SOURCE", "Controller", "Kernel", "Kernels", "PlantStep", "ShapeError",
           "build_library", "plant_cflags"]
