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
