"""``codegen verify DIR``: prove a generated package equal to its symbolic model.

For every kernel, on random states (large velocities, and near-singular poses with
joints at multiples of pi), compare: the CasADi Function built from the spec now,
the package's compiled C as double (1e-12 of max(1, output scale)) and as float
(FLOAT_BOUND of the output scale), the symbolic model's own numeric evaluation
(SymEngine's Lambdify of the SymPy/SymEngine expressions, every kernel), and plant.py
for the functions it has.
Prints a table of worst errors; exit 0 all within bounds, 1 a mismatch, 2 bad input.

Float bound: each kernel is a sum of products of O(1) trig values and parameters;
float rounding (eps = 6e-8) through 10^2-10^3 operations of CSE'd code stays below
1e-5 of the output's scale, where the scale is the largest |entry| over 32 random
states (a value that cancels to ~0 at one pose still carries its terms' rounding).
"""

from __future__ import annotations

import importlib.util
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import click
import numpy as np
import symengine as se
import sympy as sp

from contract.manifest import PLANT_FUNCTIONS, ManifestError, read_manifest

from ..symbolic.engine import LazyMatrix, ToEngine

FLOAT_BOUND = 1e-5
RELATIVE_FLOOR = 1e-9  # of a kernel's largest output: the scale of an output of rounding
VERIFY_CFLAGS = ("-O0",)
DOUBLE_BOUND = 1e-12


def sample_inputs(kernel, rng: np.random.Generator, singular: bool = False,
                  scale_q: float = np.pi, scale_v: float = 20.0) -> list[np.ndarray]:
    """Random inputs by argument name: joint angles, positive lengths, fast velocities;
    ``singular`` rounds q to multiples of pi (planar arms lose rank there)."""
    vals = []
    for name, syms in kernel.inputs:
        n = syms.shape[0]
        if name == "q":
            q = rng.uniform(-scale_q, scale_q, n)
            if singular:
                q = np.round(q / np.pi) * np.pi + rng.uniform(-1e-9, 1e-9, n)
            vals.append(q)
        elif name == "cs":  # follows q: [cos q; sin q]
            vals.append(np.concatenate([np.cos(vals[0]), np.sin(vals[0])]))
        elif name == "a_k":
            vals.append(np.abs(rng.uniform(0.05, 0.5, n)))
        elif name == "a_d":
            vals.append(rng.uniform(0, 1, n))
        elif name in ("x", "x_d"):  # task coordinates: positions, and rotation vectors
            vals.append(rng.uniform(-2, 2, n))
        else:
            vals.append(rng.uniform(-scale_v, scale_v, n))
    return vals


def with_cs(fn, args) -> list:
    """Insert cs = [cos q; sin q] after q when the kernel takes it and it was left out."""
    names = [fn.name_in(i) for i in range(fn.n_in())]
    if "cs" in names and len(args) == len(names) - 1:
        q = np.asarray(args[names.index("q")], float).ravel()
        args = list(args)
        args.insert(names.index("cs"), np.concatenate([np.cos(q), np.sin(q)]))
    return list(args)


def evaluate(fn, *args) -> list[np.ndarray]:
    args = with_cs(fn, args)
    out = fn(*[np.asarray(a, float).reshape(-1, 1) for a in args])
    out = out if isinstance(out, tuple) else (out,)
    return [np.array(o) for o in out]


def output_scales(fn, kernel, samples: int = 32) -> list[float]:
    """Each output's largest magnitude over random samples: the float check is relative
    to it (an arm whose values are all tiny is measured at its own scale, so float
    results that underflow to 0 fail), floored at RELATIVE_FLOOR of the kernel's largest
    output (an output that is zero but for rounding is not divided by its rounding)."""
    rng = np.random.default_rng(0)
    outs = [evaluate(fn, *sample_inputs(kernel, rng)) for _ in range(samples)]
    scales = [max(float(np.max(np.abs(o[i]), initial=0.0)) for o in outs)
              for i in range(len(kernel.outputs))]
    floor = max(RELATIVE_FLOOR * max(scales, default=0.0), np.finfo(float).tiny)
    return [max(s, floor) for s in scales]


@dataclass
class Row:
    kernel: str
    double: float | None  # worst |C double - CasADi| / max(1, scale); None: not a kernel
    float_: float | None  # worst |C float - CasADi| / scale
    sympy: float | None
    plant: float | None
    ok: bool


# plant.py function -> (kernel, output index); task_error: pose tasks only, every output
PLANT = {**{name: (kernel, idx) for name, kernel, idx, _ in PLANT_FUNCTIONS},
         "task_error": ("task_error", None)}


def _plant_module(path: Path):
    spec = importlib.util.spec_from_file_location("_verify_plant", path)
    module = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(module)
    return module


def _symbolic_truth(kernel) -> list:
    """The kernel's symbolic outputs (the model's, not CasADi's) as functions of the
    flat inputs, evaluated by SymEngine's Lambdify with its own CSE: a third evaluator
    beside CasADi and the compiled C. SymPy's lambdify took minutes on a 6-DOF arm's
    Coriolis tree, so those kernels used to go unchecked here."""
    args = [se.Symbol(s.name) for _, m in kernel.inputs for s in m]
    into = ToEngine()
    out = []
    for _, m in kernel.outputs:
        lazy = isinstance(m, LazyMatrix)
        mat = m.engine_matrix() if lazy else into.matrix(m)
        if mat.rows * mat.cols == 0:
            out.append(lambda *_a, shape=(mat.rows, mat.cols): np.zeros(shape))
            continue
        # CSE only for the recursions' shared trees, which need it to evaluate at all:
        # SymEngine's CSE mis-evaluates the pose error's derivative (off by up to 800 on
        # the task_error kernel, where SymPy, CasADi and SymEngine without CSE agree)
        fn = se.Lambdify(args, mat, cse=lazy)
        out.append(lambda *flat, fn=fn: fn(np.array(flat, dtype=float)))
    return out


def verify_package(package: Path, spec_path: Path, samples: int = 64, seed: int = 0,
                   progress=None) -> list[Row]:
    from ..numeric.kernels import casadi_functions, kernel_list
    from ..robot_model import build_model
    from ..spec import load_spec
    from .compiled import CompiledKernels

    manifest = read_manifest(package)
    spec = load_spec(spec_path)
    if spec.sha256 != manifest["spec_sha256"]:
        # never advise regenerating over the package: it may be someone's own arm
        raise ValueError(
            f"{spec_path} is not the spec {package} was made from (sha256 "
            f"{spec.sha256[:12]} against the package's {manifest['spec_sha256'][:12]}): "
            f"verify the package against its own copy (`codegen verify {package}` reads "
            f"{package}/{manifest['spec_copy']}), or generate a new package "
            f"from {spec_path} into another folder (`codegen {spec_path} --out NEW_FOLDER`)")
    plant = _plant_module(package / "plant.py")
    by_kernel = {}
    for pname, (kname, idx) in PLANT.items():
        by_kernel.setdefault(kname, []).append((pname, idx))
    rows = []
    with tempfile.TemporaryDirectory() as build, ThreadPoolExecutor(2) as pool:
        # the compilers run on the other core while this one derives the model; at -O0,
        # which compiles the PUMA's kernels 3x faster than -O2 and gives the same numbers
        # (-std=c99: no contraction, no reassociation, IEEE arithmetic at every level)
        cdbl_job = pool.submit(CompiledKernels, package, "double", build, VERIFY_CFLAGS)
        cflt_job = pool.submit(CompiledKernels, package, "float", build, VERIFY_CFLAGS) \
            if (package / "kernels_float.c").is_file() else None
        # the plant's own inertias, not codegen's regrouped ones: the same torques by
        # another set of numbers, so a regrouping error shows as a C-vs-model difference
        model = build_model(spec, regroup=False)
        klist = kernel_list(model)
        fns = casadi_functions(model, klist)
        cdbl = cdbl_job.result()
        cflt = cflt_job.result() if cflt_job else None
        rng = np.random.default_rng(seed)
        for k in klist:
            fn = fns[k.name]
            scales = output_scales(fn, k)
            lam = _symbolic_truth(k)
            worst_d = worst_f = 0.0
            worst_s = 0.0 if lam else None
            worst_p = 0.0 if k.name in by_kernel else None
            for i in range(samples):
                args = sample_inputs(k, rng, singular=i % 4 == 3)
                ref = evaluate(fn, *args)
                got = cdbl(k.name, *args)
                gotf = cflt(k.name, *args) if cflt else ref
                for r, g, f, scale in zip(ref, got, gotf, scales, strict=True):
                    worst_d = max(worst_d, float(np.max(np.abs(g - r), initial=0)) /
                                  max(1.0, scale))
                    worst_f = max(worst_f, float(np.max(np.abs(f - r), initial=0)) / scale)
                if lam and i < 8:
                    flat = np.concatenate(args) if args else np.zeros(0)
                    for f_, r, scale in zip(lam, ref, scales, strict=True):
                        with np.errstate(all="ignore"):
                            val = np.array(f_(*flat), dtype=float).reshape(r.shape)
                        if not np.all(np.isfinite(val)):
                            # the textbook formula is undefined there (log R at theta = 0
                            # or pi, on the samples rounded to multiples of pi): it cannot
                            # judge this sample; the C rows above still do
                            continue
                        worst_s = max(worst_s, float(np.max(np.abs(val - r), initial=0)) /
                                      max(1.0, scale))
                if worst_p is not None:
                    named = {n: a for (n, _), a in zip(k.inputs, args, strict=True)}
                    for pname, idx in by_kernel[k.name]:
                        pargs = [named[n] for n, _ in k.inputs if n != "cs"]
                        out = getattr(plant, pname)(*pargs)
                        pairs = [(out, idx)] if idx is not None else \
                            list(zip(out, range(len(ref)), strict=True))
                        for got_p, j in pairs:
                            val = np.asarray(got_p)
                            r = ref[j].reshape(val.shape) if val.size == ref[j].size else ref[j]
                            worst_p = max(worst_p, float(np.max(np.abs(val - r), initial=0)) /
                                          max(1.0, scales[j]))
            ok = worst_d <= DOUBLE_BOUND and worst_f <= FLOAT_BOUND and \
                (worst_s is None or worst_s <= DOUBLE_BOUND) and \
                (worst_p is None or worst_p <= DOUBLE_BOUND)
            rows.append(Row(fn.name(), worst_d, worst_f, worst_s, worst_p, ok))
            if progress:
                progress(1)
        rows.append(_independent_row(model, manifest, cdbl, rng, samples))
        rows.append(identifiability_row(manifest, cdbl, rng))
    return rows


IDENTIFIABLE_COND = 1e10  # column-scaled: past this a base parameter is not one


def identifiability(manifest: dict, cdbl, rng: np.random.Generator, states: int = 0
                    ) -> tuple[int, int, float]:
    """(rank, p, condition number) of the inverse-dynamics regressor Y_d(q, q_dot, q_dot,
    q_ddot) stacked over random states, each column scaled to unit norm (so the
    condition measures dependence, not units). A true base-parameter set has rank p."""
    n, p = manifest["n"], len(manifest["a_d"])
    if p == 0:
        return 0, 0, 1.0
    count = states or max(60, 4 * p)
    rows = []
    for _ in range(count):
        q = rng.uniform(-np.pi, np.pi, n)
        qd, qdd = rng.uniform(-3, 3, n), rng.uniform(-10, 10, n)
        cs = np.concatenate([np.cos(q), np.sin(q)])
        rows.append(cdbl("regressor_d", q, cs, qd, qd, qdd)[0])
    Y = np.vstack(rows)
    norms = np.linalg.norm(Y, axis=0)
    s = np.linalg.svd(Y / np.where(norms > 0, norms, 1.0), compute_uv=False)
    rank = int(np.sum(s > s[0] * 1e-12)) if norms.all() else int(np.sum(norms > 0))
    return rank, p, float(s[0] / s[-1]) if s[-1] > 0 else float("inf")


def identifiability_row(manifest: dict, cdbl, rng: np.random.Generator) -> Row:
    rank, p, cond = identifiability(manifest, cdbl, rng)
    ok = rank == p and cond < IDENTIFIABLE_COND
    return Row(f"Y_d identifiable: rank {rank} of {p}, condition {cond:.3g} (column-scaled, "
               f"bound {IDENTIFIABLE_COND:g})", None, None, None, None, ok)


INDEPENDENT_BOUND = 1e-11


def _independent_row(model, manifest: dict, cdbl, rng: np.random.Generator,
                     samples: int) -> Row:
    """The package's Y_d(q, q_dot, v, w) a_d (its C, its manifest's a_d) against a model
    that shares nothing with the grouping: the Newton-Euler recursion on the spec's own
    10 standard parameters per link (no base parameters, no regrouping) plus friction.
    An error in the grouping coefficients (a rounded irrational, say) shows here; the
    rows above compare each kernel with the model it was made from."""
    import casadi as ca

    from ..numeric.recursion import recursion_sx
    from ..symbolic.friction import coulomb_shape
    from ..symbolic.newton_euler import spatial_inertia

    spec, plant = model.spec, model.dyn.plant
    n = spec.n
    pi = model.standard_parameters
    inertias = [np.array(spatial_inertia([sp.Float(float(x)) for x in pi[j]]), dtype=float)
                for j in range(n)]
    q, qd, v, w = (ca.SX.sym(s, n) for s in ("q", "qd", "v", "w"))
    tau = recursion_sx(plant.frames, inertias, plant.gravity, q, qd, v, w, model.q)
    # friction.py's F at the reference velocity v (docs/controllers.md, "Regressor"),
    # written out here from the spec's numbers
    F = ca.vertcat(*[lk.viscous * v[i] + lk.coulomb * coulomb_shape(v[i], lk.coulomb_width,
                                                                    ca)
                     + (lk.torque_offset or 0.0) for i, lk in enumerate(spec.links)])
    truth = ca.Function("truth", [q, qd, v, w], [tau + F])
    a_d = np.array([p["value"] for p in manifest["a_d"]])
    worst = 0.0
    for _ in range(samples):
        args = [rng.uniform(-np.pi, np.pi, n)] + [rng.uniform(-5, 5, n) for _ in range(3)]
        ref = np.array(truth(*args)).ravel()
        cs = np.concatenate([np.cos(args[0]), np.sin(args[0])])
        (Y,) = cdbl("regressor_d", args[0], cs, *args[1:])
        worst = max(worst, float(np.max(np.abs(Y @ a_d - ref))) / max(1.0, np.abs(ref).max()))
    return Row("Y_d a_d vs the spec's own recursion", worst, None, None, None,
               worst <= INDEPENDENT_BOUND)


def table(rows: list[Row]) -> str:
    def cell(v):
        return "-" if v is None else f"{v:.2e}"
    # the last row: Y_d a_d against the spec's own Newton-Euler (bound INDEPENDENT_BOUND)
    out = [f"| kernel | C double (bound {DOUBLE_BOUND:g}) | C float (bound {FLOAT_BOUND:g}) "
           f"| symbolic | plant.py | ok |", "|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r.kernel} | {cell(r.double)} | {cell(r.float_)} | {cell(r.sympy)} | "
                   f"{cell(r.plant)} | {'yes' if r.ok else '**NO**'} |")
    return "\n".join(out)


def find_spec(package: Path, manifest: dict) -> Path | None:
    """The package's own copy of its spec (packages since the copy was added), else the
    shipped spec of the same name whose hash matches."""
    own = package / manifest["spec_copy"]
    if own.is_file():
        return own
    import hashlib

    for cand in (package.parent.parent / "robots" / manifest["spec_file"],
                 Path("robots") / manifest["spec_file"]):
        if cand.is_file() and hashlib.sha256(cand.read_bytes()).hexdigest() == \
                manifest["spec_sha256"]:
            return cand
    return None


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.argument("package", type=click.Path(file_okay=False, path_type=Path))
@click.option("--spec", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="The spec the package came from (default: the package's own copy, "
                   "spec.yaml).")
@click.option("--samples", type=click.IntRange(4, 100000), default=64, show_default=True,
              help="Random states per kernel (every fourth near-singular).")
@click.option("--seed", type=int, default=0, show_default=True)
def verify(package: Path, spec: Path | None, samples: int, seed: int) -> None:
    """Check every kernel of PACKAGE against its symbolic model; print worst errors,
    and the rank and condition of its Y_d (the base parameters identifiable).

    \b
    Examples:
      codegen verify generated/planar3
      codegen verify generated/myarm --spec myarm.yaml --samples 256
    """
    from ..spec import SpecError

    try:
        manifest = read_manifest(package)
    except ManifestError as exc:
        click.echo(f"codegen verify: {exc}", err=True)
        sys.exit(2)
    spec = spec or find_spec(package, manifest)
    if spec is None:
        click.echo(f"codegen verify: {package} has no copy of its spec (spec.yaml) and no "
                   f"{manifest['spec_file']} with its sha256 was found: pass --spec",
                   err=True)
        sys.exit(2)
    n = len(manifest["kernels"])
    try:
        with click.progressbar(length=n, label=f"  verifying {n} kernels", file=sys.stderr,
                               show_eta=False) as bar:
            rows = verify_package(package, spec, samples, seed, bar.update)
    except (ValueError, SpecError) as exc:
        click.echo(f"codegen verify: {exc}", err=True)
        sys.exit(2)
    click.echo(table(rows))
    bad = [r.kernel for r in rows if not r.ok]
    if bad:
        click.echo(f"codegen verify: MISMATCH in {', '.join(bad)}", err=True)
        sys.exit(1)
    click.echo(f"codegen verify: {package}: all {len(rows)} checks within bounds", err=True)


def main(argv: list[str] | None = None) -> None:
    """``python -m generator.verify.check DIR``: the same as ``codegen verify DIR``."""
    verify.main(args=argv, prog_name="codegen verify", standalone_mode=True)


if __name__ == "__main__":  # pragma: no cover
    main()
