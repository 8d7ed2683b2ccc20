"""Static analysis of the firmware's hand-written sources (the core, the protocol, the
HALs): GCC's -fanalyzer through the package's `make analyze`, every finding an error,
and -Wstack-usage in the Cortex-M builds."""

from __future__ import annotations

import shutil
import subprocess

from conftest import ROOT, need_tool

from contract.firmware_targets import CORTEX_M_TARGETS

FW = ROOT / "generated" / "puma560" / "firmware"


def _analyze(fw, *more: str) -> subprocess.CompletedProcess:
    return subprocess.run(["make", "--no-print-directory", "-C", str(fw), "analyze", *more],
                          capture_output=True, text=True)


def test_the_shipped_firmware_has_no_analyzer_findings():
    """No finding, and the analysis ran to its end: with -Wanalyzer-too-complex (not an
    error) GCC would say "bailed out early" had its limits cut it short, as its defaults
    did on firmware.c."""
    need_tool("arm-none-eabi-gcc", "the Cortex-M cross compiler (gcc-arm-none-eabi)")
    r = _analyze(FW, "ANALYZE_EXTRA=-Wanalyzer-too-complex -Wno-error=analyzer-too-complex")
    said = r.stdout + r.stderr
    assert r.returncode == 0 and "analyze: no findings" in r.stdout, said
    assert "bailed out early" not in said, said


def test_the_analyzer_finds_a_planted_bug(tmp_path):
    """A read through a null pointer planted in the core: `make analyze` fails naming
    it (so the pass above is the analyser's, not a target that checks nothing)."""
    fw = tmp_path / "firmware"
    shutil.copytree(FW, fw)
    for f in ("controller_float.c", "controller_float.h", "kernels_float.c",
              "kernels_float.h"):
        shutil.copy(FW.parent / f, tmp_path / f)
    core = fw / "firmware.c"
    text = core.read_text()
    anchor = "uint32_t fw_stat(uint16_t which) {"
    assert anchor in text
    core.write_text(text.replace(anchor, "int fw_planted(void) { const uint32_t* q = 0; "
                                 "return (int)*q; }\n" + anchor))
    r = _analyze(fw, "ANALYZE_HOST=firmware.c", "ANALYZE_ARM=")
    assert r.returncode != 0 and "null" in (r.stdout + r.stderr).lower(), r.stdout + r.stderr


def test_cortex_m_builds_bound_each_functions_stack():
    for t in CORTEX_M_TARGETS:
        assert any(f.startswith("-Wstack-usage=") for f in t.cflags), t.name
