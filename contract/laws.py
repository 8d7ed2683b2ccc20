"""The controller laws (docs/controllers.md), one record each.

Everything outside a law's own C (controller.c.j2) and its reference law
(hil_runner/loop/reference.py) reads what it needs to know about the law from here:
the code the C's ``kind`` field holds, the gains the law reads, what ``gains: auto``
derives for it, how its outer loop scales alpha, and the kernels one step calls. A new
law is a row here, its C and its reference law.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Law:
    name: str  # the scenario's and the CLI's word; the C's <P>_CTRL_<NAME>
    code: int  # config.kind
    doc: str
    gains: tuple[str, ...]  # the config's gains this law reads; it ignores the others
    # gains: auto derives these from the model (scenario/tuning.py) and sets ``fixed``;
    # a law with none has no auto form
    auto: tuple[str, ...] = ()
    fixed: dict[str, float] = field(default_factory=dict)
    # alpha as a fraction of the velocity loop's bandwidth under gains: auto
    auto_alpha: float | None = None
    # the task error is fed back through J^T W (eq. 14) rather than through J_hat^-1
    # (eq. 5): alpha then acts at alpha lambda(J J^T W), and the auto gains scale by it
    transpose_feedback: bool = False
    adapts: bool = True  # updates a_d_hat and a_k_hat
    # kernels one step calls and how often (controller.c.j2), for the cycle estimate
    kernel_calls: dict[str, int] = field(default_factory=dict)


# alpha under gains: auto: RV's outer loop three times slower than the inner one; RVS's
# at lambda_max(J J^T W) ten times faster, so that its slowest task direction still
# converges within the run (the measurements are in docs/controllers.md)
LAWS = (
    Law("rv", 0, "reference velocity (adaptive Jacobian, eqs. 5, 6, 12)",
        gains=("alpha", "beta", "K", "Gamma_k", "Gamma_d"),
        auto=("K", "alpha", "Gamma_d", "Gamma_k"), fixed={"beta": 0.5},
        auto_alpha=1.0 / 3.0,
        kernel_calls={"jacobian": 1, "regressor_k": 1, "jacobian_dot_v": 1,
                      "regressor_d": 1}),
    Law("rvs", 1, "reference velocity with separation (J^T feedback, eqs. 14, 16)",
        gains=("alpha", "K", "Gamma_k", "Gamma_d", "W"),
        auto=("K", "alpha", "Gamma_d", "Gamma_k", "W"), auto_alpha=10.0,
        transpose_feedback=True,
        kernel_calls={"jacobian": 3, "jacobian_dot": 1, "regressor_k": 1,
                      "regressor_d": 1}),
    Law("baseline", 2, "task-space PD + gravity, no adaptation",
        gains=("K", "Kp", "Kd"), adapts=False),
)
LAW = {law.name: law for law in LAWS}
ADAPTIVE = tuple(law.name for law in LAWS if law.adapts)
AUTO = tuple(law.name for law in LAWS if law.auto)


def laws_reading(gain: str) -> tuple[str, ...]:
    """The laws whose config ``gain`` means something to."""
    return tuple(law.name for law in LAWS if gain in law.gains)
