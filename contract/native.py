"""Build a package's C once and call its CasADi-convention kernels through ctypes.

``build`` compiles sources into a shared library (or an executable) named by a digest
of the sources, flags and compiler, so an edited or regenerated package is rebuilt
and an unchanged one is not. Concurrent first builds (several runs started at once)
take a lock per artefact and write through a private temp name, so none sees a
half-written file.

Warnings are on; ``-Werror`` only where asked (``strict=True`` or MANIPGEN_WERROR=1,
which the test suite sets): a newer compiler's new warning must not stop a user's run.

``CasadiKernel`` calls one ``int f(const real** arg, real** res, int* iw, real* w, int
mem)`` with its buffers allocated once, shapes and work sizes from the manifest.
"""

from __future__ import annotations

import ctypes
import fcntl
import hashlib
import os
import shutil
import subprocess
from collections.abc import Sequence
from pathlib import Path

import numpy as np

STD = ["-std=c99", "-O2"]
WARNINGS = ["-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wfloat-conversion",
            "-Wdouble-promotion"]


class BuildError(Exception):
    """Compiling failed or no compiler; the message carries the compiler's own words."""


def compiler() -> str:
    cc = os.environ.get("CC", "cc")
    if shutil.which(cc) is None:
        raise BuildError(f"no C compiler ({cc}) on PATH: install gcc (Debian/Ubuntu: "
                         "apt install gcc) or set CC")
    return cc


def cflags(strict: bool | None = None) -> list[str]:
    """-std=c99 -O2 and the warnings the generated C is clean of (-Werror if strict)."""
    if strict is None:
        strict = os.environ.get("MANIPGEN_WERROR", "") == "1"
    return [*STD, *WARNINGS, *(["-Werror"] if strict else [])]


def build(sources: Sequence[Path], out_dir: Path, stem: str, *, flags: Sequence[str] = (),
          include: Sequence[Path] = (), executable: bool = False,
          strict: bool | None = None, depends: Sequence[Path] = ()) -> Path:
    """Compile ``sources`` into ``out_dir`` (cached); returns the library or program.
    ``depends``: files the sources include (headers), part of the cache's key."""
    cc = compiler()
    missing = [str(s) for s in sources if not Path(s).is_file()]
    if missing:
        raise BuildError(f"missing sources: {', '.join(missing)}")
    all_flags = [*cflags(strict), *flags]
    link = [] if executable else ["-fPIC", "-shared"]
    digest = hashlib.sha256()
    for s in [*sources, *depends]:
        digest.update(Path(s).read_bytes())
    digest.update(" ".join([cc, *all_flags, *link]).encode())
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BuildError(f"cannot create the build folder {out_dir}: {exc.strerror}") from None
    name = f"{stem}_{digest.hexdigest()[:16]}"
    target = out_dir / (name if executable else f"lib{name}.so")
    if intact(target):
        return target
    with open(out_dir / f".{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # one builder per artefact; the others wait
        if intact(target):
            return target
        tmp = target.with_name(f".{target.name}.{os.getpid()}.tmp")
        cmd = [cc, *all_flags, *link, *[a for d in include for a in ("-I", str(d))],
               "-o", str(tmp), *[str(s) for s in sources], "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            tmp.unlink(missing_ok=True)
            names = ", ".join(Path(s).name for s in sources)
            raise BuildError(f"compiling {names} failed ({' '.join(cmd[:1] + all_flags)}):\n"
                             f"{proc.stderr.strip()}")
        seal(tmp, target)
    return target


def _seal_path(target: Path) -> Path:
    return target.with_name(f".{target.name}.sha256")


def seal(built: Path, target: Path) -> None:
    """Move ``built`` to ``target`` with its sha256 beside it, so that a cached file
    damaged later (truncated, overwritten) is found and built again, never reused."""
    side = _seal_path(target)
    tmp = side.with_name(f"{side.name}.{os.getpid()}.tmp")
    tmp.write_text(hashlib.sha256(built.read_bytes()).hexdigest())
    os.replace(built, target)
    os.replace(tmp, side)


def intact(target: Path) -> bool:
    """``target`` exists and is what was built (its sha256 as sealed)."""
    try:
        return _seal_path(target).read_text().strip() == \
            hashlib.sha256(target.read_bytes()).hexdigest()
    except OSError:
        return False


class CasadiKernel:
    """One CasADi-convention function of a loaded library, buffers allocated once.

    ``inputs``: the length of each input; ``outputs``: (rows, cols) of each output,
    column-major as CasADi stores them; ``work``: {arg, res, iw, w} from the manifest.
    """

    def __init__(self, lib: ctypes.CDLL, name: str, inputs: Sequence[int],
                 outputs: Sequence[tuple[int, int]], work: dict, single: bool = False):
        self.name = name
        self.fn = getattr(lib, name)
        self.fn.restype = ctypes.c_int
        self.real = ctypes.c_float if single else ctypes.c_double
        self.dtype = np.float32 if single else np.float64
        real_p = ctypes.POINTER(self.real)
        self.shapes = [tuple(s) for s in outputs]
        self.ins = [np.zeros(k, self.dtype) for k in inputs]
        self.outs = [np.zeros(r * c, self.dtype) for r, c in self.shapes]
        self.arg = (real_p * max(1, work["arg"], len(self.ins)))(
            *[a.ctypes.data_as(real_p) for a in self.ins])
        self.res = (real_p * max(1, work["res"], len(self.outs)))(
            *[o.ctypes.data_as(real_p) for o in self.outs])
        self.iw = (ctypes.c_int * max(1, work["iw"]))()
        self.w = (self.real * max(1, work["w"]))()

    def __call__(self, *args) -> list[np.ndarray]:
        """Outputs as float64 arrays of their (rows, cols) shape (copies)."""
        for buf, a in zip(self.ins, args, strict=True):
            buf[:] = np.asarray(a, dtype=float).ravel(order="F")
        if self.fn(self.arg, self.res, self.iw, self.w, 0) != 0:
            raise RuntimeError(f"kernel {self.name} returned an error")
        return [o.reshape(shape, order="F").astype(np.float64)
                for o, shape in zip(self.outs, self.shapes, strict=True)]

    def call(self) -> None:
        """Evaluate on what the caller wrote into ``ins``; results are in ``outs`` (the
        fast path of a simulation loop: no argument conversion, no allocation)."""
        if self.fn(self.arg, self.res, self.iw, self.w, 0) != 0:
            raise RuntimeError(f"kernel {self.name} returned an error")


def disagreement(lib: ctypes.CDLL, entry: dict) -> str:
    """What one ``manifest["kernels"]``-style entry says that its compiled C does not
    (port counts, shapes, work sizes larger than the manifest's); '' where they agree, or
    where the C has no CasADi query functions (codegen's own stage loops). A manifest
    edited to disagree with its C made kernels write past their buffers."""
    name = entry["name"]
    if not hasattr(lib, f"{name}_n_in"):
        return ""
    c_int = ctypes.c_int  # casadi_int is int in codegen's C (emit/c.py)
    for side, ports in (("in", entry["inputs"]), ("out", entry["outputs"])):
        count = getattr(lib, f"{name}_n_{side}")
        count.restype = c_int
        if count() != len(ports):
            return f"{name} has {count()} {side}puts in its C, {len(ports)} in the manifest"
        sparsity = getattr(lib, f"{name}_sparsity_{side}")
        sparsity.restype, sparsity.argtypes = ctypes.POINTER(c_int), [c_int]
        for i, port in enumerate(ports):
            s = sparsity(i)
            shape, said = (s[0], s[1]), tuple(port["shape"])
            if (shape if side == "out" else shape[0] * shape[1]) != \
                    (said if side == "out" else said[0] * said[1]):
                return (f"{name}'s {side}put {i} ({port.get('name', '?')}) is {shape[0]}x"
                        f"{shape[1]} in its C, {said[0]}x{said[1]} in the manifest")
    sizes = [ctypes.c_int() for _ in range(4)]
    work = getattr(lib, f"{name}_work")
    work.argtypes = [ctypes.POINTER(c_int)] * 4
    work(*[ctypes.byref(x) for x in sizes])
    for key, size in zip(("arg", "res", "iw", "w"), sizes, strict=True):
        if size.value > int(entry.get("work", {}).get(key, 0)):
            return (f"{name} needs {size.value} {key} in its C, the manifest gives "
                    f"{entry.get('work', {}).get(key)}")
    return ""


def manifest_kernel(lib: ctypes.CDLL, entry: dict, single: bool = False) -> CasadiKernel:
    """A CasadiKernel from one ``manifest["kernels"]`` entry, checked against its C."""
    why = disagreement(lib, entry)
    if why:
        raise ValueError(f"the manifest disagrees with the C: {why}")
    return CasadiKernel(lib, entry["name"], [i["shape"][0] * i["shape"][1]
                                             for i in entry["inputs"]],
                        [tuple(o["shape"]) for o in entry["outputs"]], entry["work"], single)
