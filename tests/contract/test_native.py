"""contract.native: one build, cached by sources and flags, safe under concurrent first
builds; compiler messages are passed on; -Werror only when asked."""

from __future__ import annotations

import ctypes
import hashlib
import multiprocessing as mp
import os

import numpy as np
import pytest

from contract.native import BuildError, CasadiKernel, build, cflags

SOURCE = """
#include <math.h>
int twice(const double** arg, double** res, int* iw, double* w, int mem) {
  (void)iw; (void)w; (void)mem;
  res[0][0] = 2.0 * arg[0][0]; res[0][1] = 2.0 * arg[0][1];
  res[1][0] = arg[1][0] + 1.0;
  return 0;
}
"""


def _src(tmp_path, text=SOURCE, name="k.c"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_cache_is_keyed_on_sources_and_flags(tmp_path):
    src = _src(tmp_path)
    a = build([src], tmp_path / "b", "k")
    assert build([src], tmp_path / "b", "k") == a  # cached
    assert build([src], tmp_path / "b", "k", flags=["-O0"]) != a  # other flags
    src.write_text(SOURCE + "\n/* edited */\n")
    assert build([src], tmp_path / "b", "k") != a  # other sources


def test_calls_a_casadi_convention_kernel(tmp_path):
    lib = ctypes.CDLL(str(build([_src(tmp_path)], tmp_path / "b", "k")))
    k = CasadiKernel(lib, "twice", [2, 1], [(2, 1), (1, 1)], {"arg": 2, "res": 2, "iw": 0,
                                                              "w": 0})
    out = k([1.5, -2.0], [3.0])
    np.testing.assert_array_equal(out[0], [[3.0], [-4.0]])
    np.testing.assert_array_equal(out[1], [[4.0]])


def _build_one(args):
    src, out = args
    return str(build([src], out, "race"))


def test_concurrent_first_builds_all_succeed(tmp_path):
    """Three runs started at once with an empty build folder used to race on *.so.tmp."""
    src, out = _src(tmp_path), tmp_path / "empty-build"
    with mp.get_context("spawn").Pool(3) as pool:
        paths = pool.map(_build_one, [(src, out)] * 6)
    assert len(set(paths)) == 1
    assert [p.name for p in out.iterdir() if p.suffix == ".so"] == [paths[0].split("/")[-1]]
    assert not list(out.glob("*.tmp"))


def test_compiler_message_is_passed_on(tmp_path):
    bad = _src(tmp_path, "int f(void) { return undefined_name; }\n", "bad.c")
    with pytest.raises(BuildError, match="undefined_name"):
        build([bad], tmp_path / "b", "bad")


def test_werror_only_when_strict(tmp_path, monkeypatch):
    warns = _src(tmp_path, "int f(int x) { int unused; return x; }\n", "w.c")
    monkeypatch.delenv("MANIPGEN_WERROR", raising=False)
    assert "-Werror" not in cflags()
    build([warns], tmp_path / "b", "w")  # a warning does not stop a user's run
    with pytest.raises(BuildError, match="unused"):
        build([warns], tmp_path / "b", "w", strict=True)
    monkeypatch.setenv("MANIPGEN_WERROR", "1")
    assert "-Werror" in cflags()


def test_no_compiler_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", "no-such-compiler-here")
    with pytest.raises(BuildError, match="no C compiler"):
        build([_src(tmp_path)], tmp_path / "b", "k")


@pytest.mark.parametrize("damage", ["truncate", "garbage", "seal"])
def test_a_damaged_cached_build_is_built_again_not_reused(tmp_path, damage):
    """A cached library truncated or overwritten (or its seal lost) was reused forever;
    its sha256 beside it finds it and the build is made again, and it works."""
    src = _src(tmp_path)
    path = build([src], tmp_path / "b", "k")
    good = path.read_bytes()
    seal_file = path.with_name(f".{path.name}.sha256")
    assert seal_file.read_text() == hashlib.sha256(good).hexdigest()
    if damage == "truncate":
        path.write_bytes(good[:100])
    elif damage == "garbage":
        path.write_bytes(os.urandom(len(good)))
    else:
        seal_file.unlink()
    again = build([src], tmp_path / "b", "k")
    assert again == path and again.read_bytes() == good
    lib = ctypes.CDLL(str(again))
    k = CasadiKernel(lib, "twice", [2, 1], [(2, 1), (1, 1)], {"arg": 2, "res": 2, "iw": 0,
                                                              "w": 0})
    np.testing.assert_array_equal(k([1.5, -2.0], [3.0])[0], [[3.0], [-4.0]])
