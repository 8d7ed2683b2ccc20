"""Stage: a generated package's plant or controller as an FMI 2.0 co-simulation FMU
(``codegen fmu``), for Simulink, OpenModelica, Dymola and any FMI importer. Reads a
package folder (its manifest and C), as a user's build would; knows nothing of the
runner.
"""

from .build import PARTS, FmuError, build_fmu, fmu_contents

__all__ = ["PARTS", "FmuError", "build_fmu", "fmu_contents"]
