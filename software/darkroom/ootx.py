"""OOTX frames (lighthouse v1 base-station data, one bit per sync pulse).

Frame: 17 zeros + a 1 (preamble); then a stuffing 1 after every 16 data bits (a 0 there
= framing lost, hunt again); u16 length (LE), payload (+1 pad byte if odd), CRC32 (LE,
zlib, over the payload only). Bits are MSB first in each byte. Protocol-6 payloads
(33 bytes) carry the ten calibration parameters as float16 (reference sheet layout).
"""
from __future__ import annotations

import struct
import zlib
from collections import Counter
from dataclasses import dataclass

import numpy as np

from .calibration import StationCal

PAYLOAD_LEN = 33


@dataclass
class OotxInfo:
    """Decoded protocol-6 payload: ids, mode (0=A, 1=B, 2=C) and calibration (rad)."""

    fw_version: int
    id: int
    mode: int
    hw_version: int
    unlock_count: int
    accel_dir: tuple
    faults: int
    cal: StationCal


def _f16(b, off):
    return float(np.frombuffer(b[off:off + 2], dtype="<f2")[0])


def parse_payload(b):
    """33-byte protocol-6 payload -> OotxInfo; ValueError on a short payload."""
    b = bytes(b)
    if len(b) < PAYLOAD_LEN:
        raise ValueError(f"OOTX payload needs {PAYLOAD_LEN} bytes, got {len(b)}")
    fw, ident = struct.unpack_from("<HI", b, 0)
    cal = StationCal(phase=(_f16(b, 0x06), _f16(b, 0x08)), tilt=(_f16(b, 0x0A), _f16(b, 0x0C)),
                     curve=(_f16(b, 0x10), _f16(b, 0x12)), gibphase=(_f16(b, 0x17), _f16(b, 0x19)),
                     gibmag=(_f16(b, 0x1B), _f16(b, 0x1D)))
    return OotxInfo(fw, ident, b[0x1F], b[0x0F], b[0x0E], tuple(np.frombuffer(b[0x14:0x17], "i1").tolist()),
                    b[0x20], cal)


def build_payload(ident, mode, cal, fw_version=0x6D06):
    """Inverse of :func:`parse_payload` (float16 rounding) - for the simulator and tests."""
    b = bytearray(PAYLOAD_LEN)
    struct.pack_into("<HI", b, 0, fw_version, ident)
    for off, v in ((0x06, cal.phase[0]), (0x08, cal.phase[1]), (0x0A, cal.tilt[0]), (0x0C, cal.tilt[1]),
                   (0x10, cal.curve[0]), (0x12, cal.curve[1]), (0x17, cal.gibphase[0]),
                   (0x19, cal.gibphase[1]), (0x1B, cal.gibmag[0]), (0x1D, cal.gibmag[1])):
        b[off:off + 2] = np.float16(v).tobytes()
    b[0x1F] = mode
    return bytes(b)


def frame_bits(payload):
    """Payload bytes -> the bit sequence a station transmits (preamble, stuffing, CRC)."""
    body = struct.pack("<H", len(payload)) + payload + (b"\0" if len(payload) % 2 else b"")
    body += struct.pack("<I", zlib.crc32(payload))
    data = [(byte >> (7 - i)) & 1 for byte in body for i in range(8)]
    bits = [0] * 17 + [1]
    for i in range(0, len(data), 16):
        bits += data[i:i + 16] + [1]
    return bits


class OotxDecoder:
    """Bit-at-a-time OOTX decoder for one station. ``push(bit)`` returns an OotxInfo when a
    frame with a good CRC completes. ``stats`` counts frames, crc errors, framing losses."""

    def __init__(self):
        self.stats = Counter()
        self.state = "searching"
        self._reset()

    def _reset(self):
        self._zeros = 0
        self._data = []
        self._since_stuff = 0
        self._locked = False

    def push(self, bit):
        bit = 1 if bit else 0
        if not self._locked:
            if bit == 0:
                self._zeros += 1
            else:
                self._locked = self._zeros >= 17
                self._zeros = 0
                if self._locked:
                    self.state = "locked"
            return None
        if self._since_stuff == 16:  # this is a stuffing bit
            self._since_stuff = 0
            if bit == 0:
                self.stats["framing_lost"] += 1
                self.state = "searching"
                self._reset()
                self._zeros = 1  # this zero may start the next preamble
            return None
        self._data.append(bit)
        self._since_stuff += 1
        n = len(self._data)
        if n >= 16:
            length = self._bytes(0, 2)
            length = length[0] | (length[1] << 8)
            padded = length + (length & 1)
            total = 8 * (2 + padded + 4)
            if n == total:
                payload = self._bytes(2, 2 + length)
                crc = self._bytes(2 + padded, 6 + padded)
                self._reset()
                if zlib.crc32(payload) == int.from_bytes(crc, "little"):
                    self.stats["frames"] += 1
                    self.state = "locked"
                    try:
                        return parse_payload(payload)
                    except ValueError:
                        self.stats["short_payload"] += 1
                        return None
                self.stats["crc_error"] += 1
                self.state = "crc_error"
        return None

    def _bytes(self, a, b):
        d = self._data
        return bytes(int("".join(map(str, d[8 * i:8 * i + 8])), 2) for i in range(a, b))


UART_START = b"\xA5\x5A"
UART_FRAME_LEN = 5 + PAYLOAD_LEN + 4


class UartFrameParser:
    """The OOTX UART bridge's byte stream (cores/lighthouse/uart.py: A5 5A, station, u16 length
    BE, payload, CRC32 BE of the payload) -> (station, OotxInfo) per good frame. Bytes are
    resynchronised on the start marker; a frame with a bad CRC, a length other than 33 or a
    station other than 0/1 is counted in ``stats`` and skipped."""

    def __init__(self):
        self.stats = Counter()
        self._buf = bytearray()

    def feed(self, data):
        self._buf += data
        out = []
        while True:
            i = self._buf.find(UART_START)
            if i < 0:
                self.stats["skipped_bytes"] += max(0, len(self._buf) - 1)
                del self._buf[:max(0, len(self._buf) - 1)]
                return out
            if i:
                self.stats["skipped_bytes"] += i
                del self._buf[:i]
            if len(self._buf) < 5:
                return out
            station, length = self._buf[2], int.from_bytes(self._buf[3:5], "big")
            if station > 1 or length != PAYLOAD_LEN:
                self.stats["bad_header"] += 1
                del self._buf[:2]
                continue
            if len(self._buf) < UART_FRAME_LEN:
                return out
            payload = bytes(self._buf[5:5 + length])
            crc = int.from_bytes(self._buf[5 + length:9 + length], "big")
            if zlib.crc32(payload) != crc:
                self.stats["crc_error"] += 1
                del self._buf[:2]
                continue
            del self._buf[:UART_FRAME_LEN]
            self.stats["frames"] += 1
            out.append((station, parse_payload(payload)))
