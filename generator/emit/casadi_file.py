"""functions.casadi: the package's CasADi functions of q, serialised for users who build
on CasADi (optimal control, acados) and for ``hil_runner.model``'s ``casadi()``.

The kernels take cs = [cos q; sin q] beside q, so that the C evaluates each
trigonometric function once. A user's problem has q alone: here every function that
takes cs is wrapped so that cs is computed from q inside the function's own graph
(its derivatives with respect to q then include cos and sin). The expression graphs are
CasADi's SX, so the functions keep their derivatives; the file is CasADi's own
serialisation and needs the CasADi version of the manifest to be read back.
"""

from __future__ import annotations

import casadi as ca


def of_q(f: ca.Function) -> ca.Function:
    """``f`` with its ``cs`` input replaced by [cos q; sin q] of its ``q`` input."""
    names = f.name_in()
    if "cs" not in names:
        return f
    ins = {nm: ca.SX.sym(nm, f.size1_in(i), f.size2_in(i)) for i, nm in enumerate(names)
           if nm != "cs"}
    q = ins["q"]
    args = [ca.vertcat(ca.cos(q), ca.sin(q)) if nm == "cs" else ins[nm] for nm in names]
    return ca.Function(f.name(), list(ins.values()), f.call(args), list(ins), f.name_out(),
                       {"cse": True})


def serialised(functions: list[ca.Function]) -> tuple[str, list[str]]:
    """The file's text and the names it holds, in order."""
    wrapped = [of_q(f) for f in functions]
    s = ca.StringSerializer()
    s.pack(wrapped)
    return s.encode(), [f.name() for f in wrapped]
