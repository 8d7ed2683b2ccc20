"""PC-WLS's link parameters written into a spec (codegen --identified) keep what the
spec knows: a centre-of-mass coordinate that is exactly zero stays zero, and the
regenerated package has the identified package's base parameters. Truth: the
package generated again from the written spec (a second derivation)."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import ROOT
from reallog import plain_csv as _csv

from hil_runner.cli import main
from hil_runner.model import load_model
from hil_runner.package import load_package

PUMA = ROOT / "generated" / "puma560"


def _motion(m, seconds: float, seed: int):
    """A multi-sine per joint: three harmonics of 0.25 Hz, random phases (as
    test_identify's)."""
    from reallog import motion

    t = np.arange(0.0, seconds, 2e-3)
    return (t, *motion(m.n, t, seed, period=4.0, harmonics=3, amplitude=0.8))


def test_the_spec_written_from_pc_wls_keeps_the_specs_known_zeros(tmp_path):
    """A centre-of-mass coordinate that is exactly zero in the spec is no base
    parameter's; left free, PC-WLS put 1.8e-4 kg m there and the spec written from it
    had more base parameters than the package it was identified with. Pinned at the
    spec's zero, the regenerated PUMA has the same base parameters, and the masses the
    data leaves free sit near the spec's (the fit's nearest consistent set to them)."""
    pytest.importorskip("cvxpy", reason="cvxpy is not installed")
    import json

    import yaml

    from generator.cli import main as codegen

    build = tmp_path / "build"
    m = load_model(PUMA, build)
    t, q, qd, qdd = _motion(m, seconds=8.0, seed=2)
    tau = m.inverse_dynamics(q, qd, qdd)
    tau += np.random.default_rng(3).normal(0, 0.01 * np.sqrt(np.mean(tau ** 2, axis=0)),
                                           tau.shape)
    src = _csv(tmp_path / "log.csv", t, q, tau)
    r = CliRunner()
    ident = tmp_path / "id.yaml"
    res = r.invoke(main, ["identify", str(src), "--robot", str(PUMA), "--method", "pc-wls",
                          "--cutoff", "10", "--out", str(ident)])
    assert res.exit_code == 0, res.output
    spec_path = ROOT / "robots" / "puma560.yaml"
    new = tmp_path / "puma-id.yaml"
    res = r.invoke(codegen, [str(spec_path), "--identified", str(ident), "--spec-out",
                             str(new)])
    assert res.exit_code == 0, res.output
    before = yaml.safe_load(spec_path.read_text())["links"]
    after = yaml.safe_load(new.read_text())["links"]
    for old, got in zip(before, after, strict=True):
        for c_old, c_new in zip(old["com"], got["com"], strict=True):
            if c_old == 0:
                assert c_new == 0.0, (old["com"], got["com"])
    out = tmp_path / "pkg"
    assert r.invoke(codegen, [str(new), "--out", str(out)]).exit_code == 0
    names = [e["name"] for e in json.loads((out / "manifest.json").read_text())["a_d"]]
    assert names == list(load_package(PUMA).a_d_names)
    for old, got in zip(before, after, strict=True):
        assert 0.5 * old["mass"] < got["mass"] < 2 * old["mass"] or old["mass"] < 0.5, \
            (old["mass"], got["mass"])
