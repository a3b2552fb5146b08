import gzip
import struct

import numpy as np
import pytest

from software.darkroom import words as W
from software.darkroom.errors import ConfigError
from software.darkroom.inputs import (PacketParser, SensorMap, SocWordReader, UdpReceiver, WordDecoder,
                                      pack_plain, pack_timestamped, read_drec, write_drec)
from software.darkroom.recfile import read_libsurvive_config, read_recording

SMAP = SensorMap({i: ("obj", i) for i in range(8)})


def _words(n=8):
    return W.encode(np.arange(n) * 1000 + 100000, np.arange(n), axis=np.arange(n) % 2, station=0)


def test_bad_word_does_not_shift_the_others():
    w = _words()
    w[3] = W.encode(100000, 3, 0, 0, valid=0)   # invalid flag
    w[5] = W.encode(1000, 5, 0, 0)              # outside the valid window
    dec = WordDecoder(SMAP)
    out = dec.decode(np.zeros(8), w)
    assert [s[2] for s in out] == [0, 1, 2, 4, 6, 7]
    for s in out:  # every surviving word keeps its own sensor's ticks
        assert s[5] == pytest.approx(W.ticks_to_angle(s[2] * 1000 + 100000))
    assert dec.stats["invalid_flag"] == 1 and dec.stats["ticks_out_of_window"] == 1


def test_unknown_sensor_counted():
    dec = WordDecoder(SensorMap({0: ("obj", 0)}))
    out = dec.decode(np.zeros(2), W.encode([100000, 100000], [0, 9], 0, 0))
    assert len(out) == 1 and dec.stats["unknown_sensor"] == 1


def test_packet_formats_and_reasons():
    p = PacketParser()
    t, w = p.parse(pack_plain(_words()), 5.0)
    assert len(w) == 8 and np.all(t == 5.0)
    t, w = p.parse(pack_timestamped(7, [10, 20, 30], _words(3)), 0.0)
    np.testing.assert_allclose(t, [10e-6, 20e-6, 30e-6])
    np.testing.assert_array_equal(w, _words(3))
    assert p.parse(b"\0" * 31, 0) is None                      # not 32 bytes: no DRT1 magic
    assert p.parse(b"XXXX" + b"\0" * 16, 0) is None            # bad magic
    assert p.parse(pack_timestamped(8, [1], _words(1))[:-2], 0) is None   # truncated
    assert p.parse(pack_timestamped(11, [1], _words(1)), 0) is not None   # 8 (dropped), 9, 10 lost
    assert p.parse(pack_timestamped(11, [1], _words(1)), 0) is None       # repeat
    assert (p.stats["bad_length"], p.stats["bad_magic"], p.stats["seq_gap"], p.stats["seq_repeat"]) == (1, 2, 3, 1)


def test_timestamp_wrap():
    p = PacketParser()
    t1, _ = p.parse(pack_timestamped(0, [0xFFFFFFF0], _words(1)), 0)
    t2, _ = p.parse(pack_timestamped(1, [0x10], _words(1)), 0)
    assert t2[0] - t1[0] == pytest.approx(0x20 * 1e-6)


def test_udp_loopback():
    import socket
    rx = UdpReceiver(WordDecoder(SMAP), "127.0.0.1", 0)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        tx.sendto(pack_timestamped(0, np.arange(8), _words()), ("127.0.0.1", rx.port))
        tx.sendto(b"garbage", ("127.0.0.1", rx.port))
        got = []
        for _ in range(20):
            got += rx.poll(0.05)
            if len(got) >= 8 and rx.parser.stats["bad_length"]:
                break
        assert [s[2] for s in got] == list(range(8))
        assert rx.parser.stats["bad_length"] == 1
    finally:
        tx.close()
        rx.close()


def test_soc_reader():
    pairs = list(zip(range(0, 80, 10), _words().tolist())) + [(90, 0)]
    dec = WordDecoder(SMAP)
    out = list(SocWordReader(pairs, dec).samples(chunk=3))
    assert len(out) == 8 and dec.stats["invalid_flag"] == 1
    assert out[2][0] == pytest.approx(20e-6)


def test_drec_roundtrip_and_malformed(tmp_path):
    f = tmp_path / "a.drec"
    write_drec(f, [1, 2, 3], _words(3))
    with open(f, "a") as fh:
        fh.write("not json\n[1]\n[1, 99999999999]\n[4, 5]\n")
    hdr, t, w, stats = read_drec(f)
    assert hdr["clock_hz"] == 50_000_000
    np.testing.assert_array_equal(t, [1, 2, 3, 4])
    np.testing.assert_array_equal(w[:3], _words(3))
    assert dict(stats) == {"bad_json": 1, "bad_fields": 1, "word_range": 1}
    (tmp_path / "b.drec").write_text('{"format": "other"}\n')
    with pytest.raises(ConfigError, match="format"):
        read_drec(tmp_path / "b.drec")


def test_libsurvive_rec_malformed_lines(tmp_path):
    f = tmp_path / "x.rec.gz"
    lines = ["0.9 HMD A 0 1 3961475741 0.000005 -0.649587 0",
             "0.9 HMD A 1 1 3961475741 0.000005",              # too few fields
             "0.9 HMD A 2 1 39614x5741 0.000005 -0.64 0",       # bad number
             "0.9 HMD A 3 1 3961475741 0.000005 -0.64 7",       # bad lh
             "0.9 HMD CONFIG {bad json",
             "0.9 HMD A 4 0 3961475900 0.000005 0.1 1",
             "0.9 HMD FOO 1 2"]
    with gzip.open(f, "wt") as fh:
        fh.write("\n".join(lines) + "\n")
    r = read_recording(f)
    assert [a[2] for a in r.angles] == [0, 4]
    assert r.stats["bad:too_few_fields"] == 1 and r.stats["bad:bad_number"] == 1
    assert r.stats["bad:bad_lh"] == 1 and r.stats["bad:bad_json"] == 1 and r.stats["ignored:FOO"] == 1


def test_shared_recording_parses(session):
    st = session.recording.stats
    assert st["A"] == 16375 and not any(k.startswith("bad:") for k in st)
    assert {s.index: s.ootx_id for s in session.stations} == {0: 0x0AA54F65, 1: 0xF77E21F3}
    s = session.samples["HMD"]
    assert np.all(np.diff(s.t) >= 0)  # unwrapped device time is monotonic


def test_libsurvive_config_errors(tmp_path):
    f = tmp_path / "c.json"
    f.write_text('"lighthouse0":{\n"pose":["1","2"]\n}\n')
    from software.darkroom.recfile import stations_from_config
    with pytest.raises(ConfigError, match=r"lighthouse0\.pose"):
        stations_from_config(read_libsurvive_config(f), f)
