"""The motor service's contract (software/host/protocol.py): the docs hold its generated
tables, the C header compiles, and the reference rules reject what they must."""
import re
import subprocess

import pytest

from software.host import protocol as p
from soc.base import REPO


def test_docs_hold_the_generated_tables():
    text = open(f"{REPO}/docs/host.md").read()
    blocks = re.findall(r"^<!-- protocol tables: .*do not edit -->\n(.*?)^<!-- end of protocol "
                        r"tables -->$", text, re.S | re.M)
    assert blocks == [p.md_tables()]
    assert text.count("| offset | field |") == 7          # no stray copy outside the block


def test_c_header_compiles_and_matches(tmp_path):
    h = tmp_path / "host_proto.h"
    h.write_text(p.c_header())
    src = tmp_path / "t.c"
    src.write_text('#include "host_proto.h"\n#include <stdio.h>\nint main(void){'
                   'printf("%d %d %d %d %u\\n", HOST_CMD_SIZE, HOST_ENTRY_SIZE, HOST_FB_SIZE,'
                   ' HOST_MOTOR_SIZE, HOST_CMD_MAGIC_WORD); return 0;}\n')
    exe = tmp_path / "t"
    subprocess.run(["gcc", "-Wall", "-Werror", "-include", "stdint.h", "-o", str(exe),
                    str(src)], check=True, cwd=tmp_path)
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()
    assert [int(x) for x in out] == [16, 8, 32, 16, int.from_bytes(b"RBYC", "little")]


def _cmd(**kw):
    base = dict(seq=7, entries=(p.Entry(1, 3, 0, -1234),), feedback_every=2, watchdog_ms=50)
    base.update(kw)
    return p.Command(**base)


def test_command_round_trip_bit_exact():
    d = p.pack_command(_cmd())
    assert d == (b"RBYC\x01\x01\x02\x00" + (7).to_bytes(4, "little") + (50).to_bytes(2, "little")
                 + b"\0\0" + bytes([1, 3, 0, 0]) + (-1234).to_bytes(4, "little", signed=True))
    assert p.parse_command(d, last_seq=6, nodes=[1]) == _cmd()


@pytest.mark.parametrize("mutate,reason", [
    (lambda d: d[:15], "short"),
    (lambda d: b"XBYC" + d[4:], "magic"),
    (lambda d: d[:4] + b"\x02" + d[5:], "version"),
    (lambda d: d + b"\0", "length"),
    (lambda d: d[:5] + b"\x02" + d[6:], "length"),
    (lambda d: d[:7] + b"\x01" + d[8:], "flags"),
    (lambda d: d[:14] + b"\x01\x00" + d[16:], "reserved"),
    (lambda d: d[:12] + b"\x05\x00" + d[14:], "watchdog"),
    (lambda d: d[:16] + b"\x02" + d[17:], "node"),
    (lambda d: d[:17] + b"\x0c" + d[18:], "motor"),
    (lambda d: d[:18] + b"\x04" + d[19:], "mode"),
    (lambda d: d[:19] + b"\x01" + d[20:], "reserved"),
    (lambda d: d + bytes(p.MAX_COMMAND), "oversized"),
])
def test_command_rejects(mutate, reason):
    with pytest.raises(p.Reject) as e:
        p.parse_command(mutate(p.pack_command(_cmd())), last_seq=None, nodes=[1])
    assert e.value.reason == reason


@pytest.mark.parametrize("seq,last,ok", [(8, 7, True), (7, 7, False), (6, 7, False),
                                         (0, 2 ** 32 - 1, True), (2 ** 31 + 7, 7, False),
                                         (2 ** 31 + 6, 7, True)])
def test_sequence_order_rfc1982(seq, last, ok):
    d = p.pack_command(_cmd(seq=seq))
    if ok:
        assert p.parse_command(d, last_seq=last, nodes=[1]).seq == seq
    else:
        with pytest.raises(p.Reject, match="stale"):
            p.parse_command(d, last_seq=last, nodes=[1])


def test_feedback_round_trip_and_truncations():
    fb = p.Feedback(p.FB_SAFE, 0, 1, 7, 1000, 400_000_000, 3, (
        p.Node(1, 0xFD, p.FB_NODE_PRES, tuple(p.Motor(i, -i, 2 * i, 3, 0x11, 100 + i)
                                              for i in range(12))),
        p.Node(2, 0x6D, 0, ())))
    d = p.pack_feedback(fb)
    assert len(d) == 32 + 4 + 12 * 16 + 4
    assert p.parse_feedback(d) == fb
    for n in range(len(d)):                      # every truncation is refused, none half-read
        with pytest.raises(p.Reject):
            p.parse_feedback(d[:n])
    with pytest.raises(p.Reject, match="length"):
        p.parse_feedback(d + b"\0")


# ---- SDO gateway datagrams ----------------------------------------------------------------

def _sdoq(**kw):
    base = dict(op=1, node=3, index=0x1006, sub=0, tag=0xA1B2C3D4, value=1000, width=4)
    base.update(kw)
    return p.SdoRequest(**base)


def test_sdo_request_bit_exact_and_round_trip():
    d = p.pack_sdo_request(_sdoq())
    assert d == (b"RBYS\x01\x01\x03\x04" + bytes.fromhex("d4c3b2a1") + b"\x06\x10\x00\x00"
                 + (1000).to_bytes(8, "little"))
    assert len(d) == p.SDO_REQUEST_S.size == 24
    assert p.parse_sdo_request(d, nodes=[3]) == _sdoq()
    read = _sdoq(op=0, value=0, width=0, index=0x6000, sub=12)   # motor objects: reads are fine
    assert p.parse_sdo_request(p.pack_sdo_request(read), nodes=[3]) == read
    w8 = _sdoq(width=8, value=2 ** 64 - 1)
    assert p.parse_sdo_request(p.pack_sdo_request(w8), nodes=[3]) == w8


def test_sdo_result_bit_exact_and_round_trip():
    r = p.SdoResult(op=0, node=2, status=1, tag=7, index=0x1018, sub=9, width=0,
                    abort=0x06090011, value=0)
    d = p.pack_sdo_result(r)
    assert d == (b"RBYR\x01\x00\x02\x01" + (7).to_bytes(4, "little") + b"\x18\x10\x09\x00"
                 + (0x06090011).to_bytes(4, "little") + bytes(8))
    assert len(d) == p.SDO_RESULT_S.size == 28
    assert p.parse_sdo_result(d) == r
    ok = p.SdoResult(0, 2, 0, 2 ** 32 - 1, 0x1018, 1, 4, 0, 0x52420001)
    assert p.parse_sdo_result(p.pack_sdo_result(ok)) == ok
    for n in range(len(d)):
        with pytest.raises(p.Reject):
            p.parse_sdo_result(d[:n])
    for bad, reason in ((d + b"\0", "length"), (b"RBYF" + d[4:], "magic"),
                        (d[:4] + b"\x02" + d[5:], "version"),
                        (d[:7] + bytes([len(p.SDO_STATUS)]) + d[8:], "length")):
        with pytest.raises(p.Reject) as e:
            p.parse_sdo_result(bad)
        assert e.value.reason == reason


def _set(d, at, raw):
    return d[:at] + raw + d[at + len(raw):]


@pytest.mark.parametrize("data, reason", [
    (p.pack_sdo_request(_sdoq())[:23], "sdo_length"),
    (p.pack_sdo_request(_sdoq()) + b"\0", "sdo_length"),
    (_set(p.pack_sdo_request(_sdoq()), 4, b"\x02"), "sdo_version"),
    (_set(p.pack_sdo_request(_sdoq()), 5, b"\x02"), "sdo_op"),
    (_set(p.pack_sdo_request(_sdoq()), 6, b"\x04"), "sdo_node"),            # not configured
    (_set(p.pack_sdo_request(_sdoq()), 6, b"\x00"), "sdo_node"),
    (p.pack_sdo_request(_sdoq(width=3)), "sdo_width"),
    (p.pack_sdo_request(_sdoq(width=0)), "sdo_width"),
    (p.pack_sdo_request(_sdoq(width=1, value=256)), "sdo_width"),            # beyond its bytes
    (p.pack_sdo_request(_sdoq(width=2, value=0x10000)), "sdo_width"),
    (p.pack_sdo_request(_sdoq(op=0, width=4, value=0)), "sdo_width"),        # a read says 0
    (p.pack_sdo_request(_sdoq(op=0, width=0, value=1)), "sdo_width"),
    (p.pack_sdo_request(_sdoq(index=0x6000, sub=1)), "sdo_motor"),
    (p.pack_sdo_request(_sdoq(index=0x6001, sub=1, width=1, value=0)), "sdo_motor"),
    (_set(p.pack_sdo_request(_sdoq()), 15, b"\x01"), "sdo_reserved"),
    (b"RBYC" + p.pack_sdo_request(_sdoq())[4:], "magic"),
])
def test_sdo_request_rejects(data, reason):
    with pytest.raises(p.Reject) as e:
        p.parse_sdo_request(data, nodes=[3])
    assert e.value.reason == reason


def test_every_sdo_reject_reason_is_tested():
    reasons = {r for _, r in test_sdo_request_rejects.pytestmark[0].args[1]}
    assert reasons >= set(p.SDO_REJECTS)
