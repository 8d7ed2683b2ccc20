"""The words ``hil-run identify --method`` and ``hil-run excite --criterion`` take, each
with what it means (docs/identify.md): solve.py and excite.py implement them, the CLI
offers them. A new method or criterion is a row here and its branch there."""

from __future__ import annotations

METHODS = {
    "ols": "ordinary least squares",
    "wls": "each joint weighted by its own noise (estimated from the residuals, iterated)",
    "pc-wls": "WLS over physically consistent link parameters (a semidefinite program, "
              "cvxpy)",
    "iv": "instrumental variables from a noise-free reference motion (a run's scenario, or "
          "a CSV's q_ref1..q_refn), for noisy q",
}
CRITERIA = {
    "cond": "the condition number of the stacked, column-scaled regressor (Swevers)",
    "logdet": "minus log det of its information matrix (D-optimal)",
}


# the default low-pass cutoff: BAND_FACTOR times the motion's bandwidth (the frequency
# under which BAND_POWER of q's power lies), at most CUTOFF_SHARE of the sampling rate
BAND_POWER, BAND_FACTOR, CUTOFF_SHARE = 0.999, 10.0, 0.1
CUTOFF_RULE = (f"{BAND_FACTOR:g} times the motion's bandwidth, where {100 * BAND_POWER:g} % "
               f"of q's power lies, at most {CUTOFF_SHARE:g} of the sampling rate")


def described(table: dict[str, str]) -> str:
    """``word: meaning; ...`` for --help."""
    return "; ".join(f"{word}: {doc}" for word, doc in table.items()) + "."
