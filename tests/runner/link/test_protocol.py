"""The wire protocol, both ends: golden vectors (published COBS examples, the CRC
catalogue's check value, IEEE-754 bit patterns), C against Python, and fuzzing:
hypothesis on the Python decoder, libFuzzer with ASan/UBSan on the C receive path."""

from __future__ import annotations

import binascii
import json
import os
import struct
import subprocess

import pytest
from conftest import ROOT, need_tool
from hypothesis import given, settings
from hypothesis import strategies as st

from hil_runner.link import protocol

# make fuzz raises this for a long run; make test keeps the bounded smoke run
EXAMPLES = int(os.environ.get("FUZZ_EXAMPLES", "300"))
VECTORS = json.loads((ROOT / "tests" / "protocol_vectors.json").read_text())
FW = ROOT / "generated" / "planar3" / "firmware"


@pytest.fixture(scope="module")
def c_proto(tmp_path_factory):
    """The firmware's protocol.c behind a line-oriented driver (tests/c/proto_vectors.c)."""
    exe = tmp_path_factory.mktemp("proto") / "proto_vectors"
    subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-I", str(FW), "-o",
                    str(exe), str(ROOT / "tests" / "c" / "proto_vectors.c"),
                    str(FW / "protocol.c")], check=True)

    def ask(*lines: str) -> list[str]:
        out = subprocess.run([str(exe)], input="\n".join(lines) + "\n", capture_output=True,
                             text=True, check=True)
        return out.stdout.splitlines()
    return ask


def test_crc_vectors_both_ends(c_proto):
    for v in VECTORS["crc16"]:
        data = bytes.fromhex(v["data"])
        assert protocol.crc16(data) == int(v["crc"], 16)
        assert c_proto(f"crc {v['data'] or '-'}") == [v["crc"]]


def test_cobs_vectors_both_ends(c_proto):
    answers = c_proto(*[f"cobs {v['data']}" for v in VECTORS["cobs"]])
    for v, c in zip(VECTORS["cobs"], answers, strict=True):
        assert c == v["encoded"], v
        assert protocol.Deframer().feed(bytes.fromhex(v["encoded"])) == [bytes.fromhex(
            v["encoded"])[:-1]]
    back = c_proto(*[f"uncobs {v['encoded'][:-2]}" for v in VECTORS["cobs"]])
    assert back == [v["data"] for v in VECTORS["cobs"]]
    here = c_proto(*[f"uncobs_here {v['encoded'][:-2]}" for v in VECTORS["cobs"]])
    assert here == back


def test_c_decodes_in_place_as_the_cobs_library_does(c_proto):
    """The firmware decodes a frame over the octets it received (one frame-sized buffer,
    not two). On random octets, zero-heavy runs and 254-octet blocks, the C's in-place
    decoding of the cobs library's encoding gives the data back (the harness's buffers
    are four frames long: the longest cases pass a block of 254)."""
    import random

    from cobs import cobs

    cap = 4 * (json.loads((FW.parent / "manifest.json").read_text())["protocol"]
               ["max_payload"] + 8)
    rng = random.Random(38)
    cases = [bytes(rng.choice((0, 0, 1, 255, rng.randrange(256))) for _ in range(n))
             for n in rng.choices(range(1, cap + 1), k=150)]
    cases += [b"\x01" * 254, b"\x01" * 253 + b"\x00", b"\x00" * 300, b"\x07" * cap]
    assert cap > 300
    answers = c_proto(*[f"uncobs_here {cobs.encode(c).hex()}" for c in cases])
    assert answers == [c.hex().upper() for c in cases]


def test_f32_vectors_both_ends(c_proto):
    for v in VECTORS["f32"]:
        assert protocol.pack_f32([v["value"]]).hex().upper() == v["octets"]
        assert c_proto(f"f32 {v['value']!r}") == [v["octets"]]


def test_frames_both_ends(c_proto):
    for v in VECTORS["frames"]:
        header = bytes.fromhex(v["header"])
        payload = bytes.fromhex(v["payload"])
        body = header + payload
        # expected wire form from the spec: COBS(header | payload | crc LE) 0x00, with the
        # CRC from the standard library (binascii), not from our code
        frame = body + struct.pack("<H", binascii.crc_hqx(body, 0xFFFF))
        from cobs import cobs

        wire = cobs.encode(frame) + b"\x00"
        assert protocol.encode(v["type"], v["seq"], payload) == wire, v["doc"]
        assert c_proto(f"frame {v['type']} {v['seq']} {v['payload']}") == [wire.hex().upper()]
        f = protocol.decode(wire[:-1])
        assert (f.type, f.seq, f.payload) == (v["type"], v["seq"], payload)
        assert c_proto(f"parse {wire[:-1].hex()}") == [
            f"{v['type']} {v['seq']} {v['payload'].upper()}"]


def test_c_rejects_what_python_rejects(c_proto):
    good = protocol.encode(4, 2, protocol.pack_f32([1.0, -2.5]))[:-1]
    bad_crc = bytearray(protocol.build(4, 2, protocol.pack_f32([1.0, -2.5])))
    bad_crc[7] ^= 0x10
    from cobs import cobs

    cases = {
        "crc": cobs.encode(bytes(bad_crc)),
        "version": cobs.encode(protocol.build(4, 2, b"", version=2)),
        "short": cobs.encode(b"\x01\x02\x03"),
        "cobs": bytes([5, 1, 2]),  # code says 4 data octets, 2 follow
    }
    codes = {"crc": "-2", "version": "-3", "short": "-1", "cobs": "-5"}
    for kind, chunk in cases.items():
        with pytest.raises(protocol.FrameError) as exc:
            protocol.decode(chunk)
        assert exc.value.kind == kind
        assert c_proto(f"parse {chunk.hex()}") == [f"ERR {codes[kind]}"]
    assert c_proto(f"parse {good.hex()}")[0].startswith("4 2 ")


@settings(max_examples=EXAMPLES, deadline=None)
@given(st.binary(max_size=2000))
def test_python_decoder_never_fails_on_garbage(data):
    """Any byte soup: only FrameError, and chunks never contain the delimiter."""
    d = protocol.Deframer(max_chunk=1500)
    for chunk in d.feed(data):
        assert b"\x00" not in chunk
        try:
            protocol.decode(chunk)
        except protocol.FrameError:
            pass


@settings(max_examples=EXAMPLES, deadline=None)
@given(st.integers(0, 255), st.integers(0, 0xFFFF), st.binary(max_size=700),
       st.binary(max_size=50))
def test_python_round_trip_and_resync_after_garbage(type_, seq, payload, garbage):
    wire = protocol.encode(type_, seq, payload)
    assert b"\x00" not in wire[:-1]
    assert len(wire) <= len(payload) + 8 + 2 + (len(payload) + 8) // 254 + 1
    d = protocol.Deframer()
    frames = []
    for chunk in d.feed(garbage + b"\x00" + wire):
        try:
            frames.append(protocol.decode(chunk))
        except protocol.FrameError:
            pass
    assert frames[-1] == protocol.Frame(type=type_, seq=seq, payload=payload)


def test_manifest_protocol_table_matches_the_python_end():
    m = json.loads((ROOT / "generated" / "planar3" / "manifest.json").read_text())
    assert m["protocol"]["version"] == protocol.VERSION
    assert m["protocol"]["types"] == protocol.TYPES


def test_libfuzzer_smoke_on_the_c_receive_path(tmp_path):
    """A bounded run inside make test (make fuzz runs longer): no crash, no sanitizer
    report, and a real number of inputs tried (a count, whatever else the machine does)."""
    need_tool("clang", "libFuzzer")
    from hil_runner.link.fuzz import fuzz
    from hil_runner.package import load_package

    result = fuzz(load_package(ROOT / "generated" / "planar3"), 0, tmp_path, runs=20000)
    assert result["exit_code"] == 0 and not result["crashes"], result
    assert result["runs"] >= 20000, result
