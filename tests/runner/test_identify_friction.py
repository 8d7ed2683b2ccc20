"""What real joints and torque sensors do, in the spec, the plant and identification
alike: a constant torque offset and a smooth Coulomb friction (tanh(q_dot / width)),
each one base parameter; and friction near rest, where a sign(q_dot) model biases the
fit unless the slow samples are left out (--min-speed) or the model is smooth. Truths:
the spec's own numbers written out as a formula here, and SIL runs of plants that
have these terms."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import ROOT

from generator.spec import SpecError, parse_spec
from hil_runner.cli import main
from hil_runner.identify import identify, load_samples
from hil_runner.model import load_model
from hil_runner.package import load_package

PLANAR3 = (ROOT / "robots" / "planar3.yaml").read_text()
LIMITS = "    limits: {position: [-3.1416, 3.1416], velocity: 20.0, torque: 2.0}\n"


def _spec(name: str, friction: str) -> str:
    return PLANAR3.replace("name: planar3\n", f"name: {name}\n", 1).replace(
        LIMITS, f"    friction: {friction}\n" + LIMITS)


def _package(tmp, name: str, friction: str):
    from generator.emit.package_files import render_package, write_package
    from generator.robot_model import build_model

    out = tmp / name
    write_package(render_package(build_model(parse_spec(_spec(name, friction))), "double"),
                  out)
    return out


@pytest.fixture(scope="module")
def arms(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("friction")
    return {
        # offset and smooth Coulomb on every joint
        "f": _package(tmp, "planar3f", "{viscous: 0.002, coulomb: 0.01, coulomb_width: "
                                       "0.05, offset: 0.004}"),
        # the stiction plant (steep but smooth) and a model of it with sign(q_dot)
        "w": _package(tmp, "planar3w", "{viscous: 0.002, coulomb: 0.02, coulomb_width: "
                                       "0.02}"),
        "s": _package(tmp, "planar3s", "{viscous: 0.002, coulomb: 0.02}"),
    }


@pytest.mark.parametrize("friction, needle", [
    ("{coulomb_width: -0.1}", "coulomb_width"),
    ("{coulomb_width: .inf}", "coulomb_width"),
    ("{offset: 1.0e9}", "offset"),
    ("{offset: [1, 2]}", "offset"),
    ("{stiction: 0.1}", "stiction"),
])
def test_bad_friction_is_refused_by_key(friction, needle):
    with pytest.raises(SpecError) as err:
        parse_spec(_spec("bad", friction))
    assert needle in str(err.value), str(err.value)


def test_offset_and_smooth_coulomb_are_base_parameters_of_the_model(arms, tmp_path):
    """Each term one base parameter, named; the package's friction and its regressor
    against F = fv q_dot + fc tanh(q_dot / w) + fo from the spec's numbers; the plant
    smooth (every integration method), where sign(q_dot) allows RK4 alone."""
    pkg = load_package(arms["f"])
    kinds = {e["formula"]: e["value"] for e in pkg.manifest["a_d"] if e["kind"] == "friction"}
    assert kinds == {f"{k}_{j}": v for j in (1, 2, 3)
                     for k, v in (("fv", 0.002), ("fc", 0.01), ("fo", 0.004))}
    assert pkg.manifest["plant_step"]["coulomb_friction"] is False
    assert load_package(arms["s"]).manifest["plant_step"]["coulomb_friction"] is True
    m = load_model(arms["f"], tmp_path / "b")
    rng = np.random.default_rng(0)
    qd = rng.uniform(-0.3, 0.3, (50, 3))
    F = 0.002 * qd + 0.01 * np.tanh(qd / 0.05) + 0.004
    np.testing.assert_allclose(m.friction(qd), F, rtol=0, atol=1e-15)
    q, qdd = rng.uniform(-3, 3, (50, 3)), rng.uniform(-3, 3, (50, 3))
    plain = load_model(ROOT / "generated" / "planar3", tmp_path / "p")
    np.testing.assert_allclose(m.inverse_dynamics(q, qd, qdd),
                               plain.inverse_dynamics(q, qd, qdd) + F, rtol=0, atol=1e-12)
    res = CliRunner().invoke(__import__("generator.cli", fromlist=["codegen"]).codegen,
                             ["verify", str(arms["f"])])
    assert res.exit_code == 0, res.output


def _run(tmp_path, arm, robot: str):
    """planar3-excite run in SIL on another planar3, its gains from the model."""
    import yaml

    doc = yaml.safe_load((ROOT / "scenarios" / "planar3-excite.yaml").read_text())
    doc["robot"], doc["gains"] = robot, "auto"
    scenario = tmp_path / f"{robot}-excite.yaml"
    scenario.write_text(yaml.safe_dump(doc, sort_keys=False))
    out = tmp_path / f"run-{robot}"
    res = CliRunner().invoke(main, ["sil", "--robot", str(arm), "--scenario", str(scenario),
                                    "-q", "--figures", "none", "--out", str(out)])
    assert res.exit_code == 0, res.output
    return out


def _friction(pkg, result) -> dict[str, float]:
    by = dict(zip(result.names, result.values, strict=True))
    return {e["formula"]: by[e["name"]] for e in pkg.manifest["a_d"]
            if e["kind"] == "friction"}


def test_offset_and_smooth_coulomb_come_back_from_a_sil_run(arms, tmp_path):
    run = _run(tmp_path, arms["f"], "planar3f")
    pkg = load_package(arms["f"])
    got = _friction(pkg, identify(pkg, load_samples([run], pkg), "wls"))
    for j in (1, 2, 3):
        assert got[f"fo_{j}"] == pytest.approx(0.004, rel=0.02), got
        assert got[f"fc_{j}"] == pytest.approx(0.01, rel=0.02), got
        assert got[f"fv_{j}"] == pytest.approx(0.002, rel=0.1), got


def test_stiction_biases_a_sign_model_and_its_removal(arms, tmp_path):
    """The stiction plant's torque (its Coulomb friction turns over 0.02 rad/s) along a
    multi-sine with the wrist nearly still, 1 mN m of torque noise: the sign(q_dot)
    model fitted to every sample is far off on the wrist's Coulomb and viscous terms;
    the default --min-speed (the slow samples a fit without them misfits) takes most
    of the bias away; the model with the plant's smooth shape has none.

    Open loop, from the plant's own inverse dynamics: in SIL the planar3 wrist with
    this friction and the paper's gains chatters at the 5 ms period (2400 sign changes
    of q_dot in 4000 samples), where no friction model is resolved from the samples."""
    from reallog import motion

    from hil_runner.identify.samples import Samples

    plant = load_model(arms["w"], tmp_path / "w")
    t = np.arange(0.0, 20.0, 2e-3)
    q, qd, qdd = motion(3, t, 2)
    for v in (q, qd, qdd):
        v[:, 2] *= 0.1  # the wrist: |q_dot| under 0.02 rad/s in a quarter of the samples
    assert np.mean(np.abs(qd[:, 2]) < 0.02) > 0.2
    tau = plant.inverse_dynamics(q, qd, qdd) + np.random.default_rng(0).normal(
        0, 1e-3, (len(t), 3))
    s = Samples(t, q, qd, qdd, tau, ["stiction"])
    sign = load_package(arms["s"])
    every = _friction(sign, identify(sign, s, "wls", min_speed=[0.0]))
    default = identify(sign, s, "wls")
    trimmed = _friction(sign, default)
    smooth_pkg = load_package(arms["w"])
    smooth = _friction(smooth_pkg, identify(smooth_pkg, s, "wls"))

    def off(f, key, true):
        return abs(f[key] - true) / true

    assert off(every, "fc_3", 0.02) > 0.4 and off(every, "fv_3", 0.002) > 20, every
    assert default.near_rest[0][2] > 0.01, default.near_rest
    assert off(trimmed, "fc_3", 0.02) < 0.25 * off(every, "fc_3", 0.02), trimmed
    assert off(trimmed, "fv_3", 0.002) < 0.25 * off(every, "fv_3", 0.002), trimmed
    assert off(smooth, "fc_3", 0.02) < 0.01 and off(smooth, "fv_3", 0.002) < 1.0, smooth


def test_min_speed_is_said_and_bad_values_refused(arms, tmp_path):
    """--min-speed's speeds and the samples they left out are in identified.yaml;
    malformed values are refused with what to write, never a traceback."""
    import yaml
    from reallog import real_log, write_csv

    sign = arms["s"]
    log = real_log(load_model(sign, tmp_path / "b"), seconds=8.0, noise=0.01, seed=2)
    csv = write_csv(tmp_path / "log.csv", log)
    r = CliRunner()
    out = tmp_path / "id.yaml"
    res = r.invoke(main, ["identify", str(csv), "--robot", str(sign), "--cutoff", "8",
                          "--min-speed", "0.05", "--out", str(out)])
    assert res.exit_code == 0, res.output
    said = yaml.safe_load(out.read_text())["near_rest"]
    assert said["min_speed"] == {"link1": 0.05, "link2": 0.05, "link3": 0.05}
    assert all(v > 0 for v in said["left_out"].values()) and "given" in said["how"]
    for bad, needle in (("abc", "a number, or one per joint"), ("1,2", "one per joint"),
                        ("-1", ">= 0"), ("nan", "finite")):
        res = r.invoke(main, ["identify", str(csv), "--robot", str(sign), "--cutoff", "8",
                              "--min-speed", bad, "--out", str(tmp_path / "x.yaml")])
        assert res.exit_code == 2 and needle in res.output, (bad, res.output)
        assert not (tmp_path / "x.yaml").exists()


def test_calibrate_warns_of_a_length_it_was_not_given(tmp_path):
    """A tracker's poses of an arm whose l3 is 5 mm longer than the spec says, calibrated
    with only l1 and l2 uncertain: the fit pushes the error into them silently. The
    residual follows the joint angles, and is 30x the tracker's 0.1 mm noise: both are
    said, naming the joint it turns with; the same poses with l3 right draw no warning."""
    from generator.emit.package_files import render_package, write_package
    from generator.robot_model import build_model
    from hil_runner.identify.calibrate import calibrate, load_poses, warnings

    def arm(name, l3):
        text = PLANAR3.replace("name: planar3\n", f"name: {name}\n", 1).replace(
            "length: 0.115", f"length: {l3}").replace(
            "uncertain: [l1, l2, l3]", "uncertain: [l1, l2]")
        out = tmp_path / name
        write_package(render_package(build_model(parse_spec(text)), "double"), out)
        return out

    model_pkg, truth = arm("spec", 0.115), arm("real", 0.120)
    rng = np.random.default_rng(4)
    q = rng.uniform(-2.5, 2.5, (200, 3))
    rows = []
    for name, pkg_path in (("off", truth), ("right", model_pkg)):
        m = load_model(pkg_path, tmp_path / f"b-{name}")
        x = m.fk(q)[:, :2] + rng.normal(0, 1e-4, (len(q), 2))
        path = tmp_path / f"{name}.csv"
        path.write_text("q1,q2,q3,x,y\n" + "\n".join(",".join(repr(float(v)) for v in r)
                                                     for r in np.column_stack([q, x])))
        pkg = load_package(model_pkg)
        c = calibrate(pkg, *load_poses([path], pkg), tmp_path / "b")
        rows.append((name, c, " ".join(warnings(pkg, c, 1e-4))))
    (_, off, said), (_, right, quiet) = rows
    assert off.structured > 0.6 and "follows the joint angles" in said, (off.structured, said)
    assert "times the tracker's noise" in said and "kinematics.uncertain" in said, said
    assert "link3" in said, said
    assert right.structured < 0.3 and quiet == "", (right.structured, quiet)


def test_a_run_with_an_encoder_alone_is_identified_from_its_positions(tmp_path):
    """A run whose q went through an encoder and whose q_dot had no sensor model gave
    the controller the exact rate, which identify then read: no real log holds it. It
    now differentiates the encoder's q, as a log of joint angles alone is read, and
    says so; with a velocity sensor (noise.q_dot) the run's q_dot_sensed is read."""
    from hil_runner.identify.records import read_source

    pkg = load_package(ROOT / "generated" / "planar3")
    for extra, velocity in (("plant:\n  encoder_counts: 4096\n", "differentiated"),
                            ("plant:\n  encoder_counts: 4096\n  noise: {q_dot: 1.0e-3}\n",
                             "read")):
        sc = tmp_path / "exc.yaml"
        sc.write_text((ROOT / "scenarios" / "planar3-excite.yaml").read_text() + extra)
        out = tmp_path / f"run-{velocity}"
        res = CliRunner().invoke(main, ["sil", "--robot", str(ROOT / "generated" / "planar3"),
                                        "--scenario", str(sc), "--duration", "2", "-q",
                                        "--figures", "none", "--out", str(out)])
        assert res.exit_code == 0, res.output
        rec = read_source(out, pkg)
        assert rec.read == "sensed" and rec.report.velocity.startswith(velocity)
        assert ("q_dot" in rec.segments[0].cols) == (velocity == "read")
