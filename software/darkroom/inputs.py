"""Inputs carrying FPGA result words: UDP (ESP8266 format and a timestamped variant), the
project's own recording format, and a generic (timestamp, word) iterable for the SoC path.

UDP formats (all little-endian):

- plain (what the ESP8266 forwards): exactly 32 bytes = 8 x u32 words, no timestamps;
  the receive time is used for all eight words.
- timestamped ("DRT1"): 12-byte header ``magic b"DRT1", u32 seq, u16 count, u16 flags``
  then ``count`` x (u32 timestamp_us, u32 word). Its length 12 + 8n is never 32, so the two
  formats cannot be confused. ``flags`` bit 0 (``SNAPSHOT``): the words are the gateware's
  latest word of every sensor, sent after each sweep (the ESP8266 bridge; sim/modules/espudp),
  stamped with the send time: a word equal to its sensor's previous one is a repeat, not a new
  sweep (dropped, counted ``snapshot_repeat``), and a new word's time is moved back to its
  sweep: send time - (half turn - ticks) / 50 MHz (the burst leaves at the next sweep's sync;
  error <= 0.42 ms, the A/B sync offset). Other flag bits are refused (``bad_flags``).

Own recording (``.drec``): JSON lines; line 1 is the header
``{"format": "darkroom-words", "version": 1, "clock_hz": 50000000, "timestamp_unit": "us"}``
(optionally ``"objects": [...]`` in the object-config schema and ``"stations"``); then one
``[timestamp_us, word]`` per line.

Every word is checked on its own (vectorised, no running offset), so one bad word can
never shift the others; rejects are counted per reason in ``stats``.
"""
from __future__ import annotations

import json
import socket
import struct
import time
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from . import words as W
from .errors import ConfigError

MAGIC = b"DRT1"
HEADER = struct.Struct("<4sIHH")
PLAIN_LEN = 32
SNAPSHOT = 1


@dataclass
class SensorMap:
    """FPGA sensor id (bits 28-19) -> (object id, local sensor index)."""

    table: dict = field(default_factory=dict)

    @classmethod
    def from_objects(cls, objs):
        t = {}
        for o in objs:
            for i, c in enumerate(o.channels):
                t[int(c)] = (o.id, i)
        return cls(t)


class WordDecoder:
    """Turns (timestamp s, word) arrays into samples (t, obj, sensor, station, axis, angle),
    counting rejected words per reason in ``stats`` (Counter)."""

    def __init__(self, sensor_map):
        self.map = sensor_map
        self.stats = Counter()

    def decode(self, t, words):
        t = np.asarray(t, dtype=float)
        f = W.decode(words)
        ok = np.ones(len(t), bool)
        for reason, bad in (("invalid_flag", f["valid"] == 0),
                            ("ticks_out_of_window", ~W.in_window(f["ticks"]))):
            bad = bad & ok
            self.stats[reason] += int(bad.sum())
            ok &= ~bad
        ang = W.ticks_to_angle(f["ticks"])
        out = []
        for i in np.flatnonzero(ok):
            m = self.map.table.get(int(f["sensor"][i]))
            if m is None:
                self.stats["unknown_sensor"] += 1
                continue
            out.append((float(t[i]), m[0], m[1], int(f["station"][i]), int(f["axis"][i]), float(ang[i])))
        self.stats["words_ok"] += len(out)
        return out


def pack_plain(words):
    """8 words -> a 32-byte ESP8266-style datagram."""
    w = np.asarray(words, dtype="<u4")
    if w.shape != (8,):
        raise ValueError(f"a plain packet holds exactly 8 words, got {w.shape}")
    return w.tobytes()


def pack_timestamped(seq, t_us, words):
    """(timestamp_us, word) pairs -> a DRT1 datagram (at most 180 pairs, < 1500 bytes)."""
    t_us = np.asarray(t_us, dtype=np.int64) & 0xFFFFFFFF
    w = np.asarray(words, dtype=np.uint32)
    if len(t_us) != len(w) or len(w) > 180:
        raise ValueError("need equal numbers (<= 180) of timestamps and words")
    body = np.empty((len(w), 2), dtype="<u4")
    body[:, 0], body[:, 1] = t_us, w
    return HEADER.pack(MAGIC, seq & 0xFFFFFFFF, len(w), 0) + body.tobytes()


class PacketParser:
    """Validates datagrams; returns (timestamps s, words) or None, counting reasons."""

    def __init__(self):
        self.stats = Counter()
        self.snapshot = False        # flags of the last accepted datagram
        self.sent = None             # its send time (s): first timestamp, or the receive time
        self._latest = {}            # sensor -> last word (snapshot datagrams)
        self._seq = None
        self._t_hi = 0
        self._t_last = None

    def parse(self, data, recv_time):
        n = len(data)
        self.snapshot = False
        if n == PLAIN_LEN:
            self.stats["packets_plain"] += 1
            self.sent = recv_time
            w = np.frombuffer(data, dtype="<u4")
            return np.full(8, recv_time), w
        if n < HEADER.size:
            self.stats["bad_length"] += 1
            return None
        magic, seq, count, flags = HEADER.unpack_from(data)
        if magic != MAGIC:
            self.stats["bad_magic"] += 1
            return None
        if n != HEADER.size + 8 * count:
            self.stats["bad_length"] += 1
            return None
        if flags & ~SNAPSHOT:
            self.stats["bad_flags"] += 1
            return None
        if self._seq is not None:
            gap = (seq - self._seq - 1) & 0xFFFFFFFF
            if gap == 0xFFFFFFFF:
                self.stats["seq_repeat"] += 1
                return None
            if gap and gap < 1 << 31:
                self.stats["seq_gap"] += gap
        self._seq = seq
        self.stats["packets_timestamped"] += 1
        body = np.frombuffer(data, dtype="<u4", offset=HEADER.size).reshape(-1, 2)
        t, w = self._unwrap(body[:, 0]) * 1e-6, body[:, 1]
        self.sent = float(t[0]) if len(t) else recv_time
        if flags & SNAPSHOT:
            self.snapshot = True
            return self._fresh(t, w)
        return t, w

    def _fresh(self, t, w):
        """Snapshot words: drop repeats, move each new word's time back to its sweep."""
        sensor = (w >> W.SENSOR_SHIFT) & W.SENSOR_MASK
        keep = np.array([self._latest.get(int(s)) != int(x) for s, x in zip(sensor, w)], bool)
        for s, x in zip(sensor, w):
            self._latest[int(s)] = int(x)
        self.stats["snapshot_repeat"] += int((~keep).sum())
        ticks = (w & W.TICKS_MASK).astype(float)
        t = t - (W.TICKS_PER_HALF_TURN - ticks) / W.CLOCK_HZ
        return t[keep], w[keep]

    def _unwrap(self, t_us):
        t = t_us.astype(np.int64)
        out = np.empty_like(t)
        for i, v in enumerate(t):  # 32-bit microseconds wrap every 71.6 min
            if self._t_last is not None and v < self._t_last - (1 << 31):
                self._t_hi += 1 << 32
            self._t_last = v
            out[i] = v + self._t_hi
        return out


class UdpReceiver:
    """Receive datagrams on (host, port); ``poll(timeout)`` -> list of samples."""

    def __init__(self, decoder, host="127.0.0.1", port=0):
        self.decoder = decoder
        self.parser = PacketParser()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, port))
        self.port = self.sock.getsockname()[1]

    def poll(self, timeout=0.1):
        return [s for _, samples in self.poll_packets(timeout) for s in samples]

    def poll_packets(self, timeout=0.1):
        """Datagrams waiting (after up to ``timeout`` s for the first): a list of
        (send time s: a DRT1 datagram's first timestamp, a plain one's receive time, samples)."""
        self.sock.settimeout(timeout)
        out = []
        try:
            while True:
                data = self.sock.recv(65535)
                now = time.monotonic()
                r = self.parser.parse(data, now)
                if r is not None:
                    out.append((self.parser.sent, self.decoder.decode(*r)))
                self.sock.settimeout(0.0)
        except (socket.timeout, BlockingIOError):
            pass
        return out

    def close(self):
        self.sock.close()


class SocWordReader:
    """The SoC (Etherbone/console) path: any iterable of (timestamp_us, word), e.g. lines a
    console dump yields or CSR reads over Etherbone; decoded like UDP words."""

    def __init__(self, source, decoder):
        self.source, self.decoder = source, decoder

    def samples(self, chunk=1024):
        buf = []
        for ts, w in self.source:
            buf.append((ts, w))
            if len(buf) >= chunk:
                yield from self._flush(buf)
                buf = []
        yield from self._flush(buf)

    def _flush(self, buf):
        if buf:
            a = np.array(buf, dtype=np.int64)
            yield from self.decoder.decode(a[:, 0] * 1e-6, a[:, 1].astype(np.uint32))


REC_HEADER = {"format": "darkroom-words", "version": 1, "clock_hz": W.CLOCK_HZ, "timestamp_unit": "us"}


def write_drec(path, t_us, words, objects=None, stations=None):
    """Write the project's recording format (see module doc)."""
    hdr = dict(REC_HEADER)
    if objects:
        hdr["objects"] = [o.to_dict() for o in objects]
    if stations:
        hdr["stations"] = stations
    with open(path, "w") as fh:
        fh.write(json.dumps(hdr) + "\n")
        for t, w in zip(np.asarray(t_us, dtype=np.int64), np.asarray(words, dtype=np.uint32)):
            fh.write(f"[{int(t)},{int(w)}]\n")


def read_drec(path):
    """Read a .drec file -> (header dict, timestamps_us int64 array, words uint32, stats)."""
    stats = Counter()
    ts, ws = [], []
    try:
        fh = open(path)
    except OSError as e:
        raise ConfigError(path, None, f"cannot read: {e.strerror}") from None
    with fh:
        first = fh.readline()
        try:
            hdr = json.loads(first)
        except json.JSONDecodeError:
            raise ConfigError(path, "header", "line 1 is not a JSON header") from None
        if not isinstance(hdr, dict) or hdr.get("format") != "darkroom-words":
            raise ConfigError(path, "format", "not a darkroom-words recording")
        if hdr.get("version") != 1:
            raise ConfigError(path, "version", f"unsupported version {hdr.get('version')!r}")
        for line in fh:
            if not line.strip():
                continue
            try:
                v = json.loads(line)
            except json.JSONDecodeError:
                stats["bad_json"] += 1
                continue
            if (not isinstance(v, list) or len(v) != 2
                    or not all(isinstance(x, int) and not isinstance(x, bool) for x in v)):
                stats["bad_fields"] += 1
                continue
            if not (0 <= v[1] <= 0xFFFFFFFF) or v[0] < 0:
                stats["word_range"] += 1
                continue
            ts.append(v[0])
            ws.append(v[1])
    return hdr, np.array(ts, dtype=np.int64), np.array(ws, dtype=np.uint32), stats
