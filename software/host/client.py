"""The PC library of the MN's motor service (datagrams: :mod:`.protocol`).

    with Client("192.168.2.50") as mn:          # COMMAND_PORT 5005
        mn.start_keepalive()                     # the host watchdog stays quiet while we run
        mn.set(1, 3, "position", 1000)
        for s in mn.stream(duration=1.0):        # Sample(t_rx, feedback) per datagram
            print(s.t_rx, s.feedback.cycle, s.motors()[(1, 3)].position)

One UDP socket sends the commands and receives the feedback: the MN sends feedback to the
address and port of the last accepted command. Datagrams that fail
:func:`.protocol.parse_feedback` are counted in ``dropped`` (by reason) and skipped, never
raised into the caller's loop.

Sequence numbers start from the wall clock in 10 us steps (mod 2**32) and count up by one
per datagram: a program restarted before the MN's watchdog tripped is still "newer" than the
one before it (which could not have sent more than 100000 datagrams a second).
"""
from __future__ import annotations

import json
import socket
import threading
import time
from collections import Counter
from dataclasses import dataclass

from . import protocol as P

MODE_NAMES = {**{v: k for k, v in P.MODES.items()}, "disable": P.MODE_DISABLE}
I32 = P.SETPOINT_RANGE
CN_IDS = (1, 239)                  # POWERLINK CN node ids
MOTOR_FIELDS = tuple(name for name, _, _ in P.FB_MOTOR)
RECORD_FORMAT = "roboy-host-feedback"


class HostError(Exception):
    """Something the user can fix (address, port, MN not answering): one clear message."""


def mode_number(mode):
    """A mode given as a number (0..3, 255) or a name (position, velocity, displacement, pwm,
    disable) -> its number; ValueError naming the bad value."""
    if isinstance(mode, str):
        key = mode.strip().lower()
        if key in MODE_NAMES:
            return MODE_NAMES[key]
        try:
            mode = int(key, 0)
        except ValueError:
            raise ValueError(f"mode {mode!r}: one of {', '.join(MODE_NAMES)} or "
                             f"{sorted(P.MODES) + [P.MODE_DISABLE]}") from None
    if isinstance(mode, bool) or not isinstance(mode, int) or \
            (mode not in P.MODES and mode != P.MODE_DISABLE):
        raise ValueError(f"mode {mode!r}: one of {', '.join(MODE_NAMES)} or "
                         f"{sorted(P.MODES) + [P.MODE_DISABLE]}")
    return mode


def _int_in(name, v, lo, hi):
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise ValueError(f"{name} {v!r}: an integer in {lo}..{hi}")
    return v


_MODE_SET = frozenset(P.MODES) | {P.MODE_DISABLE}


def entry(node, motor, mode, setpoint):
    """A checked :class:`.protocol.Entry` (ValueError naming the bad value)."""
    # fast path for the common case (plain ints in range): a 1 kHz loop over 60 motors calls
    # this 60000 times a second; anything else takes the checks that name the bad value
    if type(node) is int and type(motor) is int and type(mode) is int and \
            type(setpoint) is int and CN_IDS[0] <= node <= CN_IDS[1] and \
            0 <= motor < P.MOTORS and mode in _MODE_SET and I32[0] <= setpoint <= I32[1]:
        return P.Entry(node, motor, mode, setpoint)
    return P.Entry(_int_in("node", node, *CN_IDS), _int_in("motor", motor, 0, P.MOTORS - 1),
                   mode_number(mode), _int_in("setpoint", setpoint, *I32))


@dataclass(frozen=True)
class Sample:
    """One feedback datagram and when it arrived (``t_rx``: time.time(), s since the epoch)."""

    t_rx: float
    feedback: P.Feedback

    def motors(self):
        """{(node, motor): protocol.Motor} of this datagram."""
        return {(n.node, k): m for n in self.feedback.nodes for k, m in enumerate(n.motors)}


class Client:
    """Connection to one MN. ``host``/``port``: the MN's motor service; ``bind``: local
    (address, port) of the socket (port 0: any); ``watchdog_ms`` (10..10000) and
    ``feedback_every`` (1..255 cycles), if given, are sent with every datagram. ``sock``: an
    open UDP socket to use instead of a new one bound to ``bind`` (e.g. one opened inside a
    network namespace with sim.powerlink.netns.ns_socket); closed with the client."""

    def __init__(self, host, port=P.COMMAND_PORT, bind=("0.0.0.0", 0), watchdog_ms=None,
                 feedback_every=None, sock=None):
        _int_in("port", port, 1, 65535)
        if watchdog_ms is not None:
            _int_in("watchdog_ms", watchdog_ms, *P.WATCHDOG_RANGE)
        if feedback_every is not None:
            _int_in("feedback_every", feedback_every, 1, 255)
        try:
            self.mn = (socket.gethostbyname(host), port)
        except OSError as e:
            raise HostError(f"MN address {host!r}: {e.strerror or e}") from None
        self.watchdog_ms, self.feedback_every = watchdog_ms or 0, feedback_every or 0
        self.sock = sock or socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        try:
            if sock is None:
                self.sock.bind(bind)
        except OSError as e:
            self.sock.close()
            raise HostError(f"cannot bind {bind[0]}:{bind[1]}: {e.strerror or e}") from None
        self.dropped = Counter()          # feedback datagrams not taken, by reason
        self.received = 0
        self._seq = int(time.time() * 1e5) % 2 ** 32
        self._lock = threading.Lock()     # seq and sendto from the keep-alive thread too
        self._ka_stop = None

    # ---- commands --------------------------------------------------------------------------
    def send(self, entries=()):
        """Send one command datagram with ``entries`` (protocol.Entry); returns its seq."""
        with self._lock:
            self._seq = (self._seq + 1) % 2 ** 32 or 1   # 0 is the feedback's "none yet"
            data = P.pack_command(P.Command(self._seq, tuple(entries), self.feedback_every,
                                            self.watchdog_ms))
            try:
                self.sock.sendto(data, self.mn)
            except OSError as e:
                raise HostError(f"cannot send to MN {self.mn[0]}:{self.mn[1]}: "
                                f"{e.strerror or e}") from None
            return self._seq

    def set(self, node, motor, mode, setpoint):
        """One motor: node (CN id), motor 0..11, mode (name or number), setpoint (int32)."""
        return self.send([entry(node, motor, mode, setpoint)])

    def set_many(self, items):
        """Many motors in one datagram (taken whole or not at all by the MN): ``items`` of
        (node, motor, mode, setpoint) or protocol.Entry."""
        es = [i if isinstance(i, P.Entry) else entry(*i) for i in items]
        if len(es) > P.MAX_ENTRIES:
            raise ValueError(f"{len(es)} motors in one command: at most {P.MAX_ENTRIES}")
        return self.send(es)

    def keepalive(self):
        """A datagram without entries: holds off the host watchdog, moves no motor."""
        return self.send(())

    def start_keepalive(self, interval_s=None):
        """Send keep-alives from a thread every ``interval_s`` (default: a quarter of the
        watchdog) until :meth:`stop_keepalive` or :meth:`close`."""
        self.stop_keepalive()
        wd = (self.watchdog_ms or P.WATCHDOG_MS) / 1000
        interval = interval_s if interval_s is not None else wd / 4
        if not 0 < interval < wd:
            raise ValueError(f"keep-alive interval {interval} s: must be > 0 and below the "
                             f"watchdog ({wd} s)")
        stop = self._ka_stop = threading.Event()

        def run():
            while not stop.wait(interval):
                try:
                    self.keepalive()
                except HostError:
                    pass          # socket closed under us, or a transient send error
        threading.Thread(target=run, name="keepalive", daemon=True).start()

    def stop_keepalive(self):
        if self._ka_stop is not None:
            self._ka_stop.set()
            self._ka_stop = None

    # ---- feedback --------------------------------------------------------------------------
    def take(self, data, t_rx=None):
        """One received datagram -> Sample, or None (counted in ``dropped``)."""
        try:
            fb = P.parse_feedback(data)
        except P.Reject as r:
            self.dropped[r.reason] += 1
            return None
        self.received += 1
        return Sample(time.time() if t_rx is None else t_rx, fb)

    def recv(self, timeout=1.0):
        """The next valid feedback datagram, or None after ``timeout`` s."""
        end = time.monotonic() + timeout
        while True:
            left = end - time.monotonic()
            if left <= 0:
                return None
            try:
                self.sock.settimeout(left)
                data, addr = self.sock.recvfrom(65535)
            except socket.timeout:
                return None
            except ConnectionRefusedError:   # ICMP: nothing listens at the MN's port
                self.dropped["refused"] += 1
                continue
            except OSError as e:
                if self.sock.fileno() < 0:
                    return None
                raise HostError(f"receive: {e.strerror or e}") from None
            if addr[0] != self.mn[0]:
                self.dropped["sender"] += 1  # not our MN: never taken as its feedback
                continue
            s = self.take(data)
            if s is not None:
                return s

    def stream(self, duration=None, timeout=1.0, callback=None):
        """Yield Samples until ``duration`` s passed (None: forever); stops early when no
        feedback came for ``timeout`` s. With ``callback``, call it per Sample instead
        (returns the count)."""
        end = None if duration is None else time.monotonic() + duration
        gen = self._stream(end, timeout)
        if callback is None:
            return gen
        n = 0
        for s in gen:
            callback(s)
            n += 1
        return n

    def _stream(self, end, timeout):
        while end is None or time.monotonic() < end:
            left = timeout if end is None else min(timeout, max(end - time.monotonic(), 1e-3))
            s = self.recv(left)
            if s is None:
                if end is None or time.monotonic() < end - 1e-3:
                    return
                continue
            yield s

    def wait_ack(self, seq, timeout=1.0):
        """The first Sample whose seq_ack is ``seq`` (or newer); HostError after ``timeout`` s
        without one (MN unreachable, or the command rejected: see its ``rejected``)."""
        end = time.monotonic() + timeout
        last = None
        while time.monotonic() < end:
            s = self.recv(end - time.monotonic())
            if s is None:
                break
            last = s
            ack = s.feedback.seq_ack
            if ack == seq or P.seq_newer(ack, seq):
                return s
        if last is None:
            raise HostError(f"no feedback from the MN at {self.mn[0]}:{self.mn[1]} within "
                            f"{timeout} s (is it running? right address and port? a first "
                            f"command it rejected gets no feedback)")
        raise HostError(f"the MN at {self.mn[0]}:{self.mn[1]} did not accept command seq {seq}"
                        f" (its reject counter: {last.feedback.rejected})")

    def close(self):
        self.stop_keepalive()
        self.sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


# ---- record format ---------------------------------------------------------------------
# JSON lines. Line 1: {"format": RECORD_FORMAT, "version": 1, "motor_fields": MOTOR_FIELDS}.
# Every further line: one feedback datagram,
#   {"t_rx": s, "flags", "part", "parts", "seq_ack", "cycle", "time_ns", "rejected",
#    "nodes": [{"node", "nmt", "flags", "motors": [[<motor_fields in order>], ...]}, ...]}
# Every field of the datagram is kept, so read_record gives back the same Feedback.

def sample_to_json(s):
    fb = s.feedback
    return json.dumps({"t_rx": s.t_rx, "flags": fb.flags, "part": fb.part, "parts": fb.parts,
                       "seq_ack": fb.seq_ack, "cycle": fb.cycle, "time_ns": fb.time_ns,
                       "rejected": fb.rejected,
                       "nodes": [{"node": n.node, "nmt": n.nmt, "flags": n.flags,
                                  "motors": [[getattr(m, f) for f in MOTOR_FIELDS]
                                             for m in n.motors]} for n in fb.nodes]},
                      separators=(",", ":"))


class Recorder:
    """Writes Samples to ``path`` in the record format (a context manager)."""

    def __init__(self, path):
        self.f = open(path, "w")
        self.f.write(json.dumps({"format": RECORD_FORMAT, "version": 1,
                                 "motor_fields": list(MOTOR_FIELDS)}) + "\n")
        self.count = 0

    def write(self, s):
        self.f.write(sample_to_json(s) + "\n")
        self.count += 1

    def close(self):
        self.f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def read_record(path):
    """Yield the Samples of a record file; ValueError (with the line number) on a file that is
    not in the record format."""
    with open(path) as f:
        try:
            head = json.loads(f.readline())
        except ValueError:
            head = None
        if not isinstance(head, dict) or head.get("format") != RECORD_FORMAT:
            raise ValueError(f"{path}: line 1 is not a {RECORD_FORMAT} header")
        if head.get("version") != 1 or head.get("motor_fields") != list(MOTOR_FIELDS):
            raise ValueError(f"{path}: record version {head.get('version')} / fields "
                             f"{head.get('motor_fields')} (this library reads 1 / "
                             f"{list(MOTOR_FIELDS)})")
        for no, line in enumerate(f, 2):
            try:
                d = json.loads(line)
                nodes = tuple(P.Node(n["node"], n["nmt"], n["flags"],
                                     tuple(P.Motor(*m) for m in n["motors"]))
                              for n in d["nodes"])
                fb = P.Feedback(d["flags"], d["part"], d["parts"], d["seq_ack"], d["cycle"],
                                d["time_ns"], d["rejected"], nodes)
            except (ValueError, KeyError, TypeError) as e:
                raise ValueError(f"{path}:{no}: not a feedback record ({e})") from None
            yield Sample(d["t_rx"], fb)
