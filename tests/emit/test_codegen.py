"""Generated packages: equivalence of every kernel, float bound, portability, CLI.

Truths compared: SymPy numeric (lambdify of the model) == CasADi Function ==
compiled C (double, ctypes) to 1e-12 relative == plant.py; compiled C (float)
within FLOAT_BOUND of the output scale.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
import sympy as sp
from click.testing import CliRunner
from conftest import (
    ROOT,
    SHIPPED,
    STAND_INS,
    WARN,
    call,
    cross_compile,
    kernel_list_of,
    kernels_of,
    model_of,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from generator.cli import main
from generator.emit.package_files import PackageError, render_package, write_package
from generator.symbolic.engine import as_sympy
from generator.verify.check import FLOAT_BOUND, output_scales, sample_inputs
from generator.verify.compiled import CompiledKernels


# FLOAT_BOUND (1e-5 of the output scale) is derived in generator/verify/check.py's docstring.
@pytest.fixture(scope="module", params=SHIPPED)
def compiled(request, tmp_path_factory):
    name = request.param
    build = tmp_path_factory.mktemp(f"build-{name}")
    pkg = ROOT / "generated" / name
    return (name, CompiledKernels(pkg, "double", build), CompiledKernels(pkg, "float", build))


@settings(max_examples=15, deadline=None, suppress_health_check=list(HealthCheck))
@given(seed=st.integers(0, 2**31), singular=st.booleans())
def test_every_kernel_compiled_equals_casadi(compiled, seed, singular):
    name, cdbl, cflt = compiled
    rng = np.random.default_rng(seed)
    for k in kernel_list_of(name):
        scales = _scales(name, k.name)
        # singular: near-singular poses, q at 0 and pi (J loses rank on planar arms)
        args = sample_inputs(k, rng, singular=singular)
        ref = call(kernels_of(name)[k.name], *args)
        got = cdbl(k.name, *args)
        gotf = cflt(k.name, *args)
        for r, g, f, scale in zip(ref, got, gotf, scales, strict=True):
            assert np.max(np.abs(g - r), initial=0) <= 1e-12 * max(1.0, scale), k.name
            assert np.max(np.abs(f - r), initial=0) <= FLOAT_BOUND * scale, k.name


@functools.cache
def _scales(name: str, kernel_name: str) -> list[float]:
    k = next(k for k in kernel_list_of(name) if k.name == kernel_name)
    return output_scales(kernels_of(name)[kernel_name], k)


@pytest.mark.parametrize("name", SHIPPED)
def test_sympy_numeric_equals_casadi(name):
    rng = np.random.default_rng(5)
    for k in kernel_list_of(name):
        if k.name in ("coriolis", "inverse_dynamics", "energy") and name == "puma560":
            continue  # lambdify of these trees costs minutes; the C path covers them
        syms = [s for _, mat in k.inputs for s in mat]
        args = sample_inputs(k, rng)
        flat = np.concatenate([a for a in args]) if args else np.zeros(0)
        for (oname, expr), ref in zip(k.outputs, call(kernels_of(name)[k.name], *args),
                                      strict=True):
            f = sp.lambdify(syms, as_sympy(expr), modules="numpy", cse=True)
            val = np.array(f(*flat), dtype=float).reshape(ref.shape)
            np.testing.assert_allclose(val, ref, rtol=0,
                                       atol=1e-12 * max(1.0, np.abs(ref).max()), err_msg=oname)


@pytest.mark.parametrize("name", SHIPPED)
def test_plant_py_equals_kernels(name):
    spec_path = ROOT / "generated" / name / "plant.py"
    ns: dict = {}
    exec(compile(spec_path.read_text(), str(spec_path), "exec"), ns)  # noqa: S102
    k = kernels_of(name)
    m = model_of(name)
    rng = np.random.default_rng(9)
    assert ns["A_D_NAMES"] == list(m.base.names)
    n = m.spec.n
    batch = rng.uniform(-3, 3, (4, 5, n))  # leading batch axis of 5
    q, qd, v, w = batch
    for i in range(5):
        close = lambda a, b: np.testing.assert_allclose(  # noqa: E731
            a, b, rtol=0, atol=1e-12 * max(1.0, np.abs(b).max()))
        close(ns["mass_matrix"](q)[i], call(k["mass"], q[i])[0])
        close(ns["coriolis"](q, qd)[i], call(k["coriolis"], q[i], qd[i])[0])
        close(ns["gravity"](q)[i], call(k["gravity"], q[i])[0].ravel())
        close(ns["friction"](qd)[i], call(k["friction"], qd[i])[0].ravel())
        close(ns["fk"](q)[i], call(k["fk_true"], q[i])[0].ravel())
        close(ns["jacobian"](q)[i], call(k["jacobian"], q[i], m.A_K)[0])
        close(ns["regressor_d"](q, qd, v, w)[i],
              call(k["regressor_d"], q[i], qd[i], v[i], w[i])[0])
        close(ns["regressor_k"](q, v)[i], call(k["regressor_k"], q[i], v[i])[0])
        tau = rng.uniform(-1, 1, n)
        M = call(k["mass"], q[i])[0]
        rhs = tau - call(k["inverse_dynamics"], q[i], qd[i], qd[i], np.zeros(n))[0].ravel()
        close(ns["forward_dynamics"](q[i], qd[i], tau), np.linalg.solve(M, rhs))
    np.testing.assert_allclose(ns["A_D"], m.A_D)
    np.testing.assert_allclose(ns["A_K"], m.A_K)


@pytest.mark.parametrize("stem", ["kernels_float", "controller_float", "firmware/firmware",
                                  "firmware/protocol"])
@pytest.mark.parametrize("target", sorted(STAND_INS))
@pytest.mark.parametrize("name", SHIPPED)
def test_float_build_cross_compiles_for_16_bit_int_targets(name, target, stem):
    cross_compile(target, ROOT / "generated" / name / f"{stem}.c")


@pytest.mark.parametrize("name", SHIPPED)
@pytest.mark.parametrize("precision", ["double", "float"])
def test_host_build_is_warning_free(name, precision):
    stem = "kernels" if precision == "double" else "kernels_float"
    src = ROOT / "generated" / name / f"{stem}.c"
    out = subprocess.run(["gcc", *WARN, str(src)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[:2000]


@pytest.mark.parametrize("stem", ["kernels", "kernels_float", "controller", "controller_float",
                                  "plant_step"])
def test_every_robot_links_into_one_image(stem, tmp_path):
    """A user's image may hold several arms: no global symbol (CasADi's helpers, its
    version functions, the controllers' API) may be defined by two robots' files."""
    sources = [str(ROOT / "generated" / name / f"{stem}.c") for name in SHIPPED]
    extra = []
    if stem.startswith("controller"):  # the controller calls its own robot's kernels
        kern = "kernels" if stem == "controller" else "kernels_float"
        extra = [str(ROOT / "generated" / name / f"{kern}.c") for name in SHIPPED]
    objects = []
    for i, src in enumerate(sources + extra):
        obj = tmp_path / f"{i}.o"
        out = subprocess.run(["gcc", *WARN[:-2], "-fPIC", "-I", os.path.dirname(src), "-o",
                              str(obj), src], capture_output=True, text=True)
        assert out.returncode == 0, out.stderr[:2000]
        objects.append(str(obj))
    out = subprocess.run(["gcc", "-shared", "-o", str(tmp_path / "all.so"), *objects, "-lm"],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[:2000]


@pytest.mark.parametrize("stem", ["kernels_float", "controller_float"])
@pytest.mark.parametrize("name", SHIPPED)
def test_float_build_has_no_double_arithmetic(name, stem):
    text = (ROOT / "generated" / name / f"{stem}.c").read_text()
    text += (ROOT / "generated" / name / f"{stem}.h").read_text()
    code = [ln for ln in text.splitlines() if not ln.lstrip().startswith(("/*", "*"))]
    import re

    assert not any("double" in ln for ln in code)
    assert not any(re.search(r"(?<![\w.])\d+\.\d*(?:e[+-]?\d+)?(?![\w.f])", ln) for ln in code)
    assert not any(re.search(r"\b(sin|cos|sqrt|atan2|fabs)\(", ln) for ln in code)


@pytest.mark.pinned
def test_shipped_packages_are_fresh():
    """generated/ on main is never stale: what codegen makes now is what is committed."""
    for name in SHIPPED:
        result = CliRunner().invoke(main, [str(ROOT / "robots" / f"{name}.yaml"), "--check",
                                           "--out", str(ROOT / "generated" / name)])
        assert result.exit_code == 0, result.output


def test_check_catches_a_hand_edit(tmp_path):
    out = tmp_path / "planar3"
    shutil.copytree(ROOT / "generated" / "planar3", out)
    (out / "kernels.c").write_text((out / "kernels.c").read_text() + "/* edited */\n")
    result = CliRunner().invoke(main, [str(ROOT / "robots/planar3.yaml"), "--check", "--out",
                                       str(out)])
    assert result.exit_code == 1
    assert str(out / "kernels.c") in result.output
    assert "plant.py" not in result.output


def test_existing_package_survives_a_failed_run(tmp_path):
    out = tmp_path / "planar3"
    shutil.copytree(ROOT / "generated" / "planar3", out)
    before = {str(p.relative_to(out)): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    bad = tmp_path / "bad.yaml"
    bad.write_text((ROOT / "robots/planar3.yaml").read_text().replace("mass: 0.15", "mass: -1"))
    assert CliRunner().invoke(main, [str(bad), "--out", str(out)]).exit_code == 2
    # a failure in the middle of writing: a file path that collides with a directory
    with pytest.raises(PackageError, match="cannot write"):
        write_package({"a": b"1", "a/b": b"2", "manifest.json": b"{}"}, out)
    assert {str(p.relative_to(out)): p.read_bytes() for p in out.rglob("*")
            if p.is_file()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.yaml", "planar3"]


def test_refuses_to_overwrite_a_folder_it_did_not_make(tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("precious")
    result = CliRunner().invoke(main, [str(ROOT / "robots/planar3.yaml"), "--out", str(mine)])
    assert result.exit_code == 2
    assert "refusing to overwrite" in result.output
    assert (mine / "notes.txt").read_text() == "precious"
    with pytest.raises(PackageError):
        write_package({"x": b""}, mine)


def test_byte_identical_under_different_hash_seeds(tmp_path):
    script = ("import hashlib,sys; from generator.spec import load_spec; "
              "from generator.robot_model import build_model; "
              "from generator.emit.package_files import render_package; "
              "f=render_package(build_model(load_spec('robots/scara4.yaml'))); "
              "print(hashlib.sha256(b''.join(k.encode()+v for k,v in "
              "sorted(f.items()))).hexdigest())")
    digests = set()
    for seed in ("0", "12345"):
        env = dict(os.environ, PYTHONHASHSEED=seed)
        out = subprocess.run([sys.executable, "-c", script], cwd=ROOT, env=env,
                             capture_output=True, text=True, check=True)
        digests.add(out.stdout.strip())
    assert len(digests) == 1


@pytest.mark.pinned
def test_manifest_describes_kernels_and_parameters():
    man = json.loads((ROOT / "generated/planar3/manifest.json").read_text())
    spec_bytes = (ROOT / "robots/planar3.yaml").read_bytes()
    assert man["spec_sha256"] == hashlib.sha256(spec_bytes).hexdigest()
    names = {k["name"] for k in man["kernels"]}
    assert {"planar3_fk", "planar3_jacobian", "planar3_mass", "planar3_regressor_d"} <= names
    assert [p["name"] for p in man["a_d"]] == [f"p{i}" for i in range(1, 10)]
    reg = next(k for k in man["kernels"] if k["name"] == "planar3_regressor_d")
    assert reg["outputs"][0]["shape"] == [3, 9]
    assert reg["ops"]["mul"] > 0 and reg["work"]["w"] > 0
    assert render_package(model_of("planar3"))["manifest.json"] == \
        (ROOT / "generated/planar3/manifest.json").read_bytes()


@pytest.mark.pinned
def test_verbose_names_each_step_with_its_time():
    result = CliRunner().invoke(main, [str(ROOT / "robots" / "planar3.yaml"), "--check", "-v",
                                       "--out", str(ROOT / "generated" / "planar3")])
    assert result.exit_code == 0, result.output
    for step in ("kinematics", "dynamics: regressor, M, C, G",
                 "base parameters", "regrouped inertias", "kernels to CasADi",
                 "plant.py (numpy printer)"):
        line = next((ln for ln in result.output.splitlines() if ln.endswith(step)), None)
        assert line is not None, (step, result.output)
        assert float(line.split()[0]) >= 0.0  # "  0.12 s  <step>"


def test_select_pass_keeps_the_semantics_of_cs_selects(tmp_path):
    """select_pass compares a select's condition with zero: the same value in C for
    0, -0, 1, 0.5, inf and NaN (gcc, both forms side by side), and a float build with
    a select then passes -Wfloat-conversion."""
    from generator.emit.c import select_pass

    body = "  w[2]=(w[0]?w[1]:0);\n  w[3]=(!w[0]);\n  a3=(a2?a1:0);\n  a4=(!a2);\n"
    out = select_pass(body)
    assert out == ("  w[2]=(w[0]!=0?w[1]:0);\n  w[3]=(w[0]==0);\n  a3=(a2!=0?a1:0);\n"
                   "  a4=(a2==0);\n")
    assert select_pass("x = arg[0]? arg[0][1] : 0;") == "x = arg[0]? arg[0][1] : 0;"
    src = tmp_path / "sel.c"
    src.write_text("#include <math.h>\n#include <stdio.h>\nint main(void) {\n"
                   "  float v[] = {0.0f, -0.0f, 1.0f, 0.5f, INFINITY, NAN}; int i, bad = 0;\n"
                   "  for (i = 0; i < 6; ++i) { float w[4]; w[0] = v[i]; w[1] = 2.0f;\n"
                   "    float p = (w[0]?w[1]:0), q = (w[0]!=0?w[1]:0);\n"
                   "    float r = (!w[0]), s = (w[0]==0);\n"
                   "    bad += (p != q) + (r != s); }\n  printf(\"%d\\n\", bad);\n"
                   "  return bad; }\n")
    exe = tmp_path / "sel"
    subprocess.run(["gcc", "-std=c99", str(src), "-o", str(exe)], check=True)
    assert subprocess.run([str(exe)], capture_output=True, text=True).stdout.strip() == "0"


def test_the_progress_bar_moves_within_the_long_steps():
    """build_model ticks MODEL_TICKS in all: BASE_TICKS while the base parameters are
    sampled and selected, REGROUP_TICKS while the regrouping searches (the two longest
    steps), each spread over its step rather than all at its end."""
    from generator.progress import Progress
    from generator.robot_model import BASE_TICKS, MODEL_TICKS, REGROUP_TICKS, build_model
    from generator.spec import load_spec

    events: list = []
    progress = Progress(on_step=lambda name, _s: events.append(("step", name)),
                        on_tick=lambda n: events.append(("tick", n)))
    build_model(load_spec(ROOT / "robots" / "scara4.yaml"), progress)
    assert sum(n for kind, n in events if kind == "tick") == MODEL_TICKS
    steps = {events[i][1]: i for i, (kind, _) in enumerate(events) if kind == "step"}
    # each step's ticks lie between the previous step's own tick and its end
    for step, before, units in (("base parameters", "dynamics: regressor, M, C, G",
                                 BASE_TICKS),
                                ("regrouped inertias", "base parameters", REGROUP_TICKS)):
        start, end = steps[before], steps[step]
        assert events[start + 1] == ("tick", 1)
        inside = [n for kind, n in events[start + 2:end] if kind == "tick"]
        assert sum(inside) == units, step
        assert len(inside) > 1, f"{step}: every tick came at once"


def test_the_template_list_names_every_template_and_the_files_they_make():
    """emit/package_files.TEMPLATES: every template of the package is listed once, with
    the module that renders it; every file it says it makes is in a shipped package,
    and every file of a package is either listed or one of CasADi's or data."""
    from generator.emit import package_files as pf

    planar3 = ROOT / "generated" / "planar3"
    listed = {t for t, _, _ in pf.TEMPLATES}
    on_disk = {str(p.relative_to(ROOT / "templates")) for p in (ROOT / "templates").rglob("*.j2")
               if p.parent.name != "fmu"}
    assert listed == on_disk and len(listed) == len(pf.TEMPLATES)
    assert all((ROOT / "generator" / "emit" / f"{m}.py").is_file() for _, _, m in pf.TEMPLATES)
    made = {f for _, files, _ in pf.TEMPLATES for f in files}
    package = {str(p.relative_to(planar3)) for p in planar3.rglob("*")
               if p.is_file() and "__pycache__" not in p.parts}
    casadi_or_data = {"kernels.c", "kernels.h", "kernels_float.c", "kernels_float.h",
                      "kernels_lanes.c", "functions.casadi", "manifest.json", "spec.yaml"}
    assert made <= package and package == made | casadi_or_data


def test_regenerating_keeps_what_the_user_added_and_refuses_over_an_edit(tmp_path):
    """Regenerating deleted the build/ folder a user's make made inside the package and
    overwrote an edited linker script silently. The manifest records the sha256 of every
    file codegen wrote: what the user added is carried into the new package, and a file
    of codegen's the user edited is refused, naming it, with the package untouched."""
    from generator.emit.package_files import user_files

    pkg = tmp_path / "planar3"
    res = CliRunner().invoke(main, [str(ROOT / "robots" / "planar3.yaml"), "--out", str(pkg)])
    assert res.exit_code == 0, res.output
    manifest = json.loads((pkg / "manifest.json").read_text())
    assert set(manifest["files"]) == {str(p.relative_to(pkg)) for p in pkg.rglob("*")
                                      if p.is_file() and p.name != "manifest.json"}
    (pkg / "build" / "obj").mkdir(parents=True)
    (pkg / "build" / "obj" / "firmware.o").write_bytes(b"\x7fELF object")
    (pkg / "firmware" / "my_notes.txt").write_text("the board's wiring")
    res = CliRunner().invoke(main, [str(ROOT / "robots" / "planar3.yaml"), "--out", str(pkg)])
    assert res.exit_code == 0, res.output
    assert (pkg / "build" / "obj" / "firmware.o").read_bytes() == b"\x7fELF object"
    assert (pkg / "firmware" / "my_notes.txt").read_text() == "the board's wiring"
    script = pkg / "firmware" / "cortex_m4.ld"
    script.write_text(script.read_text().replace("128K", "192K"))
    edited = script.read_text()
    before = {str(p): p.read_bytes() for p in pkg.rglob("*") if p.is_file()}
    res = CliRunner().invoke(main, [str(ROOT / "robots" / "planar3.yaml"), "--out", str(pkg)])
    assert res.exit_code == 2 and "you edited firmware/cortex_m4.ld" in res.output, res.output
    assert {str(p): p.read_bytes() for p in pkg.rglob("*") if p.is_file()} == before
    assert script.read_text() == edited
    assert user_files(pkg, {})[1] == ["firmware/cortex_m4.ld"]
