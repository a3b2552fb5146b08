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
