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
    """A read through a null pointer planted in the protocol: `make analyze` fails naming
    it (so the pass above is the analyser's, not a target that checks nothing). Planted
    in protocol.c and only that file analysed: the analyser takes 30 s on firmware.c,
    0.1 s here, and the target and flags are the same."""
    fw = tmp_path / "firmware"
    shutil.copytree(FW, fw)
    source = fw / "protocol.c"
    text = source.read_text()
    anchor = "uint16_t proto_build("
    assert anchor in text
    source.write_text(text.replace(anchor, "int proto_planted(void) { const uint32_t* q = 0; "
                                   "return (int)*q; }\n" + anchor, 1))
    r = _analyze(fw, "ANALYZE_HOST=protocol.c", "ANALYZE_ARM=")
    assert r.returncode != 0 and "null" in (r.stdout + r.stderr).lower(), r.stdout + r.stderr
    clean = tmp_path / "clean"
    shutil.copytree(FW, clean)
    ok = _analyze(clean, "ANALYZE_HOST=protocol.c", "ANALYZE_ARM=")
    assert ok.returncode == 0 and "analyze: no findings" in ok.stdout, ok.stdout + ok.stderr


def test_cortex_m_builds_bound_each_functions_stack():
    for t in CORTEX_M_TARGETS:
        assert any(f.startswith("-Wstack-usage=") for f in t.cflags), t.name


MISRA_DOC = ROOT / "docs" / "misra.md"


def _documented() -> set[str]:
    """The rules and checks docs/misra.md lists as deviations (its tables' first column)."""
    import re

    out = set()
    for line in MISRA_DOC.read_text().splitlines():
        m = re.match(r"^\| (\d+\.\d+|[a-zA-Z]+) \|", line)
        if m and m.group(1) not in ("rule", "check"):
            name = m.group(1)
            out.add(f"misra-c2012-{name}" if name[0].isdigit() else name)
    return out


def _cppcheck(fw, *files: str, defines: tuple[str, ...] = ()) -> list[str]:
    r = subprocess.run(["cppcheck", "--addon=misra", "--std=c99", "--platform=arm32-wchar_t4",
                        "-I.", "--suppress=missingIncludeSystem",
                        "--enable=style,warning,portability", "--quiet",
                        "--template={file}:{line}: {id}", *defines, *files],
                       cwd=fw, capture_output=True, text=True)
    return [line for line in r.stderr.splitlines() if ": " in line]


TARGET_SOURCES = ("firmware.c", "protocol.c", "hal_cortex_m.c")
# each image is the core, the protocol and one HAL: checked one HAL at a time (two HALs
# together would be two definitions of every hal_ function)
HALS = ("hal_cortex_m.c", "hal_stm32f405.c")


def test_misra_findings_are_the_documented_deviations():
    """cppcheck's MISRA C:2012 addon over what runs on the target, with and without the
    fault tests' hooks, each HAL on its own: every finding's rule is a deviation
    docs/misra.md documents, and every documented rule still occurs."""
    need_tool("cppcheck", "cppcheck (make toolchains installs it)")
    allowed = _documented()
    assert {"misra-c2012-18.4", "misra-c2012-11.4", "comparePointers"} <= allowed
    seen: set[str] = set()
    # every package with the MPS2 HAL; planar3 also with the STM32's and with the hooks
    # (the packages' sources differ only in their sizes; the test budget holds six runs)
    runs = [(fw, HALS[0], ()) for fw in sorted((ROOT / "generated").glob("*/firmware"))]
    runs += [(FW.parent.parent / "planar3" / "firmware", h, d) for h, d in (
        (HALS[1], ()), (HALS[0], ("-DFW_TEST_HOOKS=1",)), (HALS[1], ("-DFW_TEST_HOOKS=1",)))]
    for fw, hal, defines in runs:
        for finding in _cppcheck(fw, "firmware.c", "protocol.c", hal, defines=defines):
            rule = finding.rsplit(": ", 1)[1]
            assert rule in allowed, f"{fw.parent.name}: {finding} is not in {MISRA_DOC}"
            seen.add(rule)
    assert seen == allowed, f"documented but not found (remove the row): {allowed - seen}"


def test_misra_check_finds_a_planted_violation(tmp_path):
    """A goto (rule 15.1) planted in the core is found and is not a deviation."""
    need_tool("cppcheck", "cppcheck (make toolchains installs it)")
    fw = tmp_path / "firmware"
    shutil.copytree(FW, fw)
    for f in ("controller_float.h", "kernels_float.h"):
        shutil.copy(FW.parent / f, tmp_path / f)
    core = fw / "firmware.c"
    anchor = "uint32_t fw_stat(uint16_t which) {"
    core.write_text(core.read_text().replace(
        anchor, "int fw_planted(int x) {\n  if (x) {\n    goto out;\n  }\n  x = 2;\nout:\n"
                "  return x;\n}\n" + anchor))
    rules = {f.rsplit(": ", 1)[1] for f in _cppcheck(fw, *TARGET_SOURCES)}
    assert "misra-c2012-15.1" in rules and "misra-c2012-15.1" not in _documented()
