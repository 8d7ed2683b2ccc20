"""Stage 1, the spec: a robot description file -> a validated :class:`RobotSpec`.

Nothing past this stage ever sees an invalid spec.
"""

from contract.located import Angle, parse_angle

from .robot import (
    CONVENTIONS,
    JOINT_TYPES,
    Limits,
    Link,
    Payload,
    RobotSpec,
    SpecError,
    kinematic_parameter_values,
    load_spec,
    parse_spec,
)

__all__ = ["CONVENTIONS", "JOINT_TYPES", "Angle", "Limits", "Link", "Payload", "RobotSpec",
           "SpecError", "kinematic_parameter_values", "load_spec", "parse_angle", "parse_spec"]
