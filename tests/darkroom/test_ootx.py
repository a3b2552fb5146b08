import numpy as np

from software.darkroom.ootx import OotxDecoder, build_payload, frame_bits, parse_payload
from software.darkroom.scenarios import CAL_B


def test_payload_roundtrip_float16():
    info = parse_payload(build_payload(0xF77E21F3, 1, CAL_B))
    assert info.id == 0xF77E21F3 and info.mode == 1 and info.fw_version == 0x6D06
    # CAL_B holds float16-exact values (as transmitted), so they survive unchanged
    assert info.cal == CAL_B


def test_decoder_frames_and_errors():
    bits = frame_bits(build_payload(0x0AA54F65, 0, CAL_B))
    d = OotxDecoder()
    got = [d.push(b) for b in [1, 0, 1] + bits]
    frames = [g for g in got if g is not None]
    assert len(frames) == 1 and frames[0].id == 0x0AA54F65
    bad = list(bits)
    bad[18 + 40] ^= 1  # a payload bit (not a stuffing bit)
    assert not any(d.push(b) for b in bad)
    assert d.stats["crc_error"] == 1
    lost = list(bits)
    lost[18 + 16] = 0  # first stuffing bit must be 1
    assert not any(d.push(b) for b in lost)
    assert d.stats["framing_lost"] == 1
    # recovers on the next good frame
    assert [g for g in (d.push(b) for b in bits) if g][0].cal == CAL_B
