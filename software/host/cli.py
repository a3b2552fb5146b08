"""``python -m software.host status|set|stream|record|sdo|model|ros``: the PC side on the command
line. Anything a user can type wrong ends as one ``error:`` line and exit code 2."""
from __future__ import annotations

import argparse
import errno
import sys
import time

from . import protocol as P
from .client import Client, HostError, Recorder, entry, sdo_request

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message):          # one line, not argparse's usage block + prog prefix
        self.exit(EXIT_USAGE, f"error: {message} (see {self.prog} --help)\n")


def _common(p, commands=True):
    p.add_argument("--mn", default="127.0.0.1", help="the MN's host-port address "
                   "(default 127.0.0.1: the model or the sim's forwarded port)")
    p.add_argument("--port", type=int, default=P.COMMAND_PORT,
                   help=f"the MN's motor-service UDP port (default {P.COMMAND_PORT})")
    p.add_argument("--bind", default="0.0.0.0:0",
                   help="local address:port to send from and receive feedback on "
                        "(default 0.0.0.0:0, any)")
    p.add_argument("--timeout", type=float, default=1.0,
                   help="seconds to wait for the MN's feedback (default 1.0)" if commands else
                   "seconds to wait for the MN's SDO result (default 1.0)")
    if not commands:                   # an SDO request carries no watchdog / feedback setting
        return
    p.add_argument("--watchdog-ms", type=int, default=None,
                   help=f"host watchdog to set at the MN, {P.WATCHDOG_RANGE[0]}.."
                        f"{P.WATCHDOG_RANGE[1]} ms (default: leave it, the MN boots with "
                        f"{P.WATCHDOG_MS})")
    p.add_argument("--every", type=int, default=None,
                   help="feedback every N POWERLINK cycles, 1..255 (default: leave it)")


def _hostport(text, what):
    host, sep, port = text.rpartition(":")
    try:
        if not sep:
            raise ValueError
        return host or "0.0.0.0", int(port)
    except ValueError:
        raise HostError(f"{what} {text!r}: ADDRESS:PORT") from None


def _client(a):
    if a.timeout <= 0:
        raise ValueError(f"--timeout {a.timeout}: must be > 0")
    return Client(a.mn, a.port, bind=_hostport(a.bind, "--bind"),
                  watchdog_ms=getattr(a, "watchdog_ms", None),
                  feedback_every=getattr(a, "every", None))


def _motor_line(key, m):
    return (f"  cn{key[0]}_m{key[1]:<2d} pos {m.position:11d} vel {m.velocity:6d} "
            f"cur {m.current:6d} disp {m.displacement:6d} status 0x{m.status:04x} "
            f"setpoint {m.setpoint}")


def _whole_cycle(c, s, timeout):
    """The datagrams of ``s``'s cycle (feedback of > 7 CNs comes in parts), by part."""
    parts = {s.feedback.part: s}
    while len(parts) < s.feedback.parts:
        more = c.recv(timeout)
        if more is None or more.feedback.cycle != s.feedback.cycle:
            break                  # a part lost: show what came
        parts[more.feedback.part] = more
    return [parts[k] for k in sorted(parts)]


def cmd_status(a):
    with _client(a) as c:
        s = c.wait_ack(c.keepalive(), a.timeout)
        fb = s.feedback
        print(f"MN {c.mn[0]}:{c.mn[1]}: cycle {fb.cycle}, time {fb.time_ns / 1e9:.3f} s, "
              f"{'SAFE (host watchdog tripped)' if fb.flags & P.FB_SAFE else 'ok'}, "
              f"commands rejected {fb.rejected}")
        for part in _whole_cycle(c, s, a.timeout):
            for n in part.feedback.nodes:
                enabled = sum(1 for m in n.motors if m.status & 1)
                print(f"  CN {n.node}: NMT 0x{n.nmt:02X}, "
                      f"PRes {'yes' if n.flags & P.FB_NODE_PRES else 'NO'}, "
                      f"{len(n.motors)} motors, {enabled} enabled")
    return 0


def cmd_set(a):
    items = [entry(*_entry_args(x)) for x in [[a.node, a.motor, a.mode, a.setpoint]]
             + (a.also or [])]
    with _client(a) as c:
        s = c.wait_ack(c.set_many(items), a.timeout)
        ms = {}
        for part in _whole_cycle(c, s, a.timeout):
            ms.update(part.motors())
        if a.hold:
            c.start_keepalive()
            end = time.monotonic() + a.hold
            for s2 in c.stream(duration=a.hold, timeout=a.timeout):
                ms.update(s2.motors())          # the latest of every motor, all parts
            if time.monotonic() < end - 0.01:
                raise HostError(f"feedback stopped during --hold (after "
                                f"{a.hold - (end - time.monotonic()):.1f} s)")
        for e in items:
            m = ms.get((e.node, e.motor))
            print(_motor_line((e.node, e.motor), m) if m else
                  f"  cn{e.node}_m{e.motor}: not in the MN's feedback")
    return 0


def _entry_args(x):
    node, motor, mode, sp = x
    try:
        return int(node, 0), int(motor, 0), mode, int(sp, 0)
    except ValueError:
        raise ValueError(f"NODE MOTOR MODE SETPOINT {' '.join(x)!r}: node, motor and "
                         f"setpoint are integers") from None


def _select(text):
    if text is None:
        return None
    keys = []
    for t in text.split(","):
        try:
            n, m = t.split(":")
            keys.append((int(n), int(m)))
        except ValueError:
            raise ValueError(f"--motors {text!r}: NODE:MOTOR[,NODE:MOTOR...]") from None
    return keys


def cmd_stream(a):
    keys = _select(a.motors)
    with _client(a) as c:
        c.wait_ack(c.keepalive(), a.timeout)
        c.start_keepalive()
        started = time.monotonic()
        for s in c.stream(duration=a.duration, timeout=a.timeout):
            fb, ms = s.feedback, s.motors()
            show = [k for k in (keys or sorted(ms)) if k in ms]
            print(f"{s.t_rx:.6f} cycle {fb.cycle} part {fb.part}/{fb.parts} flags {fb.flags}"
                  + "".join(f" cn{k[0]}_m{k[1]}={ms[k].position}" for k in show), flush=True)
        _stopped(c, a, started)
    return 0


def cmd_record(a):
    with _client(a) as c:
        c.wait_ack(c.keepalive(), a.timeout)
        c.start_keepalive()
        try:
            rec = Recorder(a.file)
        except OSError as e:
            raise HostError(f"cannot write {a.file}: {e.strerror}") from None
        started = time.monotonic()
        try:
            with rec:
                c.stream(duration=a.duration, timeout=a.timeout, callback=rec.write)
        finally:             # Ctrl-C included: say what is in the file
            print(f"{a.file}: {rec.count} feedback datagrams, dropped {dict(c.dropped) or 0}")
        _stopped(c, a, started)
    return 0


def _stopped(c, a, started):
    """The stream ended: fine at --duration, an error if the MN fell silent before."""
    if a.duration is None or time.monotonic() < started + a.duration - 0.05:
        raise HostError(f"feedback from the MN at {c.mn[0]}:{c.mn[1]} stopped (none for "
                        f"{a.timeout} s)")


def _int(text, what):
    try:
        return int(text, 0)
    except ValueError:
        raise ValueError(f"{what} {text!r}: an integer (decimal or 0x hex)") from None


def cmd_sdo(a):
    node, index, sub = _int(a.node, "NODE"), _int(a.index, "INDEX"), _int(a.sub, "SUB")
    value = _int(a.value, "VALUE") if a.op == "write" else 0
    # the contract's checks before a socket is opened: a bad argument is the error shown
    sdo_request(1 if a.op == "write" else 0, node, index, sub, value, getattr(a, "width", 0))
    where = f"CN {node} 0x{index:04x}/{sub}"
    if a.op == "read":
        with _client(a) as c:
            v = c.sdo_read(node, index, sub, timeout=a.timeout, signed=a.signed)
        print(f"{where} = {v} (0x{v % 2 ** 64:x})")
    else:
        with _client(a) as c:
            c.sdo_write(node, index, sub, value, width=a.width, timeout=a.timeout)
        print(f"{where} := {value} ({a.width} bytes): ok")
    return 0


def cmd_model(a):
    from .mnmodel import MNModel
    try:
        nodes = tuple(int(x) for x in a.nodes.split(","))
    except ValueError:
        raise ValueError(f"--nodes {a.nodes!r}: comma-separated CN ids") from None
    try:
        m = MNModel(port=a.port, host=a.host, nodes=nodes, period_s=a.period_us / 1e6,
                    tau_s=a.tau_ms / 1e3)
    except OSError as e:
        raise HostError(f"cannot listen on {a.host}:{a.port}: {e.strerror or e}") from None
    print(f"MN model on {m.address[0]}:{m.address[1]}: CNs {list(nodes)} x {P.MOTORS} motors, "
          f"cycle {a.period_us} us", flush=True)
    m.start()
    try:
        end = None if a.duration is None else time.monotonic() + a.duration
        while end is None or time.monotonic() < end:
            time.sleep(0.05 if end is None else max(0.0, min(0.05, end - time.monotonic())))
    except KeyboardInterrupt:
        pass
    finally:
        m.stop()
    print(f"stopped: {m.counters()}")
    return 0


def cmd_ros(a):
    from . import ros
    return ros.main(a)


def parser():
    p = _Parser(prog="python -m software.host",
                description="PC side of the MN's motor service (docs/host.md, 'PC side').")
    sub = p.add_subparsers(dest="cmd", required=True, parser_class=_Parser)
    s = sub.add_parser("status", help="one feedback datagram: cycle, safe state, CNs")
    _common(s)
    s.set_defaults(func=cmd_status)
    s = sub.add_parser("set", help="set motors, print their feedback")
    _common(s)
    s.add_argument("node", help="CN id (1..239)")
    s.add_argument("motor", help="motor 0..11")
    s.add_argument("mode", help="position, velocity, displacement, pwm, disable (or 0..3, 255)")
    s.add_argument("setpoint", help="int32, in the mode's unit (MyoControl)")
    s.add_argument("--also", nargs=4, action="append",
                   metavar=("NODE", "MOTOR", "MODE", "SETPOINT"),
                   help="another motor in the same datagram (repeatable; default none)")
    s.add_argument("--hold", type=float, default=0.0,
                   help="keep the MN's watchdog quiet for this many seconds, then print the "
                        "feedback (default 0: the watchdog disables the motors after "
                        "watchdog-ms)")
    s.set_defaults(func=cmd_set)
    for name, func, what in (("stream", cmd_stream, "print feedback, one line per datagram"),
                             ("record", cmd_record, "record feedback to a JSON-lines file")):
        s = sub.add_parser(name, help=what)
        _common(s)
        if name == "record":
            s.add_argument("file", help="output file (record format: docs/host.md)")
        s.add_argument("--duration", type=float, default=None,
                       help="seconds (default: until Ctrl-C or the feedback stops)")
        if name == "stream":
            s.add_argument("--motors", default=None,
                           help="NODE:MOTOR[,...] to print (default: all)")
        s.set_defaults(func=func)
    s = sub.add_parser("sdo", help="read/write one object of a CN's object dictionary (via the "
                       "MN's SDO client)")
    ops = s.add_subparsers(dest="op", required=True, parser_class=_Parser, metavar="read|write")
    for op, what in (("read", "read an object, print its value"),
                     ("write", "write an object (not the motor objects 0x6000/0x6001)")):
        o = ops.add_parser(op, help=what)
        _common(o, commands=False)
        o.add_argument("node", help="CN id (1..239)")
        o.add_argument("index", help="object index, decimal or 0x hex (e.g. 0x1018)")
        o.add_argument("sub", help="sub-index 0..255")
        if op == "read":
            o.add_argument("--signed", action="store_true",
                           help="print the value as a signed integer of its width (default: "
                                "unsigned)")
        else:
            o.add_argument("value", help="value, decimal or 0x hex (negative: two's complement)")
            o.add_argument("--width", type=int, choices=P.SDO_WIDTHS, default=4,
                           help="the value's bytes: the object's size, 1, 2, 4 or 8 (default 4)")
        o.set_defaults(func=cmd_sdo)
    s = sub.add_parser("model", help="run the behavioural MN model (software/host/mnmodel.py)")
    s.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    s.add_argument("--port", type=int, default=P.COMMAND_PORT,
                   help=f"UDP port (default {P.COMMAND_PORT}; 0: any free one)")
    s.add_argument("--nodes", default="1,2,3,4,5", help="CN ids (default 1,2,3,4,5)")
    s.add_argument("--period-us", type=int, default=1000,
                   help="POWERLINK cycle in us (default 1000)")
    s.add_argument("--tau-ms", type=float, default=20.0,
                   help="motor plant time constant in ms (default 20)")
    s.add_argument("--duration", type=float, default=None,
                   help="seconds to run (default: until Ctrl-C)")
    s.set_defaults(func=cmd_model)
    s = sub.add_parser("ros", help="ROS 1 node: JointState, commands, DarkRoom tf and poses")
    _common(s)
    from .ros import add_arguments
    add_arguments(s)
    s.set_defaults(func=cmd_ros)
    return p


def main(argv=None):
    a = parser().parse_args(argv)
    try:
        return a.func(a)
    except (HostError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
    except OSError as e:
        what = "address already in use" if e.errno == errno.EADDRINUSE else (e.strerror or e)
        print(f"error: {what}", file=sys.stderr)
    except KeyboardInterrupt:
        return 130
    return EXIT_USAGE
