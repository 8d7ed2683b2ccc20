"""The folder layout is the data flow: these boundaries are checked, not just drawn."""

from __future__ import annotations

import ast
import subprocess
import sys

import pytest
from conftest import ROOT


def _imports(package: str) -> dict[str, set[str]]:
    out = {}
    for path in (ROOT / package).rglob("*.py"):
        names = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module)
        out[str(path.relative_to(ROOT))] = names
    return out


@pytest.mark.parametrize("package,forbidden", [("generator", "hil_runner"),
                                               ("hil_runner", "generator"),
                                               ("contract", "generator"),
                                               ("contract", "hil_runner")])
def test_no_side_imports_the_other(package, forbidden):
    bad = {f: sorted(n for n in names if n.split(".")[0] == forbidden)
           for f, names in _imports(package).items()}
    assert not {f: n for f, n in bad.items() if n}, bad


def test_the_symbolic_stage_is_sympy_only():
    code = ("import sys, generator.spec, generator.symbolic.frames, "
            "generator.symbolic.kinematics, generator.symbolic.dynamics, "
            "generator.symbolic.newton_euler; "
            "print(sorted(m for m in ('casadi', 'jinja2', 'hil_runner') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, check=True)
    assert out.stdout.strip() == "[]", out.stdout
