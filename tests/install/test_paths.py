"""Every module path and source-tree path the project names resolves: in code, C,
templates, docs, the Makefile and pyproject.toml. A file that moved leaves no docstring,
doc or ``python -m`` line pointing at where it was."""

from __future__ import annotations

import importlib
import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SKIP_DIRS = {".venv", ".git", "build", "runs", "generated", "__pycache__", ".pytest_cache"}
SUFFIXES = {".py", ".c", ".h", ".j2", ".md", ".yaml", ".toml"}
TOP = ("contract", "generator", "hil_runner")
FOLDERS = (*TOP, "templates", "bench", "tests", "docs", "robots", "scenarios")
# outputs that exist once a command has run, not in a fresh clone
OUTPUTS = ("bench/results",)
DOTTED = re.compile(rf"(?<![\w./-])((?:{'|'.join(TOP)})(?:\.[A-Za-z_]\w*)+)")
SLASHED = re.compile(rf"(?<![\w./-])((?:{'|'.join(FOLDERS)})/[\w./*-]*[\w*])")
RUN_MODULE = re.compile(r"python3? -m ((?:\w+\.)*\w+)")
FILE_ENDINGS = (".py", ".c", ".h", ".j2", ".md", ".yaml", ".json", ".txt", ".csv")


def _sources() -> list[Path]:
    out = []
    for p in ROOT.rglob("*"):
        rel = p.relative_to(ROOT)
        if not p.is_file() or SKIP_DIRS & set(rel.parts) or any(
                part.startswith(".venv") for part in rel.parts):  # .venv-latest too
            continue
        if p.suffix in SUFFIXES or p.name == "Makefile":
            out.append(p)
    return out


def _resolves(name: str) -> bool:
    """``name`` is a module, or a module's attribute (a class's, ...)."""
    parts = name.split(".")
    for k in range(len(parts), 0, -1):
        module = ".".join(parts[:k])
        try:
            found = importlib.util.find_spec(module) is not None
        except ModuleNotFoundError:
            found = False
        if not found:
            continue
        obj = importlib.import_module(module)
        for attr in parts[k:]:
            if not hasattr(obj, attr):
                return False
            obj = getattr(obj, attr)
        return True
    return False


def _named() -> tuple[list[tuple[str, str]], list[tuple[str, str]], list[tuple[str, str]]]:
    dotted, slashed, run = [], [], []
    for path in _sources():
        text = path.read_text(errors="replace")
        rel = str(path.relative_to(ROOT))
        for m in DOTTED.finditer(text):
            if not m.group(1).endswith(FILE_ENDINGS):
                dotted.append((rel, m.group(1)))
        for m in SLASHED.finditer(text):
            name = m.group(1).rstrip("/.")
            if not name.startswith(OUTPUTS):
                slashed.append((rel, name))
        run += [(rel, m.group(1)) for m in RUN_MODULE.finditer(text)
                if m.group(1).split(".")[0] in TOP]
    return dotted, slashed, run


DOTTED_NAMES, SLASHED_NAMES, RUN_NAMES = _named()


def test_the_scan_sees_the_tree():
    # a scan that found nothing would pass every test below
    assert len(DOTTED_NAMES) > 100 and len(SLASHED_NAMES) > 100 and len(RUN_NAMES) >= 3


def test_every_dotted_path_resolves():
    bad = sorted({(f, n) for f, n in DOTTED_NAMES if not _resolves(n)})
    assert not bad, "\n".join(f"{f}: {n}" for f, n in bad)


def test_every_tree_path_exists():
    bad = sorted({(f, n) for f, n in SLASHED_NAMES
                  if not (list(ROOT.glob(n)) if "*" in n else (ROOT / n).exists())})
    assert not bad, "\n".join(f"{f}: {n}" for f, n in bad)


@pytest.mark.parametrize("module", sorted({n for _, n in RUN_NAMES}))
def test_every_python_m_line_runs_a_main(module):
    spec = importlib.util.find_spec(module)
    assert spec is not None and spec.origin, module
    origin = Path(spec.origin)
    if origin.name == "__init__.py":  # a package runs its __main__.py
        assert (origin.parent / "__main__.py").is_file(), f"python -m {module} does nothing"
    else:
        assert re.search(r'^if __name__ == "__main__":', origin.read_text(), re.MULTILINE), \
            f"python -m {module} does nothing"
