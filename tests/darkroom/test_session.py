"""The host half of `make sim` without the simulator: the OOTX UART bridge's byte stream
(frames built here from cores/lighthouse/uart.py's documented layout), snapshot datagrams as
the ESP8266 bridge sends them (the latest word of every sensor after each sweep, modelled here
from the virtual lighthouse's exact hits), and the LiveSession that gets nothing else."""
import struct
import zlib

import numpy as np
import pytest

from sim.lighthouse.ootx import encode_payload
from sim.lighthouse.vlh import generate
from sim.scene import DEFAULT_SCENE, load_scene
from software.darkroom.inputs import HEADER, MAGIC, SNAPSHOT, PacketParser, SensorMap, WordDecoder
from software.darkroom.ootx import UartFrameParser
from software.darkroom.session import LiveSession

CLK = 50_000_000


def uart_frame(station, payload, crc=None):
    crc = zlib.crc32(payload) if crc is None else crc
    return b"\xA5\x5A" + bytes([station]) + struct.pack(">H", len(payload)) + payload + \
        struct.pack(">I", crc)


def test_uart_frames_parsed_resynchronised_and_bad_ones_counted():
    pa = encode_payload(id=0x0AA54F65, fw_version=0x6D06, mode=0, phase0=0.05)
    pb = encode_payload(id=0xF77E21F3, fw_version=0x6D06, mode=1)
    stream = (b"\x00\xA5junk" + uart_frame(0, pa, crc=1) + uart_frame(1, pb)
              + uart_frame(2, pa) + uart_frame(0, pa))
    p = UartFrameParser()
    got = []
    for i in range(0, len(stream), 7):          # any split across reads
        got += p.feed(stream[i:i + 7])
    assert [(s, i.id) for s, i in got] == [(1, 0xF77E21F3), (0, 0x0AA54F65)]
    assert abs(got[1][1].cal.phase[0] - 0.05) < 1e-4
    assert p.stats["crc_error"] == 1 and p.stats["bad_header"] == 1


def _snapshots(truth, n, t_end=None):
    """DRT1 snapshot datagrams: after each sweep (at the next sweep's sync) every sensor's
    latest word, stamped with that send time."""
    latest = np.zeros(n, np.uint32)
    refs = sorted({h["ref"] for h in truth["hits"]})
    by_ref = {}
    for h in truth["hits"]:
        by_ref.setdefault(h["ref"], []).append(h)
    out, seq = [], 0
    for r, nxt in zip(refs, refs[1:]):
        for h in by_ref[r]:
            latest[h["sensor"]] = (h["station"] << 31 | h["axis"] << 30 | 1 << 29
                                   | h["sensor"] << 19 | h["angle"])
        t_us = int(nxt / CLK * 1e6)
        body = np.empty((n, 2), "<u4")
        body[:, 0], body[:, 1] = t_us, latest
        out.append((nxt / CLK, HEADER.pack(MAGIC, seq, n, SNAPSHOT) + body.tobytes()))
        seq += 1
    return out


def test_snapshot_repeats_dropped_and_words_dated_back_to_their_sweep():
    scene = load_scene(DEFAULT_SCENE)
    _, truth = generate(scene.vlh, 0.2, clk_hz=CLK)
    p = PacketParser()
    times = {}
    for _, d in _snapshots(truth, 8):
        t, w = p.parse(d, 0.0)
        for tt, ww in zip(t, w):
            times.setdefault(int(ww), []).append(tt)
    assert p.stats["snapshot_repeat"] > 0
    # every word's time is its hit's true time within the A/B sync offset (0.42 ms); a
    # static object repeats a word one cycle later, so each hit has one of its word's times
    checked = 0
    for h in truth["hits"][:-16]:          # the last sweeps have no burst after them yet
        w = h["station"] << 31 | h["axis"] << 30 | 1 << 29 | h["sensor"] << 19 | h["angle"]
        assert min(abs(t - h["t"]) for t in times[w]) < 0.5e-3
        checked += 1
    assert checked > 50
    assert PacketParser().parse(HEADER.pack(MAGIC, 0, 0, 2), 0.0) is None


@pytest.mark.parametrize("corrupt_first", [False, True])
def test_live_session_calibrates_locates_and_tracks(corrupt_first):
    scene = load_scene(DEFAULT_SCENE)
    _, truth = generate(scene.vlh, scene.duration_s, clk_hz=CLK)
    s = LiveSession(scene.obj)
    dec = WordDecoder(SensorMap.from_objects([scene.obj]))
    parser = PacketParser()
    ootx_at = {0: 3.1, 1: 3.15}       # when the UART bridge would have sent the frames
    errs = []
    for t_send, d in _snapshots(truth, 8):
        for st, t in list(ootx_at.items()):
            if t_send >= t:
                pay = encode_payload(**scene.vlh.stations[st].ootx)
                s.feed_ootx((uart_frame(st, pay, crc=0) if corrupt_first else b"")
                            + uart_frame(st, pay))
                del ootx_at[st]
        r = parser.parse(d, 0.0)
        for p in s.feed(t_send, dec.decode(*r)):
            R, pt = scene.pose(p.t)
            errs.append((p.t, np.linalg.norm(p.pose.t - pt) * 1e3))
    assert s.ootx.stats["crc_error"] == (2 if corrupt_first else 0)
    assert {k: v.id for k, v in s.cal.items()} == scene.ootx_ids
    assert s.located_at is not None and s.located_at < scene.rest_until_s
    e = np.array(errs)
    moving = e[e[:, 0] > scene.rest_until_s, 1]
    assert len(moving) > 20
    assert np.sqrt(np.mean(e[:, 1] ** 2)) < 2.0, (e[:, 1].max(), np.sqrt(np.mean(moving ** 2)))
