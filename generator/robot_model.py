"""RobotModel: everything the symbolic engine derives for one spec, in one place.

The model is constant (derived once from the spec); numeric state lives elsewhere.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import sympy as sp

from .numeric.base_parameters import BaseParameterSet, find_base_parameters, work_units
from .numeric.regroup import SEARCH_EVALUATIONS, regrouped_inertias
from .progress import SILENT, Progress
from .spec import RobotSpec
from .symbolic.dynamics import Dynamics, derive_dynamics
from .symbolic.kinematics import Kinematics, derive_kinematics
from .symbolic.truth import Truth


@dataclass(frozen=True)
class RobotModel:
    spec: RobotSpec
    kin: Kinematics
    dyn: Dynamics
    base: BaseParameterSet

    # -- the notation of docs/controllers.md
    @property
    def q(self) -> sp.Matrix:
        return self.kin.q

    @property
    def q_dot(self) -> sp.Matrix:
        return self.kin.q_dot

    @property
    def q_dot_r(self) -> sp.Matrix:
        return self.dyn.q_dot_r

    @property
    def q_ddot_r(self) -> sp.Matrix:
        return self.dyn.q_ddot_r

    @property
    def a_k(self) -> sp.Matrix:
        return self.kin.a_k

    @property
    def truth(self) -> Truth:
        """The arm's true values (standard parameters, uncertain lengths), computed once
        when the dynamics were derived."""
        return self.dyn.truth

    @property
    def A_K(self) -> np.ndarray:
        """True values of the uncertain kinematic parameters."""
        return self.truth.A_K

    @property
    def A_D(self) -> np.ndarray:
        """True values of the base dynamic parameters."""
        return self.base.values

    @property
    def Y_d(self) -> sp.Matrix:
        return self.base.Y_d

    @property
    def standard_parameters(self) -> np.ndarray:
        """n x 10 true standard parameters [m, h, I_o] per link."""
        return self.truth.standard


MODEL_STEPS = 4  # named steps of build_model, for a progress bar
BASE_TICKS = 20  # and the ticks within the base parameters' sampling and selection
REGROUP_TICKS = 20  # and within the regrouping's search (the two longest steps)
MODEL_TICKS = MODEL_STEPS + BASE_TICKS + REGROUP_TICKS


def build_model(spec: RobotSpec, progress: Progress = SILENT, regroup: bool = True
                ) -> RobotModel:
    """Derive kinematics, dynamics and the base-parameter regressor of ``spec``.

    ``regroup``: give the plant's numeric recursion regrouped inertias (the same torques
    in fewer operations, what codegen emits); False keeps the spec's own."""
    with progress.step("kinematics"):
        kin = derive_kinematics(spec)
    progress.tick()
    with progress.step("dynamics: regressor, M, C, G"):
        dyn = derive_dynamics(spec, kin)
    progress.tick()
    with progress.step("base parameters"):
        share = progress.share(BASE_TICKS, work_units(spec))
        base = find_base_parameters(spec, kin, dyn, advance=share.advance)
        share.finish()
    progress.tick()
    with progress.step("regrouped inertias"):
        share = progress.share(REGROUP_TICKS, SEARCH_EVALUATIONS)
        if dyn.plant is not None and regroup:
            # the plant's numeric recursion in regrouped inertias: same tau, fewer ops
            inertias = regrouped_inertias(spec.n, dyn.truth, base, dyn.plant, kin.q,
                                          share.advance)
            dyn = replace(dyn, plant=replace(dyn.plant, inertias=inertias))
        share.finish()
    progress.tick()
    return RobotModel(spec=spec, kin=kin, dyn=dyn, base=base)
