"""The product installed as a user gets it: a wheel in a fresh venv, outside the repo.

From an empty folder: codegen on a spec, codegen verify on the result and a short
hil-run sil on the shipped paper scenario, by name. Templates and scenarios must come
from the wheel's package data, not from a source tree (this caught TemplateNotFound).
"""

from __future__ import annotations

import os
import shutil
import site
import subprocess
import sys
import venv
from pathlib import Path

import pytest
from conftest import ROOT


def _run(cmd, cwd, env, timeout=600):
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout)
    assert proc.returncode == 0, f"{cmd} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    base = tmp_path_factory.mktemp("install")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    dist = base / "dist"
    # the wheel from a copy of the tracked tree, so nothing of a local build leaks in
    src = base / "src"
    files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True,
                           check=True).stdout.decode().split("\0")
    for rel in filter(None, files):
        if (ROOT / rel).is_file():
            (src / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / rel, src / rel)
    _run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(dist),
          str(src)], base, env)
    wheels = list(dist.glob("manipgen-*.whl"))
    assert len(wheels) == 1, wheels
    env_dir = base / "venv"
    venv.create(env_dir, with_pip=True)
    py = env_dir / "bin" / "python"
    # the wheel alone; its dependencies (pinned by constraints.txt, resolved from the same
    # pyproject by `make venv`) come from this run's environment through a .pth path
    # line, which adds their folder but runs none of its .pth files, so the source
    # tree's editable finder stays out. What is under test is the wheel's package data
    # and entry points, not pip installing numpy and CasADi once more (~40-60 s here).
    _run([str(py), "-m", "pip", "install", "--quiet", "--no-deps", str(wheels[0])], base, env)
    purelib = _run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                   base, env).stdout.strip()
    (Path(purelib) / "_manipgen_test_dependencies.pth").write_text(
        "\n".join(site.getsitepackages()) + "\n")
    empty = base / "user"
    empty.mkdir()
    return env_dir / "bin", empty, env


def test_wheel_carries_templates_and_scenarios(installed):
    bin_, cwd, env = installed
    out = _run([str(bin_ / "python"), "-c",
                "from importlib import resources as r; import generator, hil_runner;"
                "print(sorted(p.name for p in r.files('generator.templates').iterdir()));"
                "print(sorted(p.name for p in r.files('hil_runner.scenarios').iterdir()));"
                "print(generator.__file__)"], cwd, env).stdout
    assert "plant.py.j2" in out and "firmware" in out and "paper.yaml" in out
    assert str(ROOT) not in out  # the installed copy, not the source tree


def test_codegen_verify_and_sil_from_an_empty_folder(installed):
    bin_, cwd, env = installed
    shutil.copy(ROOT / "robots" / "planar3.yaml", cwd / "planar3.yaml")
    assert "version" in _run([str(bin_ / "codegen"), "--version"], cwd, env).stdout
    _run([str(bin_ / "codegen"), "planar3.yaml", "--out", "pkg"], cwd, env)
    assert (cwd / "pkg" / "manifest.json").is_file()
    for rel in ("kernels.c", "controller_float.c", "plant.py", "firmware/firmware.c"):
        assert (cwd / "pkg" / rel).read_bytes() == (ROOT / "generated" / "planar3" /
                                                    rel).read_bytes(), rel
    verify = _run([str(bin_ / "codegen"), "verify", "pkg", "--spec", "planar3.yaml",
                   "--samples", "4"], cwd, env)
    assert "all" in verify.stderr and "within bounds" in verify.stderr
    sil = _run([str(bin_ / "hil-run"), "sil", "--robot", "pkg", "--scenario", "paper",
                "--duration", "0.5", "-q", "--out", "runs/first"], cwd, env)
    assert "RV paper (sil, double)" in sil.stdout, sil.stdout
    assert (cwd / "runs" / "first" / "summary.json").is_file()


def test_a_first_hour_from_the_shipped_examples(installed):
    """What a new user does with nothing but the wheel: list and copy an example spec
    and a scenario, make the package where the scenario looks for it, run SIL without
    naming --robot, a small sweep, and the model API; each file comes from the wheel."""
    bin_, cwd, env = installed
    work = cwd / "hour"
    work.mkdir()
    listed = _run([str(bin_ / "codegen"), "examples"], work, env).stdout
    assert "scara4" in listed and "example_arm" in listed
    spec = _run([str(bin_ / "codegen"), "example", "scara4"], work, env).stdout
    assert spec == (ROOT / "robots" / "scara4.yaml").read_text()
    (work / "myarm.yaml").write_text(spec)
    scenarios = _run([str(bin_ / "hil-run"), "scenarios"], work, env).stdout
    assert "scara4-circle" in scenarios and "scara4" in scenarios
    text = _run([str(bin_ / "hil-run"), "scenario", "show", "scara4-circle"], work, env).stdout
    (work / "mine.yaml").write_text(text.replace("duration: 6.0", "duration: 1.0"))
    # no package yet: the runner says what to run
    proc = subprocess.run([str(bin_ / "hil-run"), "sil", "--scenario", "mine.yaml", "-q"],
                          cwd=work, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "codegen example scara4" in proc.stderr, proc.stderr
    _run([str(bin_ / "codegen"), "myarm.yaml", "--out", "generated/scara4"], work, env)
    sil = _run([str(bin_ / "hil-run"), "sil", "--scenario", "mine.yaml", "-q",
                "--figures", "none"], work, env)
    assert "scara4-circle (sil, double)" in sil.stdout, sil.stdout
    assert (work / "runs" / "scara4-circle-rv-sil" / "summary.json").is_file()
    _run([str(bin_ / "hil-run"), "sweep", "--scenario", "mine.yaml", "--vary",
          "a_d_scale=0.7:1.3", "--samples", "2", "--controller", "rv", "--workers", "1",
          "-q"],
         work, env)
    assert (work / "runs" / "sweep-scara4-circle" / "runs.csv").is_file()
    api = _run([str(bin_ / "python"), "-c",
                "from hil_runner.model import load_model; import numpy as np;"
                "m = load_model('generated/scara4'); print(m.mass(np.zeros((3, 4))).shape)"],
               work, env).stdout
    assert "(3, 4, 4)" in api


def test_the_package_list_is_every_python_package_of_the_tree():
    """pyproject.toml lists the packages by hand (setuptools' packages.find cannot also
    map templates/, robots/ and scenarios/ into generator and hil_runner): the list is
    exactly the tree's folders with an __init__.py, and the three mapped ones."""
    tomllib = pytest.importorskip("tomllib")  # Python 3.11 on

    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    mapped = config["package-dir"]
    found = {".".join(p.parent.relative_to(ROOT).parts)
             for top in ("contract", "generator", "hil_runner")
             for p in (ROOT / top).rglob("__init__.py")}
    assert set(config["packages"]) == found | set(mapped)
    assert all((ROOT / d / "__init__.py").is_file() for d in mapped.values())
