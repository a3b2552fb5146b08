"""A behavioural model of the MN's motor service, to the contract of :mod:`.protocol`.

It is the "other side" for the PC library's, the CLI's and the ROS node's tests, and a thing a
user can run without a board or the Verilator sim (``python -m software.host model``):

- UDP on 127.0.0.1 (``port`` 0: the OS picks one, see ``address``);
- a POWERLINK cycle every ``period_s`` of wall time; MN time is ``cycle * period`` (what the
  feedback's ``time_ns`` and the host watchdog count); cycles more than CATCH_UP_S late are
  dropped, not made up in a burst, so a busy machine slows MN time down but never runs it
  ahead of the PC's keep-alives;
- ``nodes`` CNs x 12 motors; each motor a first-order plant (``tau_s``): in position mode the
  position follows the setpoint, in velocity mode it integrates the setpoint (units/s), in
  displacement and pwm mode it holds (the model has no spring); disabled motors hold still;
- commands are checked by :func:`.protocol.parse_command` (the reference rules, so the model
  rejects exactly what the MN must) and counted by reason in ``rejects``;
- feedback every ``feedback_every`` cycles to the last accepted sender, split into parts of
  whole nodes that fit one datagram;
- host watchdog: no accepted command for ``watchdog_ms`` of MN time -> every motor the PC
  commanded gets MODE_DISABLE and the feedback carries FB_SAFE until the next accepted command
  (which may then have any seq, as after boot);
- SDO requests (magic RBYS) checked by :func:`.protocol.parse_sdo_request` (rejects counted by
  reason in ``sdo_rejects``, no answer), then a read/write of the CN's object dictionary as
  :mod:`software.powerlink.od` defines it (defaults, access, widths; the motor objects
  0x6000.. live from the model's motors) taking SDO_CYCLES cycles, answered to the sender
  with the firmware CN's DS 301 abort codes (od.c: no object, no sub-index, read-only, a
  length other than the object's); a request to a CN with a transfer running is ``busy``, to
  a CN in ``offline`` is ``offline``, to a CN in ``sdo_silent`` ends in ``timeout`` after
  SDO_TIMEOUT_CYCLES.

Not modelled: PRes loss (every node's FB_NODE_PRES is set, but for ``offline`` CNs), NMT
boot-up (every CN is OPERATIONAL from the start), current limits beyond int16 saturation, the
CN's PDO-mapping checks on writes of 0x1600/0x1A00/0x1F98 (pl_pdo.c: the model stores them).
"""
from __future__ import annotations

import math
import socket
import threading
import time
from collections import Counter

from software.powerlink import od as OD

from . import protocol as P

NMT_OPERATIONAL = 0xFD            # POWERLINK NMT_CS_OPERATIONAL (pl_defs.h ST_OPERATIONAL)
ST_ENABLED, ST_SAFE, ST_SATURATED = 0x01, 0x04, 0x08
I16 = (-2 ** 15, 2 ** 15 - 1)
I32 = P.SETPOINT_RANGE
CATCH_UP_S = 0.005                # late cycles are made up to this far behind, then dropped
CURRENT_PER_UNIT = 0.5            # model current (mA-ish) per position unit of error
SDO_CYCLES = 3                    # cycles per SDO transfer (request and answer in async phases)
SDO_TIMEOUT_CYCLES = 20           # the MN's SDO client gives up on a silent CN after these
# DS 301 abort codes the firmware CN's SDO server sends (pl_defs.h ABORT_*)
ABORT_NO_OBJECT, ABORT_NO_SUBINDEX = 0x06020000, 0x06090011
ABORT_READ_ONLY, ABORT_LENGTH = 0x06010002, 0x06070010
# the motor objects: (index, _Motor.record field or _Motor attribute)
MOTOR_OBJECTS = {0x6000: "setpoint", 0x6001: "mode", 0x6100: "position", 0x6101: "velocity",
                 0x6102: "displacement", 0x6103: "current", 0x6104: "status"}


def _clip(v, lo_hi):
    lo, hi = lo_hi
    return lo if v < lo else hi if v > hi else v


class _Motor:
    __slots__ = ("pos", "vel", "cur", "mode", "setpoint", "commanded", "sat")

    def __init__(self):
        self.pos, self.vel, self.cur = 0.0, 0.0, 0.0
        self.mode, self.setpoint = P.MODE_DISABLE, 0
        self.commanded = False     # the PC set it since boot: the watchdog disables it
        self.sat = False

    def step(self, dt, alpha):
        before = self.pos
        if self.mode == 0:
            self.pos += (self.setpoint - self.pos) * alpha
        elif self.mode == 1:
            self.pos += self.setpoint * dt
        self.pos = float(_clip(self.pos, I32))
        self.vel = (self.pos - before) / dt
        self.cur = (self.setpoint - self.pos) * CURRENT_PER_UNIT if self.mode == 0 else 0.0
        vel, cur = _clip(round(self.vel), I16), _clip(round(self.cur), I16)
        self.sat = vel != round(self.vel) or cur != round(self.cur)

    def record(self, safe):
        enabled = self.mode != P.MODE_DISABLE
        status = (ST_ENABLED if enabled else 0) | (ST_SAFE if safe and self.commanded else 0) \
            | (ST_SATURATED if self.sat else 0) | ((self.mode & 3) << 4 if enabled else 0)
        return P.Motor(int(round(self.pos)), _clip(round(self.vel), I16), 0,
                       _clip(round(self.cur), I16), status, self.setpoint)


class MNModel:
    """The MN's motor service on ``host:port``; ``start()`` runs it in a thread, ``stop()``
    ends it (also a context manager). ``period_s`` > 0, ``tau_s`` > 0, ``nodes`` CN ids
    1..239 (at most protocol.NODES)."""

    def __init__(self, port=P.COMMAND_PORT, host="127.0.0.1", nodes=(1, 2, 3, 4, 5),
                 period_s=0.001, tau_s=0.02):
        nodes = tuple(nodes)
        if not nodes or len(nodes) > P.NODES or any(not 1 <= n <= 239 for n in nodes) \
                or len(set(nodes)) != len(nodes):
            raise ValueError(f"nodes {nodes}: 1..{P.NODES} distinct CN ids in 1..239")
        if not period_s > 0:
            raise ValueError(f"period_s {period_s}: must be > 0")
        if not tau_s > 0:
            raise ValueError(f"tau_s {tau_s}: must be > 0")
        self.nodes, self.period_s, self.tau_s = nodes, period_s, tau_s
        self.motors = {(n, m): _Motor() for n in nodes for m in range(P.MOTORS)}
        # each CN's object dictionary: {(index, sub): [od.Sub, value]}; the motor objects
        # are read from self.motors instead (their entries hold only the Sub)
        self.od = {n: {(o.index, s.sub): [s, n if s.default == OD.NODEID else s.default]
                       for o, s in OD.entries()} for n in nodes}
        self._od_index = {o.index for o in OD.OBJECTS}
        self.rejects = Counter()
        self.sdo_rejects = Counter()  # SDO requests rejected (no answer), by reason
        self.sdo_done = Counter()     # SDO results sent, by status
        self.offline = set()          # configured CNs not in the cycle (tests add to it)
        self.sdo_silent = set()       # CNs whose SDO server never answers (timeout)
        self._sdo = {}                # node -> (request, sender, cycle it ends): one per CN
        self.accepted = 0
        self.feedback_sent = 0
        self.cycle = 0
        self.safe = False
        self.last_seq = None          # None: any seq is taken (boot, after a watchdog trip)
        self.seq_ack = 0              # the last accepted seq, reported also after a trip
        self.peer = None
        self.feedback_every = P.FEEDBACK_EVERY
        self.watchdog_ms = P.WATCHDOG_MS
        self._last_accept_ns = None   # MN time of the last accepted command
        self._lock = threading.Lock()  # state read by tests/CLI while the thread runs
        self._stop = threading.Event()
        self._thread = None
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, port))
        except OSError:
            self.sock.close()
            raise
        self.sock.setblocking(False)
        self.address = self.sock.getsockname()
        # nodes are never split: as many whole nodes per datagram as fit
        node_size = P.FB_NODE_S.size + P.MOTORS * P.FB_MOTOR_S.size
        self._per_part = (P.MAX_DATAGRAM - P.FB_HEADER_S.size) // node_size

    # ---- the cycle -------------------------------------------------------------------------
    def time_ns(self):
        return round(self.cycle * self.period_s * 1e9)

    def handle(self, data, addr):
        """One command datagram (the MN's rules); returns the Command or None (counted).
        SDO requests (magic RBYS) go to :meth:`handle_sdo`."""
        if data[:4] == P.SDO_MAGIC:
            return self.handle_sdo(data, addr)
        try:
            cmd = P.parse_command(data, self.last_seq, self.nodes)
        except P.Reject as r:
            self.rejects[r.reason] += 1
            return None
        self.accepted += 1
        self.last_seq = self.seq_ack = cmd.seq
        self.peer = addr
        self._last_accept_ns = self.time_ns()
        self.safe = False
        if cmd.feedback_every:
            self.feedback_every = cmd.feedback_every
        if cmd.watchdog_ms:
            self.watchdog_ms = cmd.watchdog_ms
        for e in cmd.entries:        # whole-or-nothing: parse_command checked every entry
            m = self.motors[(e.node, e.motor)]
            m.mode, m.setpoint, m.commanded = e.mode, e.setpoint, True
        return cmd

    # ---- SDO gateway ------------------------------------------------------------------------
    def handle_sdo(self, data, addr):
        """One SDO request (the MN's rules): rejected ones are counted and get no answer; a CN
        busy or offline is answered at once; else the transfer starts (SDO_CYCLES)."""
        try:
            req = P.parse_sdo_request(data, self.nodes)
        except P.Reject as r:
            self.sdo_rejects[r.reason] += 1
            return None
        if req.node in self.offline:
            self._sdo_answer(req, addr, "offline")
        elif req.node in self._sdo:
            self._sdo_answer(req, addr, "busy")
        else:
            cycles = SDO_TIMEOUT_CYCLES if req.node in self.sdo_silent else SDO_CYCLES
            self._sdo[req.node] = (req, addr, self.cycle + cycles)
        return req

    def _sdo_answer(self, req, addr, status, width=0, abort=0, value=0):
        res = P.SdoResult(req.op, req.node, P.SDO_STATUS.index(status), req.tag, req.index,
                          req.sub, width, abort, value)
        self.sdo_done[status] += 1
        try:
            self.sock.sendto(P.pack_sdo_result(res), addr)
        except OSError:
            pass

    def od_access(self, req):
        """The CN's SDO server (firmware od.c's order of checks) -> (abort, width, value)."""
        entry = self.od[req.node].get((req.index, req.sub))
        if entry is None:
            return (ABORT_NO_OBJECT if req.index not in self._od_index else
                    ABORT_NO_SUBINDEX), 0, 0
        sub, value = entry
        size = OD.TYPES[sub.type][2]
        if req.op == 0:
            if req.index in MOTOR_OBJECTS:
                value = self._motor_value(req.node, req.index, req.sub)
            return 0, size, value % 2 ** (8 * size)
        if sub.access != "rw":
            return ABORT_READ_ONLY, 0, 0
        if req.width != size:
            return ABORT_LENGTH, 0, 0
        entry[1] = req.value           # (0x6000/0x6001 never get here: parse_sdo_request)
        return 0, 0, 0

    def _motor_value(self, node, index, sub):
        if not 1 <= sub <= P.MOTORS:
            return self.od[node][(index, sub)][1]      # sub 0: NumberOfEntries
        m = self.motors[(node, sub - 1)]
        field = MOTOR_OBJECTS[index]
        if field in ("setpoint", "mode"):
            return getattr(m, field)
        return getattr(m.record(self.safe), field)

    def _sdo_step(self):
        for node, (req, addr, end) in list(self._sdo.items()):
            if self.cycle < end:
                continue
            del self._sdo[node]
            if node in self.sdo_silent:
                self._sdo_answer(req, addr, "timeout")
                continue
            abort, width, value = self.od_access(req)
            if abort:
                self._sdo_answer(req, addr, "abort", abort=abort)
            else:
                self._sdo_answer(req, addr, "ok", width=width if req.op == 0 else 0,
                                 value=value if req.op == 0 else 0)

    def _watchdog(self):
        if self.safe or self._last_accept_ns is None:
            return
        if self.time_ns() - self._last_accept_ns > self.watchdog_ms * 1_000_000:
            self.safe, self.last_seq = True, None
            for m in self.motors.values():
                if m.commanded:
                    m.mode = P.MODE_DISABLE

    def feedback(self):
        """This cycle's feedback datagrams."""
        recs = [P.Node(n, NMT_OPERATIONAL, 0 if n in self.offline else P.FB_NODE_PRES,
                       tuple(self.motors[(n, k)].record(self.safe) for k in range(P.MOTORS)))
                for n in self.nodes]
        parts = [recs[i:i + self._per_part] for i in range(0, len(recs), self._per_part)]
        return [P.pack_feedback(P.Feedback(P.FB_SAFE if self.safe else 0, i, len(parts),
                                           self.seq_ack, self.cycle % 2 ** 32,
                                           self.time_ns(), sum(self.rejects.values()), tuple(p)))
                for i, p in enumerate(parts)]

    def step(self):
        """One POWERLINK cycle: take the commands that arrived, watchdog, plants, feedback."""
        with self._lock:
            while True:
                try:
                    data, addr = self.sock.recvfrom(65535)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:       # ICMP error of an earlier feedback send: peer gone
                    continue
                self.handle(data, addr)
            self.cycle += 1
            self._sdo_step()
            self._watchdog()
            alpha = 1.0 - math.exp(-self.period_s / self.tau_s)
            for m in self.motors.values():
                m.step(self.period_s, alpha)
            if self.peer is not None and self.cycle % self.feedback_every == 0:
                for d in self.feedback():
                    try:
                        self.sock.sendto(d, self.peer)
                        self.feedback_sent += 1
                    except OSError:   # a full buffer or a vanished PC never stops the cycle
                        pass

    def _run(self):
        nxt = time.monotonic()
        while not self._stop.is_set():
            nxt += self.period_s
            delay = nxt - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            elif delay < -max(CATCH_UP_S, 5 * self.period_s):
                # far behind (the process was not scheduled): drop the missed cycles. Making
                # them up in a burst would run MN time ahead of the PC's keep-alives and trip
                # the host watchdog on a busy machine, which the real MN never does.
                nxt = time.monotonic()
            self.step()

    # ---- lifecycle -------------------------------------------------------------------------
    def start(self):
        self._thread = threading.Thread(target=self._run, name="mnmodel", daemon=True)
        self._thread.start()
        return self

    def stop(self):
        self._stop.set()
        if self._thread:
            self._thread.join(timeout=5)
        self.sock.close()

    def __enter__(self):
        return self.start() if self._thread is None else self

    def __exit__(self, *exc):
        self.stop()

    def state(self, node, motor):
        """(mode, setpoint, position) of one motor, read consistently."""
        with self._lock:
            m = self.motors[(node, motor)]
            return m.mode, m.setpoint, m.pos

    def counters(self):
        with self._lock:
            return {"cycle": self.cycle, "accepted": self.accepted, "safe": self.safe,
                    "feedback_sent": self.feedback_sent, "rejects": dict(self.rejects),
                    "sdo_rejects": dict(self.sdo_rejects), "sdo_done": dict(self.sdo_done)}
