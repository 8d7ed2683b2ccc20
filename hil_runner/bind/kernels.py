"""The package's double kernels (kernels.c, and the plant's forward dynamics of
plant_step.c) through ctypes, each on one state or on a batch of states in one call.

Every kernel the manifest lists is a ``Kernel``: its inputs in the manifest's order
without ``cs`` (c/batch.c computes cs = [cos q; sin q] from q, row by row, in C), each
either one vector of its length or an (N, length) array; a one-state input beside
batched ones is broadcast. Outputs are (rows,) or (rows, cols) for one state and
(N, rows) or (N, rows, cols) for a batch. The loop over the batch is C's.
"""

from __future__ import annotations

import ctypes
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from contract.manifest import LANES, LANES_FILE
from contract.native import disagreement

from ..package import Package, RunnerError
from .build import build_library
from .recycle import Recycler

BATCH_SOURCE = Path(__file__).resolve().parent / "c" / "batch.c"
_IO = 16  # BATCH_IO of c/batch.c
THREAD_ROWS = 4096  # rows per thread below which a batch stays in the calling thread
_P = ctypes.c_void_p
_F64 = np.dtype(np.float64)


class ShapeError(RunnerError, ValueError):
    """An argument of a kernel that is not a real array of the shape it takes."""


class _Call(ctypes.Structure):
    """batch_call of c/batch.c."""

    _fields_ = [("f", _P), ("n_in", ctypes.c_int32), ("n_out", ctypes.c_int32),
                ("cs_slot", ctypes.c_int32), ("q_slot", ctypes.c_int32), ("nq", ctypes.c_int32),
                ("inp", _P * _IO), ("in_stride", ctypes.c_int64 * _IO),
                ("out", _P * _IO), ("out_stride", ctypes.c_int64 * _IO),
                ("arg", _P), ("res", _P), ("iw", _P), ("w", _P), ("cs", _P),
                ("lanes", _P), ("in_size", ctypes.c_int32 * _IO),
                ("out_size", ctypes.c_int32 * _IO)]


@dataclass(frozen=True)
class Port:
    name: str
    rows: int
    cols: int

    @property
    def size(self) -> int:
        return self.rows * self.cols


def _ports(entries: list) -> list[Port]:
    out = []
    for e in entries:
        rows, cols = (list(e["shape"]) + [1])[:2]
        out.append(Port(e["name"], int(rows), int(cols)))
    return out


def _as_real(kernel: str, port: Port, value) -> np.ndarray:
    if type(value) is np.ndarray and value.dtype == np.float64 and value.ndim == 1 \
            and value.shape[0] == port.size:
        return value  # the common case of one state, without a conversion
    try:
        if np.iscomplexobj(value):
            raise TypeError  # float64 would drop the imaginary part with a warning
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ShapeError(f"{kernel}: {port.name} must be real numbers, not "
                         f"{type(value).__name__}") from None
    if a.ndim == 0 and port.size == 1:
        a = a.reshape(1)
    if a.ndim == 1 and a.shape[0] == port.size or a.ndim == 2 and a.shape[1] == port.size:
        return a
    raise ShapeError(f"{kernel}: {port.name} has shape {a.shape}; it takes ({port.size},) "
                     f"for one state or (N, {port.size}) for N states")


class Kernel:
    """One kernel of the package: ``kernel(*inputs)`` -> its output, or a tuple of its
    outputs when it has several. Not thread-safe: each Kernel keeps its own work arrays."""

    def __init__(self, run, fn, name: str, inputs: list[Port], outputs: list[Port],
                 work: dict[str, int], run_threads=None, recycler: Recycler | None = None,
                 lanes=None):
        names = [p.name for p in inputs]
        self._recycler = recycler or Recycler()
        if len(inputs) > _IO or len(outputs) > _IO:
            raise RunnerError(f"{name}: more than {_IO} inputs or outputs")
        self.name, self._run = name, run
        self.outputs = outputs
        cs = names.index("cs") if "cs" in names else -1
        self.inputs = [p for p in inputs if p.name != "cs"]
        self._slots = [i for i, p in enumerate(inputs) if p.name != "cs"]
        nq = inputs[names.index("q")].size if cs >= 0 else 0
        sizes = (max(1, work.get("arg", 0), len(inputs)), max(1, work.get("res", 0),
                                                               len(outputs)),
                 max(1, work.get("iw", 0)), max(1, work.get("w", 0)))
        self._sizes = (ctypes.c_int32 * 4)(*sizes)
        self._run_threads = run_threads
        self._keep = [(_P * sizes[0])(), (_P * sizes[1])(), (ctypes.c_int * sizes[2])(),
                      (ctypes.c_double * sizes[3])(), (ctypes.c_double * max(1, 2 * nq))()]
        self._one_in = [np.zeros(p.size) for p in self.inputs]
        self._one_out = [np.zeros(p.size) for p in outputs]
        c = self._c = _Call()
        c.f = ctypes.cast(fn, _P).value
        c.n_in, c.n_out, c.cs_slot = len(inputs), len(outputs), cs
        c.q_slot, c.nq = (names.index("q") if cs >= 0 else -1), nq
        c.arg, c.res, c.iw, c.w, c.cs = (ctypes.addressof(k) for k in self._keep)
        # the kernel four states at a time, for batches (kernels_lanes.c), or none
        c.lanes = ctypes.cast(lanes, _P).value if lanes is not None else None
        for i, p in enumerate(inputs):
            c.in_size[i] = p.size
        for o, p in enumerate(outputs):
            c.out_size[o] = p.size
        self._point(self._one_in, [0] * len(self.inputs), self._one_out, [0] * len(outputs))
        self._one_views = self._views(self._one_out, None)
        self._ref, self._one_row = ctypes.byref(c), ctypes.c_int64(1)

    def _point(self, ins, in_strides, outs, out_strides) -> None:
        c = self._c
        for slot, a, s in zip(self._slots, ins, in_strides, strict=True):
            c.inp[slot], c.in_stride[slot] = a.ctypes.data, s
        for o, (a, s) in enumerate(zip(outs, out_strides, strict=True)):
            c.out[o], c.out_stride[o] = a.ctypes.data, s

    def _shape(self, port: Port, batch: int | None) -> tuple[int, ...]:
        lead = () if batch is None else (batch,)
        return lead + ((port.rows,) if port.cols == 1 else (port.cols, port.rows))

    def __call__(self, *args, out=None):
        """``out``: arrays to write the results into (one, or a tuple for several
        outputs), each of the result's shape and laid out as a result is: an earlier
        result does. A batch's fresh results past malloc's mmap threshold (32 MiB)
        reuse the memory of earlier ones nothing refers to any more (recycle.py)."""
        if out is not None:
            return self._general(args, out)
        # one state of float64 vectors: straight into the kept buffers (the per-call cost
        # is what a controller loop or an optimiser pays)
        one = self._one_in
        if len(args) == len(one):
            for buf, a in zip(one, args):  # noqa: B905 (equal lengths checked)
                if type(a) is not np.ndarray or a.shape != buf.shape or a.dtype is not _F64:
                    break
                buf[:] = a
            else:
                if self._run(self._ref, self._one_row):
                    raise RunnerError(f"{self.name} refused the state")
                views = self._one_views
                return views[0].copy() if len(views) == 1 else tuple(v.copy() for v in views)
        return self._general(args)

    def _general(self, args: tuple, out=None):
        if len(args) != len(self.inputs):
            raise ShapeError(f"{self.name} takes {len(self.inputs)} inputs "
                             f"({', '.join(p.name for p in self.inputs)}), not {len(args)}")
        arrays = [_as_real(self.name, p, a) for p, a in zip(self.inputs, args, strict=True)]
        batches = {a.shape[0] for a in arrays if a.ndim == 2}
        if len(batches) > 1:
            raise ShapeError(f"{self.name}: the batched inputs have different numbers of "
                             f"states ({', '.join(str(b) for b in sorted(batches))})")
        if not batches:
            given = self._given(out, None, arrays)
            for buf, a in zip(self._one_in, arrays, strict=True):
                buf[:] = a
            self._go(1)
            if given is None:
                res = [v.copy() for v in self._one_views]
            else:
                for g, v in zip(given, self._one_views, strict=True):
                    g[...] = v
                res = given
            return res[0] if len(res) == 1 else tuple(res)
        n = batches.pop()
        ins = [np.ascontiguousarray(a) for a in arrays]
        given = self._given(out, n, ins)
        if given is None:
            outs = [self._recycler.empty(self._shape(p, n)) for p in self.outputs]
        else:  # the buffers under the results' (row-by-row) views
            outs = [g if p.cols == 1 else np.swapaxes(g, -1, -2)
                    for p, g in zip(self.outputs, given, strict=True)]
        self._point(ins, [a.shape[1] if a.ndim == 2 else 0 for a in ins], outs,
                    [p.size for p in self.outputs])
        try:
            self._go(n)
        finally:
            self._point(self._one_in, [0] * len(ins), self._one_out, [0] * len(outs))
        if given is not None:
            return given[0] if len(given) == 1 else tuple(given)
        res = self._views(outs, n)
        return res[0] if len(res) == 1 else tuple(res)

    def _given(self, out, batch: int | None, ins: list[np.ndarray]) -> list | None:
        """``out`` checked: one array per output, float64, writeable, of the result's
        shape and layout (what a batch writes into directly), apart from the inputs."""
        if out is None:
            return None
        given = list(out) if isinstance(out, tuple | list) else [out]
        if len(given) != len(self.outputs):
            raise ShapeError(f"{self.name}: out takes {len(self.outputs)} arrays "
                             f"({', '.join(p.name for p in self.outputs)}), not {len(given)}")
        for p, g in zip(self.outputs, given, strict=True):
            lead = () if batch is None else (batch,)
            shape = lead + ((p.rows,) if p.cols == 1 else (p.rows, p.cols))
            if type(g) is not np.ndarray or g.dtype != _F64 or g.shape != shape:
                got = (f"{g.dtype} of shape {g.shape}" if isinstance(g, np.ndarray)
                       else type(g).__name__)
                raise ShapeError(f"{self.name}: out {p.name} must be a float64 array of "
                                 f"shape {shape}, not {got}")
            if not g.flags.writeable:
                raise ShapeError(f"{self.name}: out {p.name} is read-only")
            if batch is not None and not (g if p.cols == 1 else np.swapaxes(g, -1, -2)
                                          ).flags.c_contiguous:
                alloc = (f"np.empty({shape})" if p.cols == 1 else
                         f"np.empty({(batch, p.cols, p.rows)}).transpose(0, 2, 1)")
                raise ShapeError(f"{self.name}: out {p.name} is not laid out as its results "
                                 f"are (CasADi's column-major matrices, row by row as "
                                 f"views): pass an earlier result, or {alloc}")
            if any(np.may_share_memory(g, a) for a in ins):
                raise ShapeError(f"{self.name}: out {p.name} overlaps an input: the kernel "
                                 "reads its inputs while it writes")
        if len(given) > 1 and any(np.may_share_memory(a, b) for i, a in enumerate(given)
                                  for b in given[i + 1:]):
            raise ShapeError(f"{self.name}: the out arrays overlap one another")
        return given

    def _go(self, rows: int) -> None:
        # big batches over the cores (the rows are independent: the same bits either way)
        threads = min(os.cpu_count() or 1, rows // THREAD_ROWS, 64)
        if threads > 1 and self._run_threads is not None:
            bad = self._run_threads(self._ref, ctypes.c_int64(rows), ctypes.c_int32(threads),
                                    self._sizes)
        else:
            bad = self._run(self._ref, ctypes.c_int64(rows))
        if bad:
            raise RunnerError(f"{self.name} refused state {bad - 1}")

    def _views(self, outs: list[np.ndarray], batch: int | None) -> list[np.ndarray]:
        # CasADi's outputs are column-major: a (cols, rows) block, transposed as a view
        shaped = []
        for p, o in zip(self.outputs, outs, strict=True):
            o = o.reshape(self._shape(p, batch))
            shaped.append(o if p.cols == 1 else np.swapaxes(o, -1, -2))
        return shaped


class Kernels:
    """Every double kernel of ``pkg`` by its short name (``mass``, ``fk_true``, ...,
    ``plant_forward_dynamics`` when the package has a plant step), from one library."""

    def __init__(self, pkg: Package, build_dir: Path | None = None):
        sources = ["kernels.c"] + [f for f in (LANES_FILE, "plant_step.c") if pkg.has(f)]
        self.pkg = pkg
        self.lib = ctypes.CDLL(str(build_library(pkg, sources, "kernels", build_dir,
                                                 extra_sources=[BATCH_SOURCE])))
        run = self.lib.batch_run
        run.restype = ctypes.c_int64  # no argtypes: the arguments are ctypes objects already
        self._run_threads = self.lib.batch_run_threads
        self._run_threads.restype = ctypes.c_int64
        self.entries = {k["name"].removeprefix(f"{pkg.name}_"): k
                        for k in pkg.manifest["kernels"]}
        fd = pkg.manifest["plant_step"]["parts"].get("forward_dynamics")
        if isinstance(fd, dict) and "inputs" in fd:
            n = pkg.n
            shapes = {"q": n, "cs": 2 * n, "q_dot": n, "tau": n, "payload_delta": 1,
                      "q_ddot": n}
            self.entries["plant_forward_dynamics"] = {
                "name": fd["name"], "work": fd.get("work", {}),
                "inputs": [{"name": s, "shape": [shapes[s], 1]} for s in fd["inputs"]],
                "outputs": [{"name": s, "shape": [shapes[s], 1]} for s in fd["outputs"]]}
        self._run = run
        self._made: dict[str, Kernel] = {}
        self._lanes = self._lane_kernels(pkg)
        self.recycler = Recycler()  # the big results' buffers, shared by the kernels

    def __contains__(self, name: str) -> bool:
        return name in self.entries

    def __getitem__(self, name: str) -> Kernel:
        k = self._made.get(name)
        if k is None:
            e = self.entries.get(name)
            if e is None:
                raise RunnerError(f"{self.pkg.path} has no kernel {name!r}; it has "
                                  f"{', '.join(sorted(self.entries))}")
            why = disagreement(self.lib, e)
            if why:
                raise RunnerError(f"{self.pkg.path}: manifest.json disagrees with its C "
                                  f"({why}): regenerate the package with codegen")
            k = self._made[name] = Kernel(self._run, getattr(self.lib, e["name"]), name,
                                          _ports(e["inputs"]), _ports(e["outputs"]),
                                          e.get("work", {}), self._run_threads,
                                          self.recycler, self._lanes.get(e["name"]))
        return k

    def _lane_kernels(self, pkg: Package) -> dict:
        """The package's kernels four states at a time by C name, when it has them and
        they are as wide as c/batch.c's blocks (none where the compiler had no GNU C
        vectors: the width function says 0)."""
        lanes = pkg.manifest["lanes"]
        if not pkg.has(LANES_FILE):  # a damaged package still runs its scalar kernels
            return {}
        width = getattr(self.lib, f"{pkg.name}_lanes_width", None)
        if width is None or width() != LANES or lanes.get("width") != LANES:
            return {}
        try:
            return {name: getattr(self.lib, f"{name}_lanes") for name in lanes["kernels"]}
        except AttributeError as exc:  # kernels_lanes.c edited, or of another package
            raise RunnerError(f"{pkg.path}/{LANES_FILE} lacks a kernel its manifest lists "
                              f"({exc}): regenerate the package with codegen") from None
