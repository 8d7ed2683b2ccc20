"""The model API over a package's compiled C (hil_runner.model) against truths it did not
make: Pinocchio (PyPI ``pin``, reading the same URDF by itself) on the UR5 and the
Panda, the package's numpy plant.py, a batch against one state at a time, and the
errors of arguments of the wrong shape or type."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import ROOT, example_robot_urdf, pinocchio_chain
from hypothesis import event, given, settings
from hypothesis import strategies as st

from generator.cli import main as codegen
from hil_runner.bind import ShapeError
from hil_runner.cli import main as hil_run
from hil_runner.model import load_model
from hil_runner.package import RunnerError

ARMS = {"ur5": ("ur_description/urdf/ur5_robot.urdf", "base_link", "tool0"),
        "panda": ("panda_description/urdf/panda.urdf", "panda_link0", "panda_hand_tcp")}


def _rel(a, b) -> float:
    a, b = np.asarray(a), np.asarray(b)
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


@pytest.fixture(scope="module", params=sorted(ARMS))
def urdf_arm(request, tmp_path_factory):
    """(model, Pinocchio model, its data, URDF path) of a PyPI URDF arm."""
    pin = pytest.importorskip("pinocchio", reason="pin (Pinocchio) is not installed")
    rel, base, tip = ARMS[request.param]
    path = example_robot_urdf(rel)
    out = tmp_path_factory.mktemp(request.param) / "pkg"
    res = CliRunner().invoke(codegen, [str(path), "--base", base, "--tip", tip,
                                       "--precision", "double", "--out", str(out)])
    assert res.exit_code == 0, res.output
    model = load_model(out, tmp_path_factory.mktemp("build"))
    pm = pinocchio_chain(pin, path, base, tip)
    return model, pm, pm.createData(), pin


def test_the_model_equals_pinocchio_on_a_batch(urdf_arm):
    """M, C q_dot, G, tau and the forward dynamics (ABA) of one batch call each, against
    Pinocchio's crba, rnea and aba state by state, to 1e-12 relative."""
    m, pm, data, pin = urdf_arm
    n = m.n
    assert pm.nq == n
    rng = np.random.default_rng(3)
    N = 40
    Q, QD, QDD = (rng.uniform(-1.5, 1.5, (N, n)) for _ in range(3))
    F = m.friction(QD)
    M, G = m.mass(Q), m.gravity(Q)
    Cqd = np.einsum("kij,kj->ki", m.coriolis(Q, QD), QD)
    TAU = m.inverse_dynamics(Q, QD, QDD)
    QDD_fd = m.forward_dynamics(Q, QD, TAU)
    assert M.shape == (N, n, n) and G.shape == (N, n) and TAU.shape == (N, n)
    worst = {"M": 0.0, "C q_dot": 0.0, "G": 0.0, "tau": 0.0, "aba": 0.0}
    for k in range(N):
        q, qd, qdd = Q[k], QD[k], QDD[k]
        M_ref = pin.crba(pm, data, q)
        M_ref = np.triu(M_ref) + np.triu(M_ref, 1).T
        G_ref = pin.computeGeneralizedGravity(pm, data, q)
        worst["M"] = max(worst["M"], _rel(M[k], M_ref))
        worst["G"] = max(worst["G"], _rel(G[k], G_ref))
        worst["C q_dot"] = max(worst["C q_dot"],
                               _rel(Cqd[k], pin.rnea(pm, data, q, qd, np.zeros(n)) - G_ref))
        worst["tau"] = max(worst["tau"], _rel(TAU[k], pin.rnea(pm, data, q, qd, qdd) + F[k]))
        # ABA (Featherstone's articulated bodies, not an LDL of M) under the same torque
        aba = pin.aba(pm, data, q, qd, TAU[k] - F[k])
        worst["aba"] = max(worst["aba"], _rel(QDD_fd[k], aba))
    assert max(worst.values()) < 1e-12, worst


def test_the_model_equals_the_numpy_plant(urdf_arm):
    """plant.py, the package's readable numpy plant, gives the same M, C, G, F,
    forward dynamics, fk and J on the same states."""
    m, *_ = urdf_arm
    plant = m.package.plant
    rng = np.random.default_rng(4)
    Q, QD, TAU = (rng.uniform(-1.2, 1.2, (8, m.n)) for _ in range(3))
    for k in range(len(Q)):
        q, qd, tau = Q[k], QD[k], TAU[k]
        assert _rel(m.mass(q), plant.mass_matrix(q)) < 1e-12
        assert _rel(m.coriolis(q, qd), plant.coriolis(q, qd)) < 1e-12
        assert _rel(m.gravity(q), plant.gravity(q)) < 1e-12
        assert _rel(m.forward_dynamics(q, qd, tau), plant.forward_dynamics(q, qd, tau)) < 1e-10
        assert _rel(m.fk(q), plant.fk(q)) < 1e-12
        assert _rel(m.jacobian(q), plant.jacobian(q)) < 1e-12


@pytest.fixture(scope="module")
def puma(tmp_path_factory):
    return load_model(ROOT / "generated" / "puma560", tmp_path_factory.mktemp("build"))


@pytest.fixture(scope="module")
def planar3(tmp_path_factory):
    return load_model(ROOT / "generated" / "planar3", tmp_path_factory.mktemp("build"))


def test_a_batch_equals_one_state_at_a_time(puma):
    """Every kernel's batch result equals its one-state result bit for bit, a one-state
    input beside a batched one is broadcast, and matrices come out row by row (J's
    (m, n) layout, not CasADi's column-major)."""
    m = puma
    rng = np.random.default_rng(6)
    Q, QD, V, W = (rng.uniform(-1, 1, (7, m.n)) for _ in range(4))
    Yb = m.regressor(Q, QD, V, W)
    Jb = m.jacobian(Q)
    for k in range(len(Q)):
        assert np.array_equal(Yb[k], m.regressor(Q[k], QD[k], V[k], W[k]))
        assert np.array_equal(Jb[k], m.jacobian(Q[k]))
        # J row-major: J q_dot by finite differences of fk along q_dot
        h = 1e-6
        fd = (m.fk(Q[k] + h * QD[k]) - m.fk(Q[k] - h * QD[k])) / (2 * h)
        assert np.max(np.abs(Jb[k] @ QD[k] - fd)) < 1e-8
    # a_k given once for all states
    assert np.array_equal(m.jacobian(Q, m.a_k), Jb)
    assert _rel(m.fk(Q, m.a_k), m.fk(Q)) < 1e-14  # two kernels: a_k folded in or not
    # Y_d a_d is the inverse dynamics at q_dot_r = q_dot (docs/controllers.md)
    Yid = m.regressor(Q, QD, QD, W)
    assert _rel(Yid @ m.a_d, m.inverse_dynamics(Q, QD, W)) < 1e-12
    T, P = m.energy(Q, QD)
    assert T.shape == P.shape == (len(Q), 1)
    half = 0.5 * np.einsum("ki,kij,kj->k", QD, m.mass(Q), QD)
    assert _rel(T[:, 0], half) < 1e-12


def test_every_kernel_four_states_at_a_time_equals_one_state(urdf_arm):
    """The package's lane kernels (kernels_lanes.c: four states per call, GNU C vectors)
    are what a batch runs, and every kernel's batch equals its one-state results (the
    scalar kernels.c) bit for bit, with a batch that leaves rows past the last block of
    four and an input given once for every state."""
    m = urdf_arm[0]
    lanes = m.kernels.pkg.manifest["lanes"]
    assert {"mass", "inverse_dynamics_std", "regressor_d", "coriolis"} <= {
        n.removeprefix(f"{m.kernels.pkg.name}_") for n in lanes["kernels"]}
    rng = np.random.default_rng(21)
    for name in sorted(m.kernels.entries):
        k = m.kernels[name]
        in_lanes = m.kernels.entries[name]["name"] in lanes["kernels"]
        assert bool(k._c.lanes) == in_lanes, name
        args = [rng.uniform(-2, 2, (4 * 3 + 3, p.size)) for p in k.inputs]
        if len(args) > 1:
            args[-1] = args[-1][0]  # one value for every state
        batch = k(*args)
        batch = batch if isinstance(batch, tuple) else (batch,)
        for r in range(len(args[0])):
            one = k(*[a[r] if a.ndim == 2 else a for a in args])
            for b, o in zip(batch, one if isinstance(one, tuple) else (one,), strict=True):
                assert np.array_equal(b[r].view(np.int64), o.view(np.int64)), (name, r)


def test_a_batch_over_threads_equals_one_thread(puma, monkeypatch):
    """Rows shared out over 4 threads in chunks (c/batch.c's queue) give the bits of one
    thread, for matrices, vectors and two-output kernels, with a batch that does not
    fill its last chunk."""
    import hil_runner.bind.kernels as kernels

    m = puma
    rng = np.random.default_rng(12)
    Q, QD, QDD = (rng.uniform(-2, 2, (5 * 1024 + 37, m.n)) for _ in range(3))

    def results():
        return (m.mass(Q), m.inverse_dynamics(Q, QD, QDD), *m.energy(Q, QD),
                m.forward_dynamics(Q, QD, QDD))
    monkeypatch.setattr(kernels, "THREAD_ROWS", 10**9)
    one = results()
    monkeypatch.setattr(kernels, "THREAD_ROWS", 1000)
    monkeypatch.setattr(kernels.os, "cpu_count", lambda: 4)
    for a, b in zip(one, results(), strict=True):
        assert np.array_equal(a, b)


def test_results_written_into_out_equal_fresh_ones(puma):
    """out= (a batch's or one state's) gives the fresh result's bits in the caller's
    arrays, and returns them; an earlier result is a valid out."""
    m = puma
    rng = np.random.default_rng(8)
    Q, QD, QDD = (rng.uniform(-1, 1, (9, m.n)) for _ in range(3))
    M = m.mass(Q)
    again = m.mass(QD, out=M)
    assert again is M and np.array_equal(M, m.mass(QD))
    tau = np.empty((9, m.n))
    assert m.inverse_dynamics(Q, QD, QDD, out=tau) is tau
    assert np.array_equal(tau, m.inverse_dynamics(Q, QD, QDD))
    J = np.empty((9, m.n, len(m.task))).transpose(0, 2, 1)  # the layout the message names
    m.jacobian(Q, out=J)
    assert np.array_equal(J, m.jacobian(Q))
    T, P = np.empty((9, 1)), np.empty((9, 1))
    assert m.energy(Q, QD, out=(T, P)) == (T, P)
    assert np.array_equal(np.hstack([T, P]), np.hstack(m.energy(Q, QD)))
    one = np.empty((m.n, m.n))
    assert m.mass(Q[2], out=one) is one and np.array_equal(one, m.mass(Q[2]))


def test_a_big_result_reuses_memory_only_once_nothing_refers_to_it(puma, monkeypatch):
    """recycle.py: with the threshold lowered to every batch, a result's buffer comes
    back for the next batch of its size once its arrays are gone, never while the
    result, a view of it, a view of that view or a memoryview is alive; a reused
    buffer carries the new batch's values (every element written: compared with the
    results of a fresh recycler); the free buffers kept stay bounded."""
    import hil_runner.bind.recycle as recycle

    m = puma
    monkeypatch.setattr(recycle, "MIN_BYTES", 0)
    rng = np.random.default_rng(21)
    Qs = [rng.uniform(-2, 2, (300, m.n)) for _ in range(6)]
    mass = m.kernels["mass"]

    def address(a):
        return a.__array_interface__["data"][0]

    fresh_kernels = type(m.kernels)(m.package, m._build)
    views = (lambda r: r, lambda r: r[3], lambda r: r[3][1:], lambda r: memoryview(r[5]))
    for k, view in enumerate(views):  # each alone keeps the buffer from being reused
        result = m.mass(Qs[k])
        where, hold, kept = address(result), view(result), result.copy()
        del result
        other = m.mass(Qs[k + 1])
        assert address(other) != where
        del other
        assert np.array_equal(np.asarray(hold), np.asarray(view(kept)))  # untouched
        del hold
        again = m.mass(Qs[k + 2])
        assert address(again) == where  # nothing referred to it: reused
        assert np.array_equal(again, fresh_kernels["mass"](Qs[k + 2]))
        size = again.nbytes
        del again
        assert mass._recycler.kept_bytes >= size  # kept for the next, not freed
    # two results alive at once, then each freed in turn: no aliasing
    a, b = m.mass(Qs[3]), m.inverse_dynamics(Qs[4], Qs[4], Qs[4])
    assert np.array_equal(a, fresh_kernels["mass"](Qs[3]))
    assert np.array_equal(b, [m.inverse_dynamics(q, q, q) for q in Qs[4]])
    assert not np.may_share_memory(a, b)
    monkeypatch.setattr(recycle, "KEEP_BYTES", 3 * a.nbytes)
    for k in range(10):  # ten sizes, each freed at once
        mass(rng.uniform(-1, 1, (300 + k, m.n)))
    assert mass._recycler.kept_bytes <= 4 * a.nbytes
    mass._recycler.release()
    assert mass._recycler.kept_bytes == 0


@pytest.mark.parametrize("call,needle", [
    (lambda m, Q: m.mass(Q, out=np.empty((9, 6, 5))), "shape (9, 6, 6), not float64 of "),
    (lambda m, Q: m.mass(Q, out=np.empty((9, 6, 6), dtype=np.float32)), "must be a float64"),
    (lambda m, Q: m.mass(Q, out=[[0.0]]), "not list"),
    (lambda m, Q: m.jacobian(Q, out=np.empty((9, 3, 6))), "np.empty((9, 6, 3)).transpose"),
    (lambda m, Q: m.gravity(Q, out=Q), "overlaps an input"),
    (lambda m, Q: m.gravity(Q, out=np.empty((9, 6))[:, ::-1]), "not laid out"),
    (lambda m, Q: m.energy(Q, Q, out=np.empty((9, 1))), "out takes 2 arrays"),
    (lambda m, Q: m.energy(Q, Q, out=(np.empty((9, 1)),) * 2), "overlap one another"),
])
def test_a_bad_out_gets_a_clear_error(puma, call, needle):
    Q = np.random.default_rng(9).uniform(-1, 1, (9, 6))
    ro = np.empty((9, 6))
    ro.flags.writeable = False
    with pytest.raises(ShapeError, match="read-only"):
        puma.gravity(Q, out=ro)
    with pytest.raises(ShapeError) as exc:
        call(puma, Q)
    assert needle in str(exc.value), str(exc.value)


@pytest.mark.parametrize("call,needle", [
    (lambda m: m.mass(np.zeros(5)), "q has shape (5,); it takes (6,)"),
    (lambda m: m.mass(np.zeros((3, 2, 6))), "q has shape (3, 2, 6)"),
    (lambda m: m.mass("abc"), "q must be real numbers"),
    (lambda m: m.mass(np.zeros(6, complex)), "q must be real numbers"),
    (lambda m: m.kernel("coriolis")(np.zeros(6)), "takes 2 inputs (q, q_dot), not 1"),
    (lambda m: m.coriolis(np.zeros((4, 6)), np.zeros((5, 6))), "different numbers of states"),
    (lambda m: m.kernel("nonsense"), "has no kernel 'nonsense'"),
    (lambda m: m.controller("rv"), "give a config"),
    (lambda m: m.controller("nonsense", "paper"), "nonsense"),
    (lambda m: m.plant(-1.0), "ts must be a number of seconds in (0, 1000]"),
    (lambda m: m.plant(5e6), "ts must be a number of seconds in (0, 1000]"),  # it hung
    (lambda m: m.plant(float("nan")), "ts must be a number of seconds"),
])
def test_bad_arguments_get_a_clear_error(puma, call, needle):
    with pytest.raises(RunnerError) as err:
        call(puma)
    assert needle in str(err.value)


def test_shape_errors_are_value_errors(puma):
    """numpy users catch ValueError for a bad shape; ShapeError is one."""
    with pytest.raises(ValueError):
        puma.gravity(np.zeros(2))
    assert issubclass(ShapeError, ValueError)


def test_lists_and_scalars_are_taken(puma, planar3):
    q = [0.1, -0.2, 0.3, 0.0, 0.5, -0.6]
    assert np.array_equal(puma.mass(q), puma.mass(np.array(q)))
    assert np.array_equal(puma.mass(np.array(q, dtype=np.float32)),
                          puma.mass(np.array(q, dtype=np.float32).astype(float)))
    q, qd = np.array([0.3, -0.5, 0.8]), np.zeros(3)
    assert np.array_equal(planar3.forward_dynamics(q, qd, qd, 0),
                          planar3.forward_dynamics(q, qd, qd, [0.0]))
    # planar3 carries a payload: its change moves the forward dynamics (not ignored), as
    # the numpy plant's
    fd = planar3.forward_dynamics(q, qd, qd, 0.05)
    assert _rel(fd, planar3.package.plant.forward_dynamics(q, qd, qd, 0.05)) < 1e-12
    assert not np.array_equal(fd, planar3.forward_dynamics(q, qd, qd, 0.0))


def _batch_cs(tmp_path, *flags: str):
    """bind/c/batch.c's own cos and sin (cs_of), built with ``flags``."""
    import ctypes

    from contract.native import build
    from hil_runner.bind.kernels import BATCH_SOURCE

    lib = ctypes.CDLL(str(build([BATCH_SOURCE], tmp_path, "batch_cs", flags=flags)))
    ptr = ctypes.POINTER(ctypes.c_double)

    def cs(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = np.ascontiguousarray(x, dtype=np.float64)
        c, s = np.empty_like(x), np.empty_like(x)
        lib.batch_cs(x.ctypes.data_as(ptr), ctypes.c_int64(len(x)), c.ctypes.data_as(ptr),
                     s.ctypes.data_as(ptr))
        return c, s
    return cs


def _hard_angles() -> np.ndarray:
    """Joint angles, large angles, the points next to multiples of pi/2 (where the
    reduction cancels most), the limits of the fast path and the special values."""
    rng = np.random.default_rng(11)
    k = np.arange(-3000, 3001) * (np.pi / 2)
    return np.concatenate([
        rng.uniform(-7, 7, 20000), rng.uniform(-1e5, 1e5, 5000), k, np.nextafter(k, np.inf),
        np.nextafter(k, -np.inf), [0.0, -0.0, 5e-324, -5e-324, 1e-300, 1e5, -1e5,
                                   np.nextafter(1e5, np.inf), 1e300, np.inf, -np.inf, np.nan]])


def test_the_batch_cos_and_sin_are_within_2_5_ulp(tmp_path):
    """batch.c's cos and sin (8 lanes at a time) against mpmath at 120 bits, on joint
    angles, angles up to 1e5 and next to every multiple of pi/2 up to 4700; NaN and inf
    give NaN as libm's do, -0.0 keeps its sign."""
    mp = pytest.importorskip("mpmath")
    mp.mp.prec = 120
    x = _hard_angles()
    c, s = _batch_cs(tmp_path)(x)
    worst = {"cos": 0.0, "sin": 0.0}
    for xi, ci, si in zip(x, c, s, strict=True):
        if not np.isfinite(xi):
            assert np.isnan(ci) and np.isnan(si), xi
            continue
        for name, got, f in (("cos", ci, mp.cos), ("sin", si, mp.sin)):
            exact = f(mp.mpf(float(xi)))
            ulp = float(np.spacing(abs(float(exact)))) if float(exact) else 5e-324
            worst[name] = max(worst[name], float(abs(mp.mpf(float(got)) - exact)) / ulp)
    assert max(worst.values()) <= 2.5, worst
    assert np.signbit(s[np.flatnonzero((x == 0) & np.signbit(x))]).all()


def test_the_avx2_and_baseline_cos_and_sin_agree_bit_for_bit(tmp_path):
    """The library picks an AVX2 build of cs_of where the processor has AVX2; the
    baseline build (SSE2) must give the same bits, or a batch's results would depend
    on the machine. (On a machine without AVX2 both are the baseline.)"""
    x = _hard_angles()
    cloned = _batch_cs(tmp_path / "cloned")(x)
    baseline = _batch_cs(tmp_path / "baseline", "-DBATCH_NO_CLONES")(x)
    for a, b in zip(cloned, baseline, strict=True):
        assert np.array_equal(a.view(np.int64), b.view(np.int64))


@settings(max_examples=150, deadline=None)
@given(shape=st.lists(st.integers(0, 8), min_size=0, max_size=4),
       dtype=st.sampled_from([np.float64, np.float32, np.int64, np.complex128]),
       order=st.sampled_from(["C", "F"]), step=st.sampled_from([1, 2, -1]),
       which=st.sampled_from(["mass", "gravity", "jacobian", "energy"]),
       batch=st.booleans(), tupled=st.booleans(), exact=st.booleans())
def test_any_out_is_used_or_refused_with_a_shape_error(puma, shape, dtype, order, step,
                                                        which, batch, tupled, exact):
    """Hostile out= arrays (any shape, dtype, memory order, stride; one where a tuple
    is due and the reverse): a ShapeError or the fresh result's bits, nothing else."""
    m = puma
    Q = np.random.default_rng(13).uniform(-1, 1, (4, m.n))
    q = Q if batch else Q[0]
    if exact:  # the result's own shape, so that dtype, order and stride decide
        shape = [*([4] if batch else []), *{"mass": [6, 6], "gravity": [6],
                                            "jacobian": [3, 6], "energy": [1]}[which]]
    base = np.zeros([abs(step) * d if i == len(shape) - 1 else d
                     for i, d in enumerate(shape)] or [1], dtype=dtype, order=order)
    out = base[..., ::step] if shape else base.reshape(())
    if which == "energy" and tupled:
        out = (out, out.copy())
    fn = {"mass": lambda o=None: m.mass(q, out=o),
          "gravity": lambda o=None: m.gravity(q, out=o),
          "jacobian": lambda o=None: m.jacobian(q, out=o),
          "energy": lambda o=None: m.energy(q, q, out=o)}[which]
    fresh = fn()
    try:
        got = fn(out)
    except ShapeError:
        event("refused")
        return
    event("used")
    for g, f in zip(got if isinstance(got, tuple) else (got,),
                    fresh if isinstance(fresh, tuple) else (fresh,), strict=True):
        assert np.array_equal(g, f)


def test_a_damaged_or_missing_lanes_file_is_told_or_done_without(tmp_path):
    """A manifest whose lanes entry names kernels the package lacks, or a kernels_lanes.c
    without a kernel the manifest lists, is refused naming the fix; a package without
    kernels_lanes.c (one made before it) runs its scalar kernels, with the same bits."""
    import json
    import shutil

    src = ROOT / "generated" / "planar3"
    Q = np.random.default_rng(2).uniform(-2, 2, (9, 3))
    want = load_model(src, tmp_path / "b0").inverse_dynamics(Q, Q, Q)

    def copy(name: str):
        out = tmp_path / name
        shutil.copytree(src, out, ignore=shutil.ignore_patterns("__pycache__", "build"))
        return out
    odd = copy("odd")
    man = json.loads((odd / "manifest.json").read_text())
    man["lanes"]["kernels"].append("planar3_no_such_kernel")
    (odd / "manifest.json").write_text(json.dumps(man))
    with pytest.raises(RunnerError, match="lanes entry lists kernels"):
        load_model(odd, tmp_path / "b1")
    edited = copy("edited")
    lanes = edited / "kernels_lanes.c"
    lanes.write_text(lanes.read_text().replace("planar3_mass_lanes(", "planar3_massx_lanes("))
    with pytest.raises(RunnerError, match="lacks a kernel its manifest lists"):
        load_model(edited, tmp_path / "b2")
    bare = copy("bare")
    (bare / "kernels_lanes.c").unlink()
    m = load_model(bare, tmp_path / "b3")
    assert not m.kernels["inverse_dynamics_std"]._c.lanes
    assert np.array_equal(m.inverse_dynamics(Q, Q, Q), want)


@pytest.mark.parametrize("edit", ["shape", "work", "inputs"])
def test_a_manifest_edited_to_disagree_with_its_c_is_refused(tmp_path, edit):
    """A manifest.json edited against its C (a kernel's shape, its work sizes, a port
    too many) was accepted: uninitialised memory in the outputs, kernels writing past
    their buffers. The kernel's C is asked for its own ports and sizes when it is bound."""
    import json
    import shutil

    src = ROOT / "generated" / "planar3"
    pkg = tmp_path / "pkg"
    shutil.copytree(src, pkg, ignore=shutil.ignore_patterns("__pycache__", "build"))
    man = json.loads((pkg / "manifest.json").read_text())
    mass = next(k for k in man["kernels"] if k["name"] == "planar3_mass")
    if edit == "shape":
        mass["outputs"][0]["shape"] = [2, 2]
    elif edit == "work":
        mass["work"]["w"] = 0
        mass["work"]["arg"] = 1
    else:
        mass["inputs"].append({"name": "extra", "shape": [1, 1]})
    (pkg / "manifest.json").write_text(json.dumps(man))
    with pytest.raises(RunnerError, match="manifest.json disagrees with its C"):
        load_model(pkg, tmp_path / "b").mass(np.zeros(3))


@pytest.mark.parametrize("gone", ["kernels.c", "plant_step.h", "controller.h"])
def test_a_package_short_of_a_source_or_header_is_refused_naming_it(tmp_path, gone):
    """A package without plant_step.h ran from a cached build of the same sources (the
    headers were not part of the build's key), one without kernels.c was a traceback."""
    import shutil

    pkg = tmp_path / "pkg"
    shutil.copytree(ROOT / "generated" / "planar3", pkg,
                    ignore=shutil.ignore_patterns("__pycache__", "build"))
    load_model(pkg, tmp_path / "b").mass(np.zeros(3))  # cached once, whole
    (pkg / gone).unlink()
    res = CliRunner().invoke(hil_run, ["sil", "--robot", str(pkg), "--duration", "0.1", "-q",
                                       "--figures", "none", "--out", str(tmp_path / "r")])
    assert res.exit_code == 2 and f"lacks {gone}" in res.output, res.output
    assert "Traceback" not in res.output
