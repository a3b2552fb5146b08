"""frames.py: PDO layout = pl_defs.h, builders vs parse, wire-time arithmetic."""
import re
from pathlib import Path

import pytest

from cores.powerlink import frames

DEFS = Path(__file__).resolve().parents[2] / "software" / "firmware" / "pl_defs.h"


def c_defines():
    """#define NAME value (integers, or products of earlier names) from pl_defs.h."""
    env = {}
    for name, expr in re.findall(r"^#define\s+(\w+)\s+([^/\n]+)", DEFS.read_text(), re.M):
        expr = expr.strip().rstrip("u")
        if re.fullmatch(r"[\w\s()*x]+", expr):
            try:
                env[name] = eval(expr, {}, dict(env))
            except NameError:
                pass
    for name, val in re.findall(r"\b(\w+)\s*=\s*(0x[0-9A-Fa-f]+|\d+)", DEFS.read_text()):
        env.setdefault(name, int(val, 0))
    return env


def test_pdo_layout_matches_firmware():
    d = c_defines()
    assert d["PL_MOTORS"] == frames.MOTORS
    assert d["PREQ_MOTOR_BYTES"] == frames.PREQ_MOTOR_BYTES
    assert d["PRES_MOTOR_BYTES"] == frames.PRES_MOTOR_BYTES
    assert d["PREQ_PAYLOAD"] == frames.PREQ_PAYLOAD
    assert d["PRES_PAYLOAD"] == frames.PRES_PAYLOAD
    assert d["PL_ETHERTYPE"] == frames.ETHERTYPE and d["PL_MIN_FRAME"] == frames.MIN_FRAME
    for n in ("MT_SOC", "MT_PREQ", "MT_PRES", "MT_SOA", "FL_RD", "PL_EPL_VERSION"):
        assert d[n] == getattr(frames, n.removeprefix("PL_")), n
    assert d["PL_NODE_MN"] == frames.NODE_MN and d["ST_OPERATIONAL"] == frames.ST_OPERATIONAL


def test_build_parse_roundtrip():
    mn = frames.node_mac(240)
    sp = [(-5 - m, m % 4) for m in range(12)]
    p = frames.parse(frames.preq(mn, 7, frames.pack_setpoints(sp)))
    assert (p["mtyp"], p["dst"], p["src"], p["flags"], p["size"]) == (3, 7, 240, 1, 60)
    assert frames.unpack_setpoints(p["payload"]) == sp
    fb = [(-(2**31), -32768, 32767, -1, 0xFFFF)] * 12
    p = frames.parse(frames.pres(7, frames.pack_feedback(fb)))
    assert frames.unpack_feedback(p["payload"]) == fb and p["dst_mac"] == frames.MAC_PRES
    f = frames.with_fcs(frames.soa(mn))
    assert len(f) == 64 and frames.check_fcs(f)
    assert not frames.check_fcs(f[:-1] + bytes([f[-1] ^ 1]))


def test_wire_time():
    assert frames.wire_time_ns(36) == 6720          # powerlink.md: 6.72 us minimum frame
    assert frames.wire_time_ns(1514) == 123040      # full-MTU async frame ~123 us
    # 5 CNs x 12 motors, back to back, no hub: 138.04 - 10 x 0.46 us
    assert frames.min_cycle_us(5) == pytest.approx(133.44)
    assert frames.min_cycle_us(5, hub_delay_ns=460) == pytest.approx(138.04)
    # the async slot: a 314-byte frame (27.04 us), or a CN answer 50 us after the SoA plus
    # the CN's gate guard (27.04 + 2 us) when that is longer; a full MTU frame is longer
    assert frames.CN_ASYNC_GUARD_NS == 29040
    assert frames.min_cycle_us(5, async_bytes=314) == pytest.approx(133.44 + 27.04)
    assert frames.min_cycle_us(5, async_bytes=314, async_response_ns=50000) == \
        pytest.approx(133.44 + 79.04)
    assert frames.min_cycle_us(5, async_bytes=1514, async_response_ns=50000) == \
        pytest.approx(133.44 + 123.04)
    with pytest.raises(ValueError, match="1515"):
        frames.wire_time_ns(1515)
