"""The folder layout is the data flow: these boundaries are checked, not just drawn.

- neither side imports the other, and the contract imports neither;
- no import circle inside a package (module A imports B and B, directly or through
  others, imports A), counting the imports inside functions too;
- the runner's stages import only downwards: package, task_error and children < bind <
  scenario < loop < link < report < runs < sweep < api and model < cli; the generator's
  stages likewise: spec < symbolic < numeric (and the model it completes) < emit <
  verify < fmu < cli.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ROOT

RUNNER_STAGES = (("package", "task_error", "children"), ("bind",), ("scenario",), ("loop",),
                 ("link",), ("report",), ("runs",), ("sweep", "identify"), ("api", "model"),
                 ("cli",))
# the model (generator/robot_model.py) is the numeric stage's product: its base
# parameters are found numerically, and the numeric stage's kernel list reads it
GENERATOR_STAGES = (("floats", "spatial", "progress", "spec"), ("symbolic",),
                    ("numeric", "robot_model"), ("emit",), ("verify",), ("fmu",),
                    ("cli", "examples"))


def _module(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def _imports(package: str) -> dict[str, set[str]]:
    """Every module of ``package`` and the absolute names it imports (relative imports
    resolved, imports inside functions included)."""
    out = {}
    for path in (ROOT / package).rglob("*.py"):
        mod = _module(path)
        here = mod.split(".") if path.name == "__init__.py" else mod.split(".")[:-1]
        names = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                base = here[:len(here) - node.level + 1] if node.level else []
                target = ".".join([*base, *([node.module] if node.module else [])])
                names.add(target)
                # ``from . import x`` imports the module x
                names |= {f"{target}.{a.name}" for a in node.names}
        out[mod] = names
    return out


def _internal(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """The graph restricted to the package's own modules."""
    return {m: {n for n in names if n in graph and n != m} for m, names in graph.items()}


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle of ``graph`` (a list of modules), or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                return stack[stack.index(n):] + [n]
            if n not in state:
                found = visit(n)
                if found:
                    return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state:
            found = visit(m)
            if found:
                return found
    return None


def _parents_are_not_edges(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """A module importing its own package's __init__ (``from . import x``) is not a
    circle: Python runs the package first."""
    return {m: {n for n in names if not m.startswith(n + ".")} for m, names in graph.items()}


@pytest.mark.parametrize("package,forbidden", [("generator", "hil_runner"),
                                               ("hil_runner", "generator"),
                                               ("contract", "generator"),
                                               ("contract", "hil_runner")])
def test_no_side_imports_the_other(package, forbidden):
    bad = {f: sorted(n for n in names if n.split(".")[0] == forbidden)
           for f, names in _imports(package).items()}
    assert not {f: n for f, n in bad.items() if n}, bad


@pytest.mark.parametrize("package", ["contract", "generator", "hil_runner"])
def test_no_import_circle_inside_a_package(package):
    graph = _parents_are_not_edges(_internal(_imports(package)))
    assert _cycle(graph) is None, _cycle(graph)


def test_the_circle_finder_finds_a_circle():
    """The check above can fail: a made-up circle of three modules is found."""
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": set()}) is None


def _stage(module: str, package: str, stages: tuple) -> int | None:
    parts = module.split(".")
    if len(parts) < 2:
        return None
    return next((i for i, names in enumerate(stages) if parts[1] in names), None)


@pytest.mark.parametrize("package,stages", [("hil_runner", RUNNER_STAGES),
                                            ("generator", GENERATOR_STAGES)])
def test_the_stages_import_only_downwards(package, stages):
    graph = _internal(_imports(package))
    up = []
    for m, names in graph.items():
        here = _stage(m, package, stages)
        for n in names:
            there = _stage(n, package, stages)
            if here is not None and there is not None and there > here:
                up.append(f"{m} -> {n}")
    assert not up, up
    # every module belongs to a stage (a new one must be placed in the order above)
    unplaced = [m for m in graph if m != package and _stage(m, package, stages) is None]
    assert not unplaced, unplaced


def test_the_symbolic_stage_needs_no_casadi_templates_or_runner():
    code = ("import sys, generator.spec, generator.symbolic.frames, "
            "generator.symbolic.kinematics, generator.symbolic.dynamics, "
            "generator.symbolic.newton_euler, generator.symbolic.truth; "
            "print(sorted(m for m in ('casadi', 'jinja2', 'hil_runner') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, check=True)
    assert out.stdout.strip() == "[]", out.stdout
