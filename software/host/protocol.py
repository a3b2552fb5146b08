"""The MN host port's motor service: the one definition of its datagrams.

    PC -> MN  command      UDP to COMMAND_PORT on the MN's host-port IP
    MN -> PC  feedback     UDP to the address and port of the last accepted command
    PC -> MN  SDO request  same port (magic RBYS): read/write one object of a CN's object
                           dictionary, which the MN does with its SDO client over ASnd in the
                           POWERLINK asynchronous phase (DS 301's path to a CN's data)
    MN -> PC  SDO result   to the request's sender, when the transfer ended

The firmware's C header and the layout tables in docs/host.md are generated from the tables
below (``python3 software/host/protocol.py c|md OUT``; the firmware Makefile runs the first on
every build), so the MN, the PC library and the docs cannot disagree. Standard library only:
the firmware build runs it with the plain python3.

All fields are little-endian, like POWERLINK's and CANopen's own data (the MN's CPU is too).

Why the rules are what they are (a motor must never move on a doubt):
- A command is taken whole or not at all: one bad entry rejects the datagram, nothing of it
  reaches a PReq. Every rejection is counted under its reason (REJECTS) at the MN.
- ``seq`` must be newer than the last accepted one (serial-number arithmetic, RFC 1982: a
  difference of 1 .. 2**31 - 1 mod 2**32); a reordered or replayed datagram is ``stale``.
  After boot and after the host watchdog tripped, any seq is taken (a restarted PC program
  starts again).
- An SDO request is taken or rejected whole (SDO_REJECTS, counted, no answer: the library
  never sends one). It never writes a motor: the PReq's motor objects (SDO_MOTOR_OBJECTS,
  0x6000/0x6001) are commanded by the motor service alone, where the host watchdog guards
  them. One transfer per CN at a time; a CN busy with another (the MN's own configuration, a
  console `pl sdo`, an earlier request) answers ``busy``.
- Host watchdog: no accepted command (``count`` 0 is a keep-alive) for ``watchdog_ms`` of MN
  time -> every motor the PC commanded gets MODE_DISABLE in the next PReq (the CN then holds
  the motor disabled: PWM 0, MyoControl's zero safe state) and feedback carries FB_SAFE until
  the next accepted command.
"""
import os
import struct
import sys
from dataclasses import dataclass

COMMAND_PORT = 5005
# The MN's address on its host port (soc/hostport.py builds it in): a locally administered MAC
# ("RBYH" = Roboy host) in a private /24 that the sim's namespace uses too.
MN_HOST_IP = "10.77.15.50"
MN_HOST_MAC = 0x02_52_42_59_48_01
SIM_PC_IP = "10.77.15.1"           # the TAP's ("PC's") address in the sim's namespace
ETHERBONE_PORT = 1234              # LiteX's default (litex_server --udp)
VERSION = 1
CMD_MAGIC = b"RBYC"
FB_MAGIC = b"RBYF"
SDO_MAGIC = b"RBYS"
SDR_MAGIC = b"RBYR"

MODES = {0: "position", 1: "velocity", 2: "displacement", 3: "pwm"}   # MyoControl's modes
MODE_DISABLE = 0xFF                # any PDO mode > 3 disables the motor at the CN
SETPOINT_RANGE = (-2 ** 31, 2 ** 31 - 1)     # the entry's setpoint is an int32
MOTORS = 12                        # per CN (the PDO's motor records, pl_defs.h PL_MOTORS)
NODES = 8                          # CNs the MN serves (pl_mn.h MN_MAX_CNS)
MAX_ENTRIES = NODES * MOTORS
WATCHDOG_MS = 100                  # default; a command may set 10 .. 10000
WATCHDOG_RANGE = (10, 10000)
FEEDBACK_EVERY = 1                 # default: feedback every cycle; a command may set 1 .. 255
MAX_DATAGRAM = 1472                # UDP payload in one 1500-byte Ethernet frame

FB_SAFE = 0x01                     # feedback flags: host watchdog tripped
FB_NODE_PRES = 0x01                # node flags: its PRes arrived in this cycle

# Why a command is rejected; the MN counts each (console `pl host`, C enum HOST_REJ_*).
REJECTS = ("short", "magic", "version", "length", "oversized", "stale", "flags",
           "node", "motor", "mode", "watchdog", "reserved")

# Why an SDO request is rejected (counted at the MN, C enum HOST_SREJ_*; no answer is sent).
SDO_REJECTS = ("sdo_length", "sdo_version", "sdo_op", "sdo_node", "sdo_width", "sdo_motor",
               "sdo_reserved")
SDO_OPS = {0: "read", 1: "write"}
SDO_WIDTHS = (1, 2, 4, 8)           # a write's value bytes; a read's request says 0
SDO_MOTOR_OBJECTS = (0x6000, 0x6001)  # Motor_Setpoint_AI32, Motor_Mode_AU8: never by SDO
# An SDO result's status: the transfer ended with the value (ok), the CN's abort code in
# `abort` (abort), no answer within the MN's SDO timeout (timeout), another transfer to that
# CN still running (busy), the CN not in the cycle (offline: the MN has no path to it).
SDO_STATUS = ("ok", "abort", "timeout", "busy", "offline")

# (name, struct code, meaning): each table is one packed little-endian struct.
CMD_HEADER = (
    ("magic", "4s", 'b"RBYC"'),
    ("version", "B", "VERSION (1)"),
    ("count", "B", f"motor entries that follow, 0 (keep-alive) .. {MAX_ENTRIES}"),
    ("feedback_every", "B", "send feedback every N cycles, 0 = unchanged"),
    ("flags", "B", "0 (none defined in version 1)"),
    ("seq", "I", "sequence number, newer than the last accepted (RFC 1982)"),
    ("watchdog_ms", "H", f"host watchdog in ms of MN time, 0 = unchanged, else "
                         f"{WATCHDOG_RANGE[0]}..{WATCHDOG_RANGE[1]}"),
    ("reserved", "H", "0"),
)
CMD_ENTRY = (
    ("node", "B", "CN node id, one the MN is configured for"),
    ("motor", "B", f"0 .. {MOTORS - 1}"),
    ("mode", "B", "0 position, 1 velocity, 2 displacement, 3 pwm, 255 disable"),
    ("reserved", "B", "0"),
    ("setpoint", "i", "setpoint in the mode's unit (MyoControl)"),
)
FB_HEADER = (
    ("magic", "4s", 'b"RBYF"'),
    ("version", "B", "VERSION (1)"),
    ("flags", "B", "bit 0: host watchdog tripped (safe state)"),
    ("part", "B", "this datagram's index in the cycle's feedback, 0 .."),
    ("parts", "B", "datagrams of this cycle's feedback (nodes are never split)"),
    ("seq_ack", "I", "seq of the last accepted command (0: none yet)"),
    ("cycle", "I", "POWERLINK cycle count of the MN"),
    ("time_ns", "Q", "the cycle's SoC time, MN clock, ns"),
    ("rejected", "I", "commands rejected since boot (all reasons)"),
    ("nodes", "B", "node blocks that follow"),
    ("reserved", "3s", "0"),
)
FB_NODE = (
    ("node", "B", "CN node id"),
    ("nmt", "B", "its NMT state (DS 301 code, from its last PRes)"),
    ("motors", "B", "motor records that follow"),
    ("flags", "B", "bit 0: its PRes arrived in this cycle"),
)
FB_MOTOR = (
    ("position", "i", "PRes position"),
    ("velocity", "h", "PRes velocity"),
    ("displacement", "h", "PRes displacement"),
    ("current", "h", "PRes current"),
    ("status", "H", "PRes status: bit 0 enabled, 1 absent, 2 safe, 3 saturated, 4..5 mode"),
    ("setpoint", "i", "the setpoint the MN sent in this cycle's PReq"),
)

SDO_REQUEST = (
    ("magic", "4s", 'b"RBYS"'),
    ("version", "B", "VERSION (1)"),
    ("op", "B", "0 read, 1 write"),
    ("node", "B", "CN node id, one the MN is configured for"),
    ("width", "B", "write: the value's bytes, 1, 2, 4 or 8; read: 0"),
    ("tag", "I", "the PC's request id, echoed in the result"),
    ("index", "H", "object index (write: not 0x6000/0x6001, the motor service's)"),
    ("sub", "B", "sub-index"),
    ("reserved", "B", "0"),
    ("value", "Q", "write: the value (its size's low bytes, the rest 0); read: 0"),
)
SDO_RESULT = (
    ("magic", "4s", 'b"RBYR"'),
    ("version", "B", "VERSION (1)"),
    ("op", "B", "the request's"),
    ("node", "B", "the request's"),
    ("status", "B", "0 ok, 1 abort, 2 timeout, 3 busy, 4 offline"),
    ("tag", "I", "the request's"),
    ("index", "H", "the request's"),
    ("sub", "B", "the request's"),
    ("width", "B", "ok read: the value's bytes as the CN sent them; else 0"),
    ("abort", "I", "status abort: the CN's SDO abort code (DS 301); else 0"),
    ("value", "Q", "ok read: the value; else 0"),
)


def _struct(table):
    return struct.Struct("<" + "".join(code for _, code, _ in table))


CMD_HEADER_S, CMD_ENTRY_S = _struct(CMD_HEADER), _struct(CMD_ENTRY)
FB_HEADER_S, FB_NODE_S, FB_MOTOR_S = _struct(FB_HEADER), _struct(FB_NODE), _struct(FB_MOTOR)
SDO_REQUEST_S, SDO_RESULT_S = _struct(SDO_REQUEST), _struct(SDO_RESULT)
MAX_COMMAND = CMD_HEADER_S.size + MAX_ENTRIES * CMD_ENTRY_S.size
assert MAX_COMMAND <= MAX_DATAGRAM


class Reject(ValueError):
    """A datagram that breaks a rule; ``reason`` is one of REJECTS (or a feedback reason)."""

    def __init__(self, reason, detail):
        super().__init__(f"{reason}: {detail}")
        self.reason = reason


@dataclass(frozen=True)
class Entry:
    node: int
    motor: int
    mode: int
    setpoint: int


@dataclass(frozen=True)
class Command:
    seq: int
    entries: tuple = ()
    feedback_every: int = 0
    watchdog_ms: int = 0


def seq_newer(seq, last):
    """RFC 1982 serial-number order on 32 bits: is ``seq`` after ``last``?"""
    return 0 < (seq - last) % 2 ** 32 < 2 ** 31


def pack_command(cmd):
    """The datagram for ``cmd`` (values are range-checked: a PC never sends what the MN would
    reject, except tests that mean to)."""
    if not 0 <= len(cmd.entries) <= MAX_ENTRIES:
        raise ValueError(f"{len(cmd.entries)} entries: at most {MAX_ENTRIES}")
    out = [CMD_HEADER_S.pack(CMD_MAGIC, VERSION, len(cmd.entries), cmd.feedback_every, 0,
                             cmd.seq % 2 ** 32, cmd.watchdog_ms, 0)]
    out += [CMD_ENTRY_S.pack(e.node, e.motor, e.mode, 0, e.setpoint) for e in cmd.entries]
    return b"".join(out)


def parse_command(data, last_seq=None, nodes=range(1, 240)):
    """The MN's rules, as the reference the firmware parser is tested against: returns the
    Command or raises Reject(reason). ``last_seq``: the last accepted seq (None: any seq is
    taken); ``nodes``: the CN ids the MN is configured for."""
    if len(data) > MAX_COMMAND:
        raise Reject("oversized", f"{len(data)} bytes > {MAX_COMMAND}")
    if len(data) < CMD_HEADER_S.size:
        raise Reject("short", f"{len(data)} bytes < the {CMD_HEADER_S.size}-byte header")
    magic, version, count, every, flags, seq, wd, res = CMD_HEADER_S.unpack_from(data)
    if magic != CMD_MAGIC:
        raise Reject("magic", f"{magic!r}")
    if version != VERSION:
        raise Reject("version", f"{version} (this MN speaks {VERSION})")
    if len(data) != CMD_HEADER_S.size + count * CMD_ENTRY_S.size or count > MAX_ENTRIES:
        raise Reject("length", f"{len(data)} bytes for {count} entries")
    if flags:
        raise Reject("flags", f"0x{flags:02x}")
    if res:
        raise Reject("reserved", "header")
    if wd and not WATCHDOG_RANGE[0] <= wd <= WATCHDOG_RANGE[1]:
        raise Reject("watchdog", f"{wd} ms not in {WATCHDOG_RANGE[0]}..{WATCHDOG_RANGE[1]}")
    entries = []
    for k in range(count):
        node, motor, mode, r, sp = CMD_ENTRY_S.unpack_from(
            data, CMD_HEADER_S.size + k * CMD_ENTRY_S.size)
        if node not in nodes:
            raise Reject("node", f"entry {k}: node {node} is not a configured CN")
        if motor >= MOTORS:
            raise Reject("motor", f"entry {k}: motor {motor} not in 0..{MOTORS - 1}")
        if mode not in MODES and mode != MODE_DISABLE:
            raise Reject("mode", f"entry {k}: mode {mode}")
        if r:
            raise Reject("reserved", f"entry {k}")
        entries.append(Entry(node, motor, mode, sp))
    # last: a stale datagram is still checked whole first (its reason is the most specific)
    if last_seq is not None and not seq_newer(seq, last_seq):
        raise Reject("stale", f"seq {seq} not after {last_seq}")
    return Command(seq, tuple(entries), every, wd)


@dataclass(frozen=True)
class Motor:
    position: int
    velocity: int
    displacement: int
    current: int
    status: int
    setpoint: int


@dataclass(frozen=True)
class Node:
    node: int
    nmt: int
    flags: int
    motors: tuple


@dataclass(frozen=True)
class Feedback:
    flags: int
    part: int
    parts: int
    seq_ack: int
    cycle: int
    time_ns: int
    rejected: int
    nodes: tuple


def pack_feedback(fb):
    out = [FB_HEADER_S.pack(FB_MAGIC, VERSION, fb.flags, fb.part, fb.parts, fb.seq_ack,
                            fb.cycle, fb.time_ns, fb.rejected, len(fb.nodes), b"\0\0\0")]
    for n in fb.nodes:
        out.append(FB_NODE_S.pack(n.node, n.nmt, len(n.motors), n.flags))
        out += [FB_MOTOR_S.pack(m.position, m.velocity, m.displacement, m.current, m.status,
                                m.setpoint) for m in n.motors]
    data = b"".join(out)
    if len(data) > MAX_DATAGRAM:
        raise ValueError(f"feedback of {len(data)} bytes: split it into parts")
    return data


def parse_feedback(data):
    """The PC's side: returns the Feedback or raises Reject (reasons short, magic, version,
    length) - a datagram that is not exactly what the layout says is never half-read."""
    if len(data) < FB_HEADER_S.size:
        raise Reject("short", f"{len(data)} bytes < the {FB_HEADER_S.size}-byte header")
    (magic, version, flags, part, parts, seq_ack, cycle, time_ns, rejected, n_nodes,
     _) = FB_HEADER_S.unpack_from(data)
    if magic != FB_MAGIC:
        raise Reject("magic", f"{magic!r}")
    if version != VERSION:
        raise Reject("version", f"{version} (this library speaks {VERSION})")
    if part >= parts:
        raise Reject("length", f"part {part} of {parts}")
    at, nodes = FB_HEADER_S.size, []
    for _k in range(n_nodes):
        if at + FB_NODE_S.size > len(data):
            raise Reject("length", f"{len(data)} bytes, node block at {at} cut off")
        node, nmt, n_motors, nflags = FB_NODE_S.unpack_from(data, at)
        at += FB_NODE_S.size
        if n_motors > MOTORS or at + n_motors * FB_MOTOR_S.size > len(data):
            raise Reject("length", f"node {node}: {n_motors} motor records do not fit")
        motors = tuple(Motor(*FB_MOTOR_S.unpack_from(data, at + i * FB_MOTOR_S.size))
                       for i in range(n_motors))
        at += n_motors * FB_MOTOR_S.size
        nodes.append(Node(node, nmt, nflags, motors))
    if at != len(data):
        raise Reject("length", f"{len(data)} bytes, the layout says {at}")
    return Feedback(flags, part, parts, seq_ack, cycle, time_ns, rejected, tuple(nodes))


@dataclass(frozen=True)
class SdoRequest:
    op: int                 # SDO_OPS
    node: int
    index: int
    sub: int
    tag: int = 0
    value: int = 0
    width: int = 0          # the value's bytes; write: one of SDO_WIDTHS; read: 0


@dataclass(frozen=True)
class SdoResult:
    op: int
    node: int
    status: int             # index into SDO_STATUS
    tag: int
    index: int
    sub: int
    width: int = 0
    abort: int = 0
    value: int = 0


def pack_sdo_request(r):
    return SDO_REQUEST_S.pack(SDO_MAGIC, VERSION, r.op, r.node, r.width, r.tag % 2 ** 32,
                              r.index, r.sub, 0, r.value % 2 ** 64)


def parse_sdo_request(data, nodes=range(1, 240)):
    """The MN's rules for an SDO request (the firmware parser is tested against it): returns
    the SdoRequest or raises Reject(one of SDO_REJECTS). The magic is the dispatcher's (a
    datagram without RBYS is a command)."""
    if len(data) != SDO_REQUEST_S.size:
        raise Reject("sdo_length", f"{len(data)} bytes, an SDO request has {SDO_REQUEST_S.size}")
    magic, version, op, node, width, tag, index, sub, res, value = SDO_REQUEST_S.unpack(data)
    if magic != SDO_MAGIC:
        raise Reject("magic", f"{magic!r}")
    if version != VERSION:
        raise Reject("sdo_version", f"{version} (this MN speaks {VERSION})")
    if op not in SDO_OPS:
        raise Reject("sdo_op", f"{op}")
    if node not in nodes:
        raise Reject("sdo_node", f"node {node} is not a configured CN")
    if (op == 1 and (width not in SDO_WIDTHS or (width < 8 and value >> (8 * width)))) or \
            (op == 0 and (width or value)):
        raise Reject("sdo_width", f"{SDO_OPS[op]} of width {width}, value 0x{value:x}")
    if op == 1 and index in SDO_MOTOR_OBJECTS:
        raise Reject("sdo_motor", f"0x{index:04x} is the motor service's (a command)")
    if res:
        raise Reject("sdo_reserved", f"0x{res:02x}")
    return SdoRequest(op, node, index, sub, tag, value, width)


def pack_sdo_result(r):
    return SDO_RESULT_S.pack(SDR_MAGIC, VERSION, r.op, r.node, r.status, r.tag, r.index,
                             r.sub, r.width, r.abort, r.value)


def parse_sdo_result(data):
    """The PC's side: returns the SdoResult or raises Reject (short/magic/version/length)."""
    if len(data) < 5:
        raise Reject("short", f"{len(data)} bytes")
    if data[:4] != SDR_MAGIC:
        raise Reject("magic", f"{data[:4]!r}")
    if data[4] != VERSION:
        raise Reject("version", f"{data[4]} (this library speaks {VERSION})")
    if len(data) != SDO_RESULT_S.size:
        raise Reject("length", f"{len(data)} bytes, an SDO result has {SDO_RESULT_S.size}")
    _m, _v, op, node, status, tag, index, sub, width, abort, value = SDO_RESULT_S.unpack(data)
    if status >= len(SDO_STATUS):
        raise Reject("length", f"status {status}")
    return SdoResult(op, node, status, tag, index, sub, width, abort, value)


# ---- generators -------------------------------------------------------------------------

HEADER = "Generated from software/host/protocol.py. Do not edit."
_CTYPE = {"B": "uint8_t", "H": "uint16_t", "I": "uint32_t", "Q": "uint64_t", "b": "int8_t",
          "h": "int16_t", "i": "int32_t"}


def _offsets(table):
    at = 0
    for name, code, meaning in table:
        size = struct.calcsize("<" + code)
        yield name, code, meaning, at, size
        at += size


def c_header():
    """host_proto.h: sizes, offsets (HOST_<TABLE>_<FIELD>) and constants; the firmware
    reads fields by offset (no packed structs: the layout is this file's, not the C
    compiler's)."""
    lines = [f"/* {HEADER} */", "#ifndef HOST_PROTO_H", "#define HOST_PROTO_H", ""]
    consts = {"COMMAND_PORT": COMMAND_PORT, "ETHERBONE_PORT": ETHERBONE_PORT,
              "VERSION": VERSION, "MODE_DISABLE": MODE_DISABLE, "MOTORS": MOTORS,
              "NODES": NODES, "MAX_ENTRIES": MAX_ENTRIES, "WATCHDOG_MS": WATCHDOG_MS,
              "WATCHDOG_MIN": WATCHDOG_RANGE[0], "WATCHDOG_MAX": WATCHDOG_RANGE[1],
              "FEEDBACK_EVERY": FEEDBACK_EVERY, "MAX_DATAGRAM": MAX_DATAGRAM,
              "MAX_COMMAND": MAX_COMMAND, "FB_SAFE": FB_SAFE, "FB_NODE_PRES": FB_NODE_PRES,
              "CMD_MAGIC_WORD": int.from_bytes(CMD_MAGIC, "little"),
              "FB_MAGIC_WORD": int.from_bytes(FB_MAGIC, "little"),
              "SDO_MAGIC_WORD": int.from_bytes(SDO_MAGIC, "little"),
              "SDR_MAGIC_WORD": int.from_bytes(SDR_MAGIC, "little"),
              **{f"SDO_MOTOR_OBJECT{i}": o for i, o in enumerate(SDO_MOTOR_OBJECTS)},
              **{f"SDO_{st.upper()}": i for i, st in enumerate(SDO_STATUS)}}
    lines += [f"#define HOST_{k} {v}u" if v > 0x7FFFFFFF else f"#define HOST_{k} {v}"
              for k, v in consts.items()]
    lines.append("")
    for tname, table in (("CMD", CMD_HEADER), ("ENTRY", CMD_ENTRY), ("FB", FB_HEADER),
                         ("NODE", FB_NODE), ("MOTOR", FB_MOTOR), ("SDOQ", SDO_REQUEST),
                         ("SDOR", SDO_RESULT)):
        total = 0
        for name, code, meaning, at, size in _offsets(table):
            lines.append(f"#define HOST_{tname}_{name.upper()} {at}  /* {size} B: {meaning} */")
            total = at + size
        lines += [f"#define HOST_{tname}_SIZE {total}", ""]
    lines.append("enum host_reject {")
    lines += [f"\tHOST_REJ_{r.upper()}," for r in REJECTS]
    lines += ["\tHOST_REJ_COUNT", "};", "#define HOST_REJECT_NAMES \\"]
    lines.append("\t{" + ", ".join(f'"{r}"' for r in REJECTS) + "}")
    lines += ["", "enum host_sdo_reject {"]
    lines += [f"\tHOST_SREJ_{r[4:].upper()}," for r in SDO_REJECTS]
    lines += ["\tHOST_SREJ_COUNT", "};", "#define HOST_SDO_REJECT_NAMES \\"]
    lines.append("\t{" + ", ".join(f'"{r}"' for r in SDO_REJECTS) + "}")
    lines += ["", "#endif", ""]
    return "\n".join(lines)


def md_tables():
    """The layout tables of docs/host.md (a test checks the docs hold exactly these)."""
    out = []
    for title, table in (("Command header", CMD_HEADER), ("Command entry", CMD_ENTRY),
                         ("Feedback header", FB_HEADER), ("Feedback node block", FB_NODE),
                         ("Feedback motor record", FB_MOTOR), ("SDO request", SDO_REQUEST),
                         ("SDO result", SDO_RESULT)):
        rows = list(_offsets(table))
        size = rows[-1][3] + rows[-1][4]
        out += [f"{title} ({size} bytes):", "", "| offset | field | type | meaning |",
                "|---:|---|---|---|"]
        for name, code, meaning, at, sz in rows:
            typ = f"{sz} bytes" if code.endswith("s") else _CTYPE[code]
            out.append(f"| {at} | `{name}` | {typ} | {meaning} |")
        out.append("")
    out.append("Reject reasons (counted at the MN): " + ", ".join(f"`{r}`" for r in REJECTS)
               + ".")
    out.append("")
    out.append("SDO request reject reasons (counted at the MN, no answer): "
               + ", ".join(f"`{r}`" for r in SDO_REJECTS) + ". SDO result status: "
               + ", ".join(f"{i} `{st}`" for i, st in enumerate(SDO_STATUS)) + ".")
    return "\n".join(out) + "\n"


def main(argv):
    gens = {"c": c_header, "md": md_tables}
    if len(argv) != 3 or argv[1] not in gens:
        print(f"usage: {os.path.basename(argv[0])} c|md OUT", file=sys.stderr)
        return 2
    text = gens[argv[1]]()
    with open(argv[2], "w") as f:
        f.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
