"""The PC library against the behavioural MN model (running in real time in a thread)."""
import json
import random
import socket
import time

import pytest

from software.host import protocol as P
from software.host.client import (Client, HostError, Recorder, Sample, entry, mode_number,
                                  read_record)
from software.host.mnmodel import MNModel


@pytest.fixture
def mn():
    with MNModel(port=0, nodes=(1, 2), period_s=0.001, tau_s=0.005) as m:
        yield m


@pytest.fixture
def client(mn):
    with Client("127.0.0.1", mn.address[1]) as c:
        yield c


@pytest.mark.parametrize("args, bad", [
    ((0, 0, 0, 0), "node 0"), ((240, 0, 0, 0), "node 240"), ((1, 12, 0, 0), "motor 12"),
    ((1, -1, 0, 0), "motor -1"), ((1, 0, 4, 0), "mode 4"), ((1, 0, "speed", 0), "'speed'"),
    ((1, 0, 0, 2 ** 31), f"setpoint {2 ** 31}"), ((1, 0, 0, 1.5), "setpoint 1.5"),
    ((1, 0, 0, True), "setpoint True"), (("1", 0, 0, 0), "node '1'"),
])
def test_range_checks_name_the_bad_value(args, bad):
    with pytest.raises(ValueError, match=bad):
        entry(*args)


def test_modes_by_name_and_number():
    assert [mode_number(x) for x in ("position", "Velocity", "displacement", "pwm",
                                     "disable", 3, "255")] == [0, 1, 2, 3, 255, 3, 255]


def test_constructor_checks():
    with pytest.raises(ValueError, match="watchdog_ms 5"):
        Client("127.0.0.1", watchdog_ms=5)
    with pytest.raises(ValueError, match="port 0"):
        Client("127.0.0.1", 0)
    with pytest.raises(HostError, match="no.such.host"):
        Client("no.such.host.invalid")


def test_set_moves_the_motor(mn, client):
    client.start_keepalive()
    s = client.wait_ack(client.set(2, 7, "position", 1500))
    assert s.motors()[(2, 7)].setpoint == 1500
    for s in client.stream(duration=0.3):
        pass
    m = s.motors()[(2, 7)]
    assert abs(m.position - 1500) <= 1 and m.status & 1
    assert mn.state(2, 7)[:2] == (0, 1500)


def test_set_many_is_one_datagram(mn, client):
    client.wait_ack(client.set_many([(1, k, 0, 100 * k) for k in range(12)]
                                    + [P.Entry(2, 0, 1, -50)]))
    assert mn.accepted == 1
    assert [mn.state(1, k)[1] for k in range(12)] == [100 * k for k in range(12)]
    with pytest.raises(ValueError, match="97 motors"):
        client.set_many([(1, 0, 0, 0)] * 97)


def test_keepalive_holds_off_the_watchdog_and_stopping_it_trips(mn):
    with Client("127.0.0.1", mn.address[1], watchdog_ms=100) as c:
        c.start_keepalive()
        c.wait_ack(c.set(1, 1, 0, 300))
        time.sleep(0.3)
        assert not mn.safe and mn.state(1, 1)[0] == 0
        c.stop_keepalive()
        assert _until(lambda: mn.safe)
        assert mn.safe and mn.state(1, 1)[0] == P.MODE_DISABLE
        now = mn.counters()["cycle"]          # skip what queued up before the trip
        s = c.recv()
        while s is not None and s.feedback.cycle < now:
            s = c.recv()
        assert s.feedback.flags & P.FB_SAFE
    with pytest.raises(ValueError, match="interval"):
        Client("127.0.0.1", mn.address[1]).start_keepalive(0.5)


def test_stream_timestamps_and_callback(client):
    client.start_keepalive()
    client.wait_ack(client.keepalive())
    t0 = time.time()
    got = []
    n = client.stream(duration=0.2, callback=got.append)
    assert n == len(got) > 20          # 1 kHz: ~200, but the machine is shared
    assert all(t0 <= s.t_rx <= time.time() for s in got)
    assert all(a.t_rx <= b.t_rx for a, b in zip(got, got[1:]))
    cycles = [s.feedback.cycle for s in got]
    assert cycles == sorted(cycles)


def test_unreachable_mn_times_out_with_a_clear_message():
    free = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    free.bind(("127.0.0.1", 0))
    port = free.getsockname()[1]
    free.close()                     # nothing listens there now
    with Client("127.0.0.1", port) as c:
        with pytest.raises(HostError, match="no feedback from the MN at 127.0.0.1"):
            c.wait_ack(c.keepalive(), timeout=0.3)


def test_record_round_trip(tmp_path, client):
    client.start_keepalive()
    client.wait_ack(client.set(1, 2, 0, 77))
    path = tmp_path / "fb.jsonl"
    with Recorder(path) as rec:
        client.stream(duration=0.1, callback=rec.write)
    assert rec.count > 20
    head = json.loads(path.read_text().splitlines()[0])
    assert head["motor_fields"] == ["position", "velocity", "displacement", "current",
                                    "status", "setpoint"]
    back = list(read_record(path))
    assert len(back) == rec.count
    assert all(isinstance(s, Sample) and P.pack_feedback(s.feedback) for s in back)
    assert back[-1].motors()[(1, 2)].setpoint == 77


@pytest.mark.parametrize("text, msg", [("", "line 1"), ("{\"format\": \"x\"}\n", "line 1"),
                                       ('{"format": "roboy-host-feedback", "version": 2}\n',
                                        "version 2")])
def test_read_record_rejects_other_files(tmp_path, text, msg):
    p = tmp_path / "x.jsonl"
    p.write_text(text)
    with pytest.raises(ValueError, match=msg):
        list(read_record(p))


def test_read_record_names_the_bad_line(tmp_path, client):
    p = tmp_path / "x.jsonl"
    with Recorder(p):
        pass
    with open(p, "a") as f:
        f.write('{"t_rx": 1}\n')
    with pytest.raises(ValueError, match=":2: not a feedback record"):
        list(read_record(p))


def _until(pred, timeout=5.0):
    end = time.monotonic() + timeout
    while not pred() and time.monotonic() < end:
        time.sleep(0.01)
    return pred()


# ---- fuzz: the library's parsing never raises into the caller, never half-reads ----------

def _valid(rng):
    nodes = tuple(P.Node(n, 0xFD, 1, tuple(
        P.Motor(rng.randint(-2 ** 31, 2 ** 31 - 1), rng.randint(-2 ** 15, 2 ** 15 - 1), 0,
                rng.randint(-2 ** 15, 2 ** 15 - 1), rng.randint(0, 0xFFFF), rng.randint(0, 99))
        for _ in range(rng.randint(0, 12)))) for n in range(1, rng.randint(1, 7) + 1))
    return P.pack_feedback(P.Feedback(rng.randint(0, 1), 0, 1, rng.randint(0, 2 ** 32 - 1),
                                      rng.randint(0, 2 ** 32 - 1), rng.randint(0, 2 ** 64 - 1),
                                      0, nodes))


def _mutate(rng, d):
    d = bytearray(d)
    op = rng.randrange(5)
    if op == 0 and d:                                  # flip bits
        for _ in range(rng.randint(1, 8)):
            d[rng.randrange(len(d))] ^= 1 << rng.randrange(8)
    elif op == 1:                                      # truncate
        d = d[:rng.randrange(len(d) + 1)]
    elif op == 2:                                      # extend
        d += bytes(rng.randrange(256) for _ in range(rng.randint(1, 40)))
    elif op == 3 and len(d) > 28:                      # a count field
        d[rng.choice([6, 7, 28])] = rng.randrange(256)
    else:                                              # random bytes
        d = bytearray(rng.randrange(256) for _ in range(rng.randint(0, 1500)))
    return bytes(d)


def test_fuzz_take_counts_or_returns_the_exact_datagram():
    rng = random.Random(15)
    c = Client("127.0.0.1", 9)
    try:
        taken = 0
        for i in range(6000):
            d = _valid(rng)
            if i % 5:
                d = _mutate(rng, d)
            s = c.take(d)
            if s is None:
                continue
            taken += 1
            # never half-read: packing what was read gives the datagram back, byte for byte
            # (but the 3 reserved header bytes, which parse_feedback ignores)
            assert P.pack_feedback(s.feedback) == d[:29] + b"\0\0\0" + d[32:]
        assert taken >= 1200 and sum(c.dropped.values()) + taken == 6000
        assert set(c.dropped) <= {"short", "magic", "version", "length"}
    finally:
        c.close()


def test_fuzz_over_the_socket_never_breaks_the_stream(client):
    """Garbage sent to the client's socket from the MN's address is dropped and counted
    while the model's real feedback keeps coming."""
    rng = random.Random(1)
    client.start_keepalive()
    client.wait_ack(client.keepalive())
    junk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        for _ in range(300):
            junk.sendto(_mutate(rng, _valid(rng))[:1400] or b"x", client.sock.getsockname()
                        if client.sock.getsockname()[0] != "0.0.0.0"
                        else ("127.0.0.1", client.sock.getsockname()[1]))
        got = list(client.stream(duration=0.2))
    finally:
        junk.close()
    assert len(got) > 20 and sum(client.dropped.values()) > 100
