"""The behavioural MN model: the contract's rules, stepped cycle by cycle (no thread, no
timing), through a real UDP socket on 127.0.0.1."""
import socket

import pytest

from software.host import protocol as P
from software.host.mnmodel import MNModel


@pytest.fixture
def mn():
    m = MNModel(port=0, nodes=(1, 2, 3), period_s=0.001, tau_s=0.005)
    pc = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    pc.bind(("127.0.0.1", 0))
    pc.settimeout(1.0)
    yield m, pc
    pc.close()
    m.sock.close()


def send(m, pc, data):
    before = m.accepted + sum(m.rejects.values())
    pc.sendto(data, m.address)
    for _ in range(100):          # the datagram is on loopback: it is there at once
        m.step()
        if m.accepted + sum(m.rejects.values()) > before:
            break


def cmd(seq, entries=(), **kw):
    return P.pack_command(P.Command(seq, tuple(P.Entry(*e) for e in entries), **kw))


def feedback(pc):
    return P.parse_feedback(pc.recv(2048))


def test_position_follows_setpoint_and_feedback_goes_to_the_sender(mn):
    m, pc = mn
    send(m, pc, cmd(7, [(2, 4, 0, 1000)]))
    assert m.accepted == 1 and m.peer == pc.getsockname()
    for _ in range(50):
        m.step()
    fb = None
    while True:                      # the last datagram of the 50 cycles
        pc.settimeout(0.2)
        try:
            fb = feedback(pc)
        except socket.timeout:
            break
    assert fb.seq_ack == 7 and fb.flags == 0 and [n.node for n in fb.nodes] == [1, 2, 3]
    mot = fb.nodes[1].motors[4]
    assert mot.setpoint == 1000 and abs(mot.position - 1000) <= 1
    assert mot.status & 1 and (mot.status >> 4) & 3 == 0
    assert fb.nodes[0].motors[0].status & 1 == 0      # never commanded: disabled
    assert fb.time_ns == fb.cycle * 1_000_000


def test_velocity_mode_integrates(mn):
    m, pc = mn
    send(m, pc, cmd(1, [(1, 0, 1, 2000)]))
    for _ in range(99):
        m.step()
    assert m.state(1, 0)[2] == pytest.approx(2000 * 0.1, rel=0.05)


@pytest.mark.parametrize("data, reason", [
    (b"RBYC", "short"),
    (b"XXXX" + cmd(1)[4:], "magic"),
    (cmd(1)[:4] + b"\x02" + cmd(1)[5:], "version"),
    (cmd(1, [(1, 0, 0, 5)])[:-1], "length"),
    (cmd(1, [(9, 0, 0, 5)]), "node"),               # 9: not one of the model's CNs
    (cmd(1, [(1, 12, 0, 5)]), "motor"),
    (cmd(1, [(1, 0, 7, 5)]), "mode"),
    (cmd(1, watchdog_ms=5), "watchdog"),
    (b"\0" * (P.MAX_COMMAND + 1), "oversized"),
])
def test_rejects_counted_by_reason_and_harmless(mn, data, reason):
    m, pc = mn
    send(m, pc, data)
    assert dict(m.rejects) == {reason: 1} and m.accepted == 0 and m.peer is None
    assert all(mo.mode == P.MODE_DISABLE and mo.setpoint == 0 for mo in m.motors.values())


def test_whole_or_nothing_and_stale(mn):
    m, pc = mn
    send(m, pc, cmd(10, [(1, 0, 0, 5), (1, 1, 0, 6), (1, 99, 0, 7)]))   # one bad entry
    assert m.state(1, 0)[:2] == (P.MODE_DISABLE, 0) and m.rejects["motor"] == 1
    send(m, pc, cmd(10, [(1, 0, 0, 5)]))
    send(m, pc, cmd(10, [(1, 0, 0, 9)]))      # replayed seq
    send(m, pc, cmd(9, [(1, 0, 0, 9)]))       # reordered
    assert m.state(1, 0)[:2] == (0, 5) and m.rejects["stale"] == 2
    send(m, pc, cmd(10 + 2 ** 31 - 1, [(1, 0, 0, 8)]))   # the farthest still newer
    send(m, pc, cmd(2 ** 32 - 1, [(1, 0, 0, 8)]))
    send(m, pc, cmd(3, [(1, 0, 0, 9)]))                  # wraps: newer (RFC 1982)
    assert m.state(1, 0)[:2] == (0, 9) and m.accepted == 4
    fb = None
    pc.settimeout(0.2)
    try:
        while True:
            fb = feedback(pc)
    except socket.timeout:
        pass
    assert fb.rejected == 3


def test_watchdog_disables_commanded_motors_and_flags_safe(mn):
    m, pc = mn
    send(m, pc, cmd(100, [(3, 11, 0, 400)], watchdog_ms=20))
    for _ in range(19):
        m.step()
    assert not m.safe and m.state(3, 11)[0] == 0
    for _ in range(3):
        m.step()
    assert m.safe and m.state(3, 11)[0] == P.MODE_DISABLE
    pc.settimeout(0.2)
    last = None
    try:
        while True:
            last = feedback(pc)
    except socket.timeout:
        pass
    assert last.flags & P.FB_SAFE and last.nodes[2].motors[11].status & 0x04
    assert last.seq_ack == 100          # still the last accepted one
    send(m, pc, cmd(5, [(3, 11, 0, 400)]))     # any seq after the trip, as after boot
    assert not m.safe and m.state(3, 11)[0] == 0 and m.accepted == 2


def test_keepalive_holds_off_the_watchdog(mn):
    m, pc = mn
    send(m, pc, cmd(1, [(1, 1, 0, 10)], watchdog_ms=10))
    for seq in range(2, 12):
        pc.sendto(cmd(seq), m.address)
        for _ in range(8):
            m.step()
    assert not m.safe and m.accepted == 11


def test_feedback_every_and_parts():
    m = MNModel(port=0, nodes=tuple(range(1, 9)), period_s=0.001)
    pc = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    pc.bind(("127.0.0.1", 0))
    pc.settimeout(0.2)
    try:
        pc.sendto(cmd(1, feedback_every=4), m.address)
        for _ in range(12):
            m.step()
        got = []
        try:
            while True:
                got.append(feedback(pc))
        except socket.timeout:
            pass
        assert sorted({f.cycle for f in got}) == [4, 8, 12]
        # 8 nodes x 196 bytes do not fit 1472: two parts, whole nodes each
        assert {(f.part, f.parts) for f in got} == {(0, 2), (1, 2)}
        assert sorted(n.node for f in got if f.cycle == 8 for n in f.nodes) == list(range(1, 9))
    finally:
        pc.close()
        m.sock.close()


@pytest.mark.parametrize("kw", [{"nodes": ()}, {"nodes": (0,)}, {"nodes": (1, 1)},
                                {"nodes": tuple(range(1, 10))}, {"period_s": 0},
                                {"tau_s": -1}])
def test_bad_parameters_name_the_value(kw):
    with pytest.raises(ValueError, match=str(list(kw.values())[0]).replace("(", r"\(")
                       .replace(")", r"\)")):
        MNModel(port=0, **kw)


def test_port_in_use_raises():
    with MNModel(port=0) as m:
        with pytest.raises(OSError):
            MNModel(port=m.address[1])


# ---- SDO gateway --------------------------------------------------------------------------

from software.host import mnmodel  # noqa: E402
from software.powerlink import od as OD  # noqa: E402


def sdo(m, pc, op, node, index, sub, value=0, width=0, tag=1, cycles=50):
    """Send one request, step until its result (or ``cycles``); returns (SdoResult or None,
    cycles it took)."""
    pc.sendto(P.pack_sdo_request(P.SdoRequest(op, node, index, sub, tag, value, width)),
              m.address)
    for k in range(1, cycles + 1):
        m.step()
        got = sdo_results(pc)
        if got:
            return got[0], k
    return None, cycles


def sdo_results(pc):
    """The SDO results waiting on the PC's socket now (feedback skipped)."""
    out = []
    pc.settimeout(0)
    try:
        while True:
            d = pc.recv(2048)
            if d[:4] == P.SDR_MAGIC:
                out.append(P.parse_sdo_result(d))
    except BlockingIOError:
        pass
    finally:
        pc.settimeout(1.0)
    return out


def test_sdo_read_identity_is_od_default_and_takes_cycles(mn):
    m, pc = mn
    vendor = next(s for o, s in OD.entries() if (o.index, s.sub) == (0x1018, 1)).default
    product = next(s for o, s in OD.entries() if (o.index, s.sub) == (0x1018, 2)).default
    r, k = sdo(m, pc, 0, 2, 0x1018, 1, tag=77)
    assert r == P.SdoResult(0, 2, 0, 77, 0x1018, 1, 4, 0, vendor)
    assert k == mnmodel.SDO_CYCLES
    assert sdo(m, pc, 0, 2, 0x1018, 2)[0].value == product
    assert sdo(m, pc, 0, 3, 0x1018, 4)[0].value == 3             # SerialNo = $NODEID
    r = sdo(m, pc, 0, 1, 0x1F98, 8)[0]
    assert (r.width, r.abort, r.value) == (2, 0, 300)            # a U16: width 2
    assert sdo(m, pc, 0, 1, 0x1600, 0)[0].value == len(OD.DEFAULT_RPDO)


def test_sdo_write_and_read_back_per_cn(mn):
    m, pc = mn
    r, _ = sdo(m, pc, 1, 1, 0x1006, 0, 2500, 4, tag=5)
    assert (r.status, r.width, r.value) == (0, 0, 0)
    assert sdo(m, pc, 0, 1, 0x1006, 0)[0].value == 2500
    assert sdo(m, pc, 0, 2, 0x1006, 0)[0].value == 0             # another CN's own OD
    assert sdo(m, pc, 1, 1, 0x1600, 1, 2 ** 64 - 1, 8)[0].status == 0
    r = sdo(m, pc, 0, 1, 0x1600, 1)[0]
    assert (r.width, r.abort, r.value) == (8, 0, 2 ** 64 - 1)


@pytest.mark.parametrize("op, index, sub, value, width, abort", [
    (0, 0x2000, 0, 0, 0, mnmodel.ABORT_NO_OBJECT),
    (1, 0x2000, 0, 1, 4, mnmodel.ABORT_NO_OBJECT),
    (0, 0x1018, 5, 0, 0, mnmodel.ABORT_NO_SUBINDEX),
    (0, 0x6100, 13, 0, 0, mnmodel.ABORT_NO_SUBINDEX),
    (1, 0x1018, 1, 1, 4, mnmodel.ABORT_READ_ONLY),      # const
    (1, 0x1001, 0, 1, 1, mnmodel.ABORT_READ_ONLY),      # ro
    (1, 0x6100, 1, 1, 4, mnmodel.ABORT_READ_ONLY),      # a PRes motor object
    (1, 0x1006, 0, 1, 2, mnmodel.ABORT_LENGTH),         # a U32 written with 2 bytes
    (1, 0x1F98, 8, 1, 4, mnmodel.ABORT_LENGTH),         # a U16 written with 4
])
def test_sdo_aborts_with_ds301_codes(mn, op, index, sub, value, width, abort):
    m, pc = mn
    before = m.od[1][(0x1006, 0)][1]
    r, _ = sdo(m, pc, op, 1, index, sub, value, width)
    assert (r.status, r.abort, r.width, r.value) == (1, abort, 0, 0)
    assert m.od[1][(0x1006, 0)][1] == before


def test_sdo_motor_objects_are_the_models_motors(mn):
    m, pc = mn
    send(m, pc, cmd(1, [(2, 4, 0, -700)], watchdog_ms=1000))
    for _ in range(200):
        m.step()
    assert sdo(m, pc, 0, 2, 0x6000, 5)[0].value == 2 ** 32 - 700   # I32, two's complement
    assert sdo(m, pc, 0, 2, 0x6001, 5)[0].value == 0
    assert sdo(m, pc, 0, 2, 0x6001, 6)[0].value == P.MODE_DISABLE
    pos = sdo(m, pc, 0, 2, 0x6100, 5)[0]
    assert pos.width == 4 and pos.value - 2 ** 32 == round(m.state(2, 4)[2])
    status = sdo(m, pc, 0, 2, 0x6104, 5)[0].value
    assert status & mnmodel.ST_ENABLED
    assert sdo(m, pc, 0, 2, 0x6100, 0)[0].value == P.MOTORS           # NumberOfEntries


@pytest.mark.parametrize("req, reason", [
    (P.SdoRequest(0, 4, 0x1018, 1), "sdo_node"),                  # not one of the model's CNs
    (P.SdoRequest(1, 1, 0x6000, 1, value=5, width=4), "sdo_motor"),
    (P.SdoRequest(1, 1, 0x1006, 0, value=5, width=3), "sdo_width"),
    (P.SdoRequest(0, 1, 0x1006, 0, value=5), "sdo_width"),
    (P.SdoRequest(2, 1, 0x1006, 0), "sdo_op"),
])
def test_sdo_rejects_counted_and_unanswered(mn, req, reason):
    m, pc = mn
    r, _ = sdo(m, pc, req.op, req.node, req.index, req.sub, req.value, req.width, cycles=30)
    assert r is None
    assert m.sdo_rejects == {reason: 1} and not m.rejects
    pc.sendto(P.pack_sdo_request(P.SdoRequest(0, 1, 0x1018, 1))[:20], m.address)
    assert sdo(m, pc, 0, 1, 0x1018, 1, cycles=30)[0].status == 0
    assert m.sdo_rejects == {reason: 1, "sdo_length": 1}


def test_sdo_busy_offline_timeout(mn):
    m, pc = mn
    for tag in (1, 2):        # two requests to one CN in one cycle: the second is busy
        pc.sendto(P.pack_sdo_request(P.SdoRequest(0, 1, 0x1018, 1, tag)), m.address)
    other = P.pack_sdo_request(P.SdoRequest(0, 2, 0x1018, 1, 3))   # another CN is not busy
    pc.sendto(other, m.address)
    got = {}
    for _ in range(10):
        m.step()
        got.update((r.tag, r) for r in sdo_results(pc))
    assert P.SDO_STATUS[got[2].status] == "busy" and got[1].status == 0 and got[3].status == 0
    m.offline.add(3)
    r, k = sdo(m, pc, 0, 3, 0x1018, 1)
    assert P.SDO_STATUS[r.status] == "offline" and k == 1
    m.sdo_silent.add(2)
    r, k = sdo(m, pc, 1, 2, 0x1006, 0, 9, 4)
    assert P.SDO_STATUS[r.status] == "timeout" and k == mnmodel.SDO_TIMEOUT_CYCLES
    assert m.od[2][(0x1006, 0)][1] == 0
    assert m.sdo_done == {"ok": 2, "busy": 1, "offline": 1, "timeout": 1}
