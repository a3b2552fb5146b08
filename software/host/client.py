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

The same socket carries the SDO gateway (a CN's object dictionary via the MN's SDO client):

        mn.sdo_read(1, 0x1018, 1)                # -> int (VendorId)
        mn.sdo_write(1, 0x1020, 1, 2000, width=4)    # CFM_VerifyConfiguration ConfDate

SDO results arrive among the feedback; whichever thread reads the socket routes them to the
waiting call by ``tag`` (one reader at a time: ``recv`` in one thread and ``sdo_read`` in
another both keep working; feedback read while waiting for a result is kept for ``recv``).

Sequence numbers start from the wall clock in 10 us steps (mod 2**32) and count up by one
per datagram: a program restarted before the MN's watchdog tripped is still "newer" than the
one before it (which could not have sent more than 100000 datagrams a second).
"""
from __future__ import annotations

import json
import random
import socket
import threading
import time
from collections import Counter, deque
from dataclasses import dataclass

from . import protocol as P

MODE_NAMES = {**{v: k for k, v in P.MODES.items()}, "disable": P.MODE_DISABLE}
I32 = P.SETPOINT_RANGE
CN_IDS = (1, 239)                  # POWERLINK CN node ids
MOTOR_FIELDS = tuple(name for name, _, _ in P.FB_MOTOR)
RECORD_FORMAT = "roboy-host-feedback"
BACKLOG = 4096                     # feedback datagrams kept for recv() while an SDO call reads
_SLICE = 0.05                      # s: a waiting thread re-checks who reads the socket this often

# DS 301 SDO abort codes (CiA 301 table 22; the firmware CN sends those of pl_defs.h/pl_pdo.c)
SDO_ABORTS = {
    0x05030000: "toggle bit not alternated",
    0x05040000: "SDO protocol timed out",
    0x05040001: "command specifier not valid or unknown",
    0x05040005: "out of memory",
    0x06010000: "unsupported access to an object",
    0x06010001: "attempt to read a write-only object",
    0x06010002: "attempt to write a read-only object",
    0x06020000: "object does not exist in the object dictionary",
    0x06040041: "object cannot be mapped to the PDO",
    0x06040042: "the number and length of the mapped objects would exceed the PDO length",
    0x06040043: "general parameter incompatibility",
    0x06040047: "general internal incompatibility in the device",
    0x06060000: "access failed due to a hardware error",
    0x06070010: "data type does not match, length of service parameter does not match",
    0x06070012: "data type does not match, length of service parameter too high",
    0x06070013: "data type does not match, length of service parameter too low",
    0x06090011: "sub-index does not exist",
    0x06090030: "value range of parameter exceeded",
    0x06090031: "value of parameter written too high",
    0x06090032: "value of parameter written too low",
    0x06090036: "maximum value is less than minimum value",
    0x08000000: "general error",
    0x08000020: "data cannot be transferred or stored to the application",
    0x08000021: "data cannot be transferred or stored because of local control",
    0x08000022: "data cannot be transferred or stored because of the present device state",
    0x08000023: "no object dictionary present",
}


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


def sdo_abort_text(code):
    """``0x06020000 (object does not exist in the object dictionary)``: the code in hex and
    its DS 301 meaning where known."""
    meaning = SDO_ABORTS.get(code)
    return f"0x{code:08x}" + (f" ({meaning})" if meaning else " (not a DS 301 standard code)")


def sdo_request(op, node, index, sub, value=0, width=0, tag=0):
    """A checked :class:`.protocol.SdoRequest` (ValueError naming the bad input): the rules
    of :func:`.protocol.parse_sdo_request`, so the MN never gets one it rejects unanswered.
    ``value`` of a write: -2**(8w-1) .. 2**(8w)-1 for width w (negative: two's complement)."""
    _int_in("node", node, *CN_IDS)
    _int_in("index", index, 0, 0xFFFF)
    _int_in("sub", sub, 0, 0xFF)
    if op == 1:
        if isinstance(width, bool) or width not in P.SDO_WIDTHS:
            raise ValueError(f"width {width!r}: one of {', '.join(map(str, P.SDO_WIDTHS))} "
                             f"bytes")
        if index in P.SDO_MOTOR_OBJECTS:
            raise ValueError(f"index 0x{index:04x}: a motor object, written only by the motor "
                             f"service (set(), guarded by the host watchdog), never by SDO")
        bits = 8 * width
        _int_in(f"value (width {width})", value, -2 ** (bits - 1), 2 ** bits - 1)
        value %= 2 ** bits
    req = P.SdoRequest(op, node, index, sub, tag, value, width)
    P.parse_sdo_request(P.pack_sdo_request(req))      # the contract's rules, as a backstop
    return req


class _Closed(Exception):
    """The client's socket was closed under a reader."""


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
        self.dropped = Counter()          # datagrams not taken, by reason
        self.received = 0
        self._seq = int(time.time() * 1e5) % 2 ** 32
        self._lock = threading.Lock()     # seq and sendto from the keep-alive thread too
        self._ka_stop = None
        # One thread reads the socket at a time (_rx); it routes SDO results to the waiting
        # calls (_results) and, inside an SDO call, keeps feedback for recv() (_backlog).
        self._rx = threading.Lock()
        self._cv = threading.Condition()  # guards the three below and ``dropped``
        self._pending = {}                # tag -> SdoRequest waiting for its result
        self._results = {}                # tag -> SdoResult arrived
        self._backlog = deque()           # (datagram, t_rx) read by an SDO call
        self._tag = random.getrandbits(32)  # a restarted program's tags differ from the last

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
    def _drop(self, reason):
        with self._cv:
            self.dropped[reason] += 1

    def take(self, data, t_rx=None):
        """One received datagram -> Sample, or None (counted in ``dropped``). An SDO result
        goes to its waiting call (not counted) or, with a tag nobody waits for, is counted
        as ``sdo_tag``."""
        if data[:4] == P.SDR_MAGIC:
            self._route(data)
            return None
        try:
            fb = P.parse_feedback(data)
        except P.Reject as r:
            self._drop(r.reason)
            return None
        self.received += 1
        return Sample(time.time() if t_rx is None else t_rx, fb)

    def _route(self, data):
        try:
            r = P.parse_sdo_result(data)
        except P.Reject as e:
            self._drop(f"sdo_{e.reason}")
            return
        with self._cv:
            req = self._pending.get(r.tag)
            if req is None or r.tag in self._results:
                self.dropped["sdo_tag"] += 1        # late (after its timeout) or not ours
            elif (r.op, r.node, r.index, r.sub) != (req.op, req.node, req.index, req.sub):
                self.dropped["sdo_mismatch"] += 1   # our tag, another request's fields
            else:
                self._results[r.tag] = r
                self._cv.notify_all()

    def _read(self, timeout):
        """As the socket's one reader: the next datagram from the MN as (data, t_rx), or None
        after ``timeout`` s or a datagram not from the MN (counted); _Closed."""
        try:
            self.sock.settimeout(max(timeout, 1e-4))
            data, addr = self.sock.recvfrom(65535)
        except socket.timeout:
            return None
        except ConnectionRefusedError:       # ICMP: nothing listens at the MN's port
            self._drop("refused")
            return None
        except OSError as e:
            if self.sock.fileno() < 0:
                raise _Closed() from None
            raise HostError(f"receive: {e.strerror or e}") from None
        t_rx = time.time()
        if addr[0] != self.mn[0]:
            self._drop("sender")             # not our MN: never taken as its feedback
            return None
        return data, t_rx

    def _reader(self, timeout, ready, keep):
        """Read one datagram if no other thread reads the socket, routing an SDO result to
        its call; feedback is returned as (data, t_rx), or with ``keep`` appended to the
        backlog for recv() (None). While another thread reads, wait up to ``timeout`` for
        ``ready()`` (called with _cv held: what that reader hands over) or for the reading
        to be free, and return None. Everything happens while holding _rx, so feedback
        reaches recv() in the order it arrived."""
        if not self._rx.acquire(blocking=False):
            with self._cv:
                if not ready():
                    self._cv.wait(timeout)
            return None
        try:
            if not keep and self._backlog:
                return None                 # recv(): older feedback first
            got = self._read(timeout)
            if got is None:
                return None
            if got[0][:4] == P.SDR_MAGIC:
                self._route(got[0])
                return None
            if not keep:
                return got
            with self._cv:
                self._backlog.append(got)
                if len(self._backlog) > BACKLOG:
                    self._backlog.popleft()
                    self.dropped["backlog"] += 1
            return None
        finally:
            self._rx.release()
            with self._cv:
                self._cv.notify_all()       # a waiting thread may take over the reading

    def recv(self, timeout=1.0):
        """The next valid feedback datagram, or None after ``timeout`` s."""
        end = time.monotonic() + timeout
        while True:
            with self._cv:
                while self._backlog:
                    s = self.take(*self._backlog.popleft())
                    if s is not None:
                        return s
            left = end - time.monotonic()
            if left <= 0:
                return None
            try:
                got = self._reader(left, lambda: bool(self._backlog), keep=False)
            except _Closed:
                return None
            if got is not None:
                s = self.take(*got)
                if s is not None:
                    return s

    # ---- SDO gateway -------------------------------------------------------------------------
    def sdo_read(self, node, index, sub, timeout=1.0, signed=False):
        """Read object ``index``/``sub`` (0..0xFFFF / 0..255) of CN ``node`` through the MN's
        SDO client; returns the value as the CN sent it (unsigned; ``signed``: two's
        complement of its width). HostError on an abort (the code and its meaning), a CN that
        is busy, offline or silent, or no result within ``timeout`` s."""
        r = self._sdo(sdo_request(0, node, index, sub), timeout)
        if signed and r.width and r.value >> (8 * r.width - 1):
            return r.value - 2 ** (8 * r.width)
        return r.value

    def sdo_write(self, node, index, sub, value, width=4, timeout=1.0):
        """Write ``value`` (``width`` 1, 2, 4 or 8 bytes: the object's size, else the CN aborts
        0x06070010) to ``index``/``sub`` of CN ``node``; not the motor objects 0x6000/0x6001
        (use set()). Errors as :meth:`sdo_read`."""
        self._sdo(sdo_request(1, node, index, sub, value, width), timeout)

    def _next_tag(self):
        with self._cv:
            self._tag = (self._tag + 1) % 2 ** 32
            while self._tag in self._pending:
                self._tag = (self._tag + 1) % 2 ** 32
            return self._tag

    def _sdo(self, req, timeout):
        if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or \
                not timeout > 0:
            raise ValueError(f"timeout {timeout!r}: seconds, > 0")
        tag = self._next_tag()
        req = P.SdoRequest(req.op, req.node, req.index, req.sub, tag, req.value, req.width)
        what = (f"SDO {P.SDO_OPS[req.op]} of CN {req.node} 0x{req.index:04x}/{req.sub}"
                f" via the MN at {self.mn[0]}:{self.mn[1]}")
        with self._cv:
            self._pending[tag] = req
        try:
            try:
                self.sock.sendto(P.pack_sdo_request(req), self.mn)
            except OSError as e:
                raise HostError(f"{what}: cannot send: {e.strerror or e}") from None
            end = time.monotonic() + timeout
            while True:
                with self._cv:
                    r = self._results.pop(tag, None)
                if r is not None:
                    break
                left = end - time.monotonic()
                if left <= 0:
                    raise HostError(f"{what}: no result within {timeout} s (is the MN "
                                    f"running? it may have rejected the request: see its "
                                    f"console `pl host`)")
                try:
                    self._reader(min(left, _SLICE), lambda: tag in self._results, keep=True)
                except _Closed:
                    raise HostError(f"{what}: the client was closed") from None
        finally:
            with self._cv:
                self._pending.pop(tag, None)
                self._results.pop(tag, None)
        status = P.SDO_STATUS[r.status]
        if status == "abort":
            raise HostError(f"{what}: the CN aborted: {sdo_abort_text(r.abort)}")
        if status == "timeout":
            raise HostError(f"{what}: timeout: the CN did not answer the MN's SDO client")
        if status == "busy":
            raise HostError(f"{what}: busy: another SDO transfer to CN {req.node} is running "
                            f"(try again)")
        if status == "offline":
            raise HostError(f"{what}: offline: CN {req.node} is not in the MN's cycle")
        return r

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
