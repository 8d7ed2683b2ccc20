"""The docs stay true: every Python block of docs/python-api.md runs, in order, and no
file a user reads points outside the repository."""

from __future__ import annotations

import re
import subprocess

from conftest import ROOT


def test_python_api_examples_run(tmp_path, monkeypatch):
    monkeypatch.chdir(ROOT)
    text = (ROOT / "docs" / "python-api.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert len(blocks) >= 4
    scope: dict = {}
    for block in blocks:
        # write into the test's folder, not into the repository
        block = block.replace('write_package(files, "generated/planar3")',
                              f'write_package(files, r"{tmp_path}/pkg")')
        block = block.replace('Path(".")', f'Path(r"{tmp_path}")')
        exec(compile(block, "docs/python-api.md", "exec"), scope)
    assert (tmp_path / "pkg" / "manifest.json").is_file()
    assert (tmp_path / "fig4_tracking.png").is_file()
    assert scope["run"].summary["final_position_error"] < 1e-3


def test_nothing_users_read_points_outside_the_repository():
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.split()
    bad = []
    for rel in files:
        if rel.startswith(("tests/", ".ci/")) or not (ROOT / rel).is_file():
            continue
        try:
            text = (ROOT / rel).read_text()
        except UnicodeDecodeError:
            continue
        for pattern in (r"\.\./shared", r"\bCONTROLLERS\.md", r"\bTARGET\.md", r"\bDESIGN\.md"):
            if re.search(pattern, text):
                bad.append(f"{rel}: {pattern}")
    assert not bad, bad


def test_every_path_the_makefile_names_exists():
    """make fuzz named two test files by paths they left when the runner was split into
    stages; every tests/, bench/ or robots/ path in the Makefile must exist."""
    text = (ROOT / "Makefile").read_text()
    paths = set(re.findall(r"\b((?:tests|bench|robots|scenarios)/[\w./-]+\.(?:py|yaml))", text))
    assert paths, "the check found no paths: it would pass on anything"
    missing = sorted(p for p in paths if not (ROOT / p).exists())
    assert not missing, missing


def test_the_protocol_doc_states_each_shipped_arms_baud_rate():
    """docs/protocol.md said the PUMA's firmware runs at 921600 baud; its manifest (and
    HAL) say 460800. The sentence names every shipped arm with its manifest's rate."""
    import json
    import re

    text = (ROOT / "docs" / "protocol.md").read_text()
    stated = dict(re.findall(r"(\w+): (\d{6,7})\b", text.split("protocol.default_baud", 1)[1]
                             .split(")", 1)[0]))
    shipped = {p.parent.name: json.loads(p.read_text())["protocol"]["default_baud"]
               for p in (ROOT / "generated").glob("*/manifest.json")}
    assert {k: int(v) for k, v in stated.items()} == shipped


def test_each_example_is_described_by_a_whole_sentence_and_no_source_path():
    """codegen examples cut descriptions mid-sentence ('... kinematic and inertial data
    of') and named robots/example_arm.urdf, which a wheel has no such path for."""
    from generator.examples import shipped_examples, summary

    for name, path in shipped_examples().items():
        text = summary(path)
        assert text.endswith((".", ").", '."')) and len(text) > 20, (name, text)
        assert "robots/" not in path.read_text(), name


def test_the_scenario_doc_states_the_auto_bandwidth_the_tuner_uses():
    """docs/scenario.md said gains: auto is a 30 1/s velocity loop; the tuner's is 20."""
    from hil_runner.scenario.tuning import AUTO_BANDWIDTH

    text = (ROOT / "docs" / "scenario.md").read_text()
    assert f"a {AUTO_BANDWIDTH:g} 1/s velocity loop" in text
