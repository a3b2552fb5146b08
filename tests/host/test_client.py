"""The PC library against the behavioural MN model (running in real time in a thread)."""
import json
import random
import socket
import threading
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


# ---- SDO gateway --------------------------------------------------------------------------

from software.host.client import SDO_ABORTS, sdo_request  # noqa: E402
from software.host import mnmodel  # noqa: E402
from software.powerlink import od as OD  # noqa: E402


def _default(index, sub):
    return next(s.default for o, s in OD.entries() if (o.index, s.sub) == (index, sub))


def test_sdo_read_identity_and_write_read_back(mn, client):
    assert client.sdo_read(1, 0x1018, 1) == _default(0x1018, 1)
    assert client.sdo_read(2, 0x1018, 2) == _default(0x1018, 2)
    assert client.sdo_read(2, 0x1018, 4) == 2                     # $NODEID
    client.sdo_write(2, 0x1C14, 0, 40_000_000)
    assert client.sdo_read(2, 0x1C14, 0) == 40_000_000
    client.sdo_write(1, 0x1F98, 7, 0xAB, width=1)
    assert client.sdo_read(1, 0x1F98, 7) == 0xAB
    client.sdo_write(1, 0x1600, 3, -1, width=8)                   # two's complement
    assert client.sdo_read(1, 0x1600, 3) == 2 ** 64 - 1
    assert client.sdo_read(1, 0x1600, 3, signed=True) == -1
    assert client.sdo_read(1, 0x1018, 2, signed=True) == _default(0x1018, 2)   # sign bit 0
    assert not client.dropped and mn.sdo_done == {"ok": 11}


@pytest.mark.parametrize("call, code", [
    (lambda c: c.sdo_read(1, 0x2000, 0), 0x06020000),
    (lambda c: c.sdo_read(1, 0x1018, 9), 0x06090011),
    (lambda c: c.sdo_write(1, 0x1018, 1, 5), 0x06010002),
    (lambda c: c.sdo_write(1, 0x6104, 1, 5, width=2), 0x06010002),
    (lambda c: c.sdo_write(1, 0x1006, 0, 5, width=2), 0x06070010),
])
def test_sdo_aborts_name_the_code_and_its_meaning(client, call, code):
    with pytest.raises(HostError) as e:
        call(client)
    msg = str(e.value)
    assert f"0x{code:08x} ({SDO_ABORTS[code]})" in msg and "CN 1" in msg, msg


def test_sdo_abort_meanings_of_the_brief():
    assert "write-only" in SDO_ABORTS[0x06010001] and "read-only" in SDO_ABORTS[0x06010002]
    assert "does not exist" in SDO_ABORTS[0x06020000]
    assert "sub-index does not exist" in SDO_ABORTS[0x06090011]
    assert "length" in SDO_ABORTS[0x06070010]


def test_sdo_busy_offline_timeout_and_no_answer(mn, client):
    mn.offline.add(2)
    with pytest.raises(HostError, match="offline: CN 2 is not in the MN's cycle"):
        client.sdo_read(2, 0x1018, 1)
    mn.offline.clear()
    mn.sdo_silent.add(1)
    with pytest.raises(HostError, match="timeout: the CN did not answer"):
        client.sdo_read(1, 0x1018, 1)
    # a transfer of another client is running (the silent CN's: SDO_TIMEOUT_CYCLES): busy
    with Client("127.0.0.1", mn.address[1]) as other:
        errors = []

        def first():
            try:
                other.sdo_read(1, 0x1018, 1)
            except HostError as e:
                errors.append(str(e))
        t = threading.Thread(target=first)
        t.start()
        assert _until(lambda: 1 in mn._sdo, 2.0)
        with pytest.raises(HostError, match="busy: another SDO transfer to CN 1"):
            client.sdo_read(1, 0x1018, 1)
        t.join()
        assert len(errors) == 1 and "timeout" in errors[0]
    mn.sdo_silent.clear()
    t0 = time.monotonic()       # node 3 is not one of the model's CNs: rejected, no answer
    with pytest.raises(HostError, match=r"no result within 0.3 s .*rejected.*`pl host`"):
        client.sdo_read(3, 0x1018, 1, timeout=0.3)
    assert 0.3 <= time.monotonic() - t0 < 3.0
    assert mn.sdo_rejects == {"sdo_node": 1}


@pytest.mark.parametrize("call, bad", [
    (lambda c: c.sdo_read(0, 0x1018, 1), "node 0"),
    (lambda c: c.sdo_read(240, 0x1018, 1), "node 240"),
    (lambda c: c.sdo_read(1, 0x10000, 1), "index 65536"),
    (lambda c: c.sdo_read(1, -1, 1), "index -1"),
    (lambda c: c.sdo_read(1, 0x1018, 256), "sub 256"),
    (lambda c: c.sdo_read(1, "0x1018", 1), "index '0x1018'"),
    (lambda c: c.sdo_read(1, 0x1018, 1, timeout=0), "timeout 0"),
    (lambda c: c.sdo_write(1, 0x1006, 0, 1, width=3), "width 3"),
    (lambda c: c.sdo_write(1, 0x1006, 0, 1, width=0), "width 0"),
    (lambda c: c.sdo_write(1, 0x1006, 0, 256, width=1), "value (width 1) 256"),
    (lambda c: c.sdo_write(1, 0x1006, 0, -129, width=1), "value (width 1) -129"),
    (lambda c: c.sdo_write(1, 0x1006, 0, 2 ** 32, width=4), f"value (width 4) {2 ** 32}"),
    (lambda c: c.sdo_write(1, 0x1006, 0, 1.5), "value (width 4) 1.5"),
    (lambda c: c.sdo_write(1, 0x6000, 1, 5), "index 0x6000: a motor object"),
    (lambda c: c.sdo_write(1, 0x6001, 1, 0, width=1), "index 0x6001: a motor object"),
])
def test_sdo_bad_arguments_are_never_sent(mn, client, call, bad):
    sent = []
    real = client.sock.sendto
    client.sock = _Spy(client.sock, sent)
    try:
        with pytest.raises(ValueError) as e:
            call(client)
    finally:
        client.sock = real.__self__
    assert bad in str(e.value) and not sent
    assert not mn.sdo_rejects


class _Spy:
    def __init__(self, sock, sent):
        self._sock, self._sent = sock, sent

    def sendto(self, data, addr):
        self._sent.append(data)
        return self._sock.sendto(data, addr)

    def __getattr__(self, name):
        return getattr(self._sock, name)


def test_sdo_request_takes_exactly_the_contracts_rules():
    rng = random.Random(3)
    for _ in range(3000):
        op, width = rng.randrange(2), rng.choice(P.SDO_WIDTHS)
        args = (op, rng.randint(1, 239), rng.randrange(0x10000), rng.randrange(256),
                rng.randint(-2 ** (8 * width - 1), 2 ** (8 * width) - 1) if op else 0,
                width if op else 0)
        try:
            r = sdo_request(*args)
        except ValueError:
            assert op == 1 and args[2] in P.SDO_MOTOR_OBJECTS
            continue
        assert P.parse_sdo_request(P.pack_sdo_request(r)) == r


def test_sdo_results_with_unknown_tags_are_counted_and_dropped(mn, client):
    client.sdo_read(1, 0x1018, 1)            # a result it waited for: not a drop
    assert not client.dropped
    port = client.sock.getsockname()[1]
    forged = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        for tag in (1, 2, 3):
            forged.sendto(P.pack_sdo_result(P.SdoResult(0, 1, 0, tag, 0x1018, 1, 4, 0, 9)),
                          ("127.0.0.1", port))
        forged.sendto(b"RBYR\x01short", ("127.0.0.1", port))
        assert client.sdo_read(2, 0x1018, 4) == 2            # the forged ones are not taken
        client.start_keepalive()
        client.wait_ack(client.keepalive())
        assert _until(lambda: client.recv(0.1) and client.dropped["sdo_tag"] == 3, 3.0)
    finally:
        forged.close()
    assert client.dropped == {"sdo_tag": 3, "sdo_length": 1}


def test_sdo_results_of_a_timed_out_call_arriving_late_are_dropped(mn, client):
    mn.sdo_silent.add(1)        # the answer (timeout status) comes after SDO_TIMEOUT_CYCLES
    with pytest.raises(HostError, match="no result within"):
        client.sdo_read(1, 0x1018, 1, timeout=0.005)
    assert _until(lambda: (client.sdo_read(2, 0x1018, 1, timeout=0.2) is not None
                           and client.dropped["sdo_tag"] == 1), 3.0)


def test_feedback_keeps_flowing_during_sdo_calls(mn, client):
    client.start_keepalive()
    client.wait_ack(client.keepalive())
    got, stop = [], threading.Event()

    def loop():
        while not stop.is_set():
            s = client.recv(0.5)
            if s is not None:
                got.append(s)
    t = threading.Thread(target=loop)
    t.start()
    try:
        t0 = time.monotonic()
        for k in range(40):              # from this thread while the other reads feedback
            client.sdo_write(1, 0x1006, 0, k)
            assert client.sdo_read(1, 0x1006, 0) == k
        took = time.monotonic() - t0
    finally:
        stop.set()
        t.join()
    cycles = [s.feedback.cycle for s in got]
    # a loaded machine drops model cycles: not every ms has its feedback
    assert len(got) > 0.2 * took * 1000 and cycles == sorted(cycles)
    assert not client.dropped, client.dropped
    # single thread: feedback that arrived during an SDO call is kept for recv()
    n = client.received
    for _ in range(5):
        client.sdo_read(2, 0x1018, 4)
    first = client.recv(0.5)
    assert first is not None and client.received == n + 1
    assert all(s.feedback.cycle > first.feedback.cycle for s in client.stream(duration=0.05))
