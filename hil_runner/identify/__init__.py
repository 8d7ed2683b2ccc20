"""Stage: the arm's base parameters a_d from logged data (inverse-dynamics
identification, IDIM): samples of t, q, tau (and q_dot where measured) from run folders
or a user's CSV, filtered and differentiated without phase lag, stacked through the
package's inverse-dynamics regressor H(q, q_dot, q_ddot) = Y_d(q, q_dot, q_dot, q_ddot),
and solved by least squares (OLS, or WLS with each joint's noise). Writes
identified.yaml, which a scenario's ``estimates: {a_d: {file: ...}}`` reads.
"""

from .load import load_samples
from .samples import Samples
from .solve import Identified, identify

__all__ = ["Identified", "Samples", "identify", "load_samples"]
