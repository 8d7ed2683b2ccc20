"""The runner's end of the wire protocol (docs/protocol.md): frames, COBS, CRC, payloads.

Decoded frame: version (1 octet), type (1), seq (u16 LE), length (u16 LE), payload,
CRC-16/CCITT-FALSE (u16 LE) over everything before it; on the wire: COBS + 0x00.
Payload elements are 4 octets, little endian: float32 or (u)int32.
"""

from __future__ import annotations

import binascii
import struct
from dataclasses import dataclass

from cobs import cobs

from contract.manifest import MESSAGE_TYPES, PROTOCOL_VERSION, config_pieces
from contract.manifest import NACK_REASONS as NACK

VERSION = PROTOCOL_VERSION
TYPES = {t.name: t.code for t in MESSAGE_TYPES}
NAMES = {v: k for k, v in TYPES.items()}
NACK_REASONS = {r.code: r.doc for r in NACK}
HEADER = struct.Struct("<BBHH")


class FrameError(ValueError):
    """A frame that must be dropped; ``kind`` says why (cobs, crc, short, version, length)."""

    def __init__(self, kind: str, detail: str = ""):
        self.kind = kind
        super().__init__(f"{kind}: {detail}" if detail else kind)


@dataclass(frozen=True)
class Frame:
    type: int
    seq: int
    payload: bytes
    version: int = VERSION

    @property
    def name(self) -> str:
        return NAMES.get(self.type, f"0x{self.type:02X}")


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (check value 0x29B1 for b"123456789")."""
    return binascii.crc_hqx(data, 0xFFFF)


def build(type_: int, seq: int, payload: bytes = b"", version: int = VERSION) -> bytes:
    """The decoded frame: header + payload + CRC."""
    body = HEADER.pack(version, type_, seq & 0xFFFF, len(payload)) + payload
    return body + struct.pack("<H", crc16(body))


def encode(type_: int, seq: int, payload: bytes = b"", version: int = VERSION) -> bytes:
    """What goes on the wire: COBS(frame) + 0x00."""
    return cobs.encode(build(type_, seq, payload, version)) + b"\x00"


def parse(frame: bytes) -> Frame:
    if len(frame) < HEADER.size + 2:
        raise FrameError("short", f"{len(frame)} octets")
    body, (crc,) = frame[:-2], struct.unpack("<H", frame[-2:])
    if crc16(body) != crc:
        raise FrameError("crc")
    version, type_, seq, length = HEADER.unpack(body[:HEADER.size])
    if version != VERSION:
        raise FrameError("version", f"got {version}, speak {VERSION}")
    if length != len(body) - HEADER.size:
        raise FrameError("length", f"header says {length}, frame has {len(body) - HEADER.size}")
    return Frame(type=type_, seq=seq, payload=bytes(body[HEADER.size:]), version=version)


def decode(chunk: bytes) -> Frame:
    """One delimited chunk (without its 0x00) -> Frame, or FrameError."""
    try:
        frame = cobs.decode(chunk)
    except cobs.DecodeError as exc:
        raise FrameError("cobs", str(exc)) from exc
    return parse(frame)


class Deframer:
    """Bytes in, chunks out at each 0x00; resynchronises on garbage by construction."""

    def __init__(self, max_chunk: int = 1 << 16):
        self.buf = bytearray()
        self.max_chunk = max_chunk
        self.overflows = 0

    def feed(self, data: bytes) -> list[bytes]:
        chunks = []
        parts = data.split(b"\x00")
        for part in parts[:-1]:  # each of these ended at a delimiter
            self.buf += part
            if len(self.buf) > self.max_chunk:
                self.overflows += 1
            elif self.buf:
                chunks.append(bytes(self.buf))
            self.buf = bytearray()
        self.buf += parts[-1]
        if len(self.buf) > self.max_chunk:  # never ends: drop it, resync at the next 0x00
            self.overflows += 1
            self.buf = bytearray()
        return chunks


def pack_f32(values) -> bytes:
    vals = list(values)
    return struct.pack(f"<{len(vals)}f", *vals)


def unpack_f32(data: bytes) -> tuple[float, ...]:
    return struct.unpack(f"<{len(data) // 4}f", data)


def config_frames(config: bytes, piece_words: int) -> list[bytes]:
    """CONFIG payloads of a packed config (``pack_config``): pieces of at most
    ``piece_words`` elements, each the u32 index of its first element and its elements,
    in order (the firmware takes them so; the last one's ACK has the init status)."""
    words = len(config) // 4
    return [struct.pack("<I", first) + config[4 * first:4 * last]
            for first, last in config_pieces(words, piece_words)]


def pack_config(config, fields: list[dict]) -> bytes:
    """CONFIG payload: the struct's fields in order, int32 or float32, matrices
    column-major (controller.h)."""
    import numpy as np

    out = bytearray()
    for f in fields:
        value = getattr(config, f["name"])
        if f["ctype"] == "int32_t":
            out += struct.pack("<i", int(value))
        else:
            flat = np.asarray(value, dtype=float).ravel(order="F")
            if f["array"] and len(flat) != f["count"]:
                raise ValueError(f"config field {f['name']}: {len(flat)} values, want "
                                 f"{f['count']}")
            out += pack_f32(flat if f["array"] else [float(value)])
    return bytes(out)
