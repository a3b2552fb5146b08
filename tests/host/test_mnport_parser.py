"""The MN firmware's parsers (software/firmware/pl_host.c host_parse, host_sdo_parse) against
the reference rules (software/host/protocol.py parse_command, parse_sdo_request): compiled for
this machine with gcc and called through ctypes on thousands of random and mutated datagrams;
the verdict (accepted, or the reject reason) and every accepted field and entry must agree
bit-exactly.
"""
import ctypes
import os
import random
import shutil
import subprocess
import sys

import pytest

from soc.base import FIRMWARE_DIR, REPO
from software.host import protocol as P

N_RANDOM = 6000


class _Cmd(ctypes.Structure):
    _fields_ = [("seq", ctypes.c_uint32), ("count", ctypes.c_uint8),
                ("feedback_every", ctypes.c_uint8), ("watchdog_ms", ctypes.c_uint16)]


class _Entry(ctypes.Structure):
    _fields_ = [("node", ctypes.c_uint8), ("motor", ctypes.c_uint8), ("mode", ctypes.c_uint8),
                ("setpoint", ctypes.c_int32)]


class _Sdo(ctypes.Structure):       # struct host_sdo (pl_host.h), the C compiler's layout
    _fields_ = [("op", ctypes.c_uint8), ("node", ctypes.c_uint8), ("width", ctypes.c_uint8),
                ("sub", ctypes.c_uint8), ("index", ctypes.c_uint16), ("tag", ctypes.c_uint32),
                ("value", ctypes.c_uint64)]


@pytest.fixture(scope="module")
def fw(tmp_path_factory):
    if not shutil.which("gcc"):
        pytest.skip("no gcc for the host")
    d = tmp_path_factory.mktemp("pl_host")
    # the header the firmware build generates (software/firmware/Makefile)
    subprocess.run([sys.executable, os.path.join(REPO, "software", "host", "protocol.py"), "c",
                    str(d / "host_proto.h")], check=True)
    so = d / "pl_host.so"
    subprocess.run(["gcc", "-O1", "-Wall", "-Werror", "-shared", "-fPIC", "-DHOST_PARSER_ONLY",
                    f"-I{d}", f"-I{FIRMWARE_DIR}", "-o", str(so),
                    os.path.join(FIRMWARE_DIR, "pl_host.c")], check=True)
    lib = ctypes.CDLL(str(so))
    lib.host_parse.restype = ctypes.c_int
    lib.host_parse.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_int, ctypes.c_uint32,
                               ctypes.c_char_p, ctypes.c_int, ctypes.POINTER(_Cmd)]
    lib.host_entry.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.POINTER(_Entry)]
    lib.host_sdo_parse.restype = ctypes.c_int
    lib.host_sdo_parse.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_int,
                                   ctypes.POINTER(_Sdo)]
    return lib


def _firmware(lib, data, last_seq, nodes):
    cmd = _Cmd()
    ids = bytes(nodes)
    r = lib.host_parse(data, len(data), last_seq is not None, (last_seq or 0) % 2 ** 32,
                       ids, len(ids), ctypes.byref(cmd))
    if r != -1:
        return P.REJECTS[r]
    entries = []
    for k in range(cmd.count):
        e = _Entry()
        lib.host_entry(data, k, ctypes.byref(e))
        entries.append(P.Entry(e.node, e.motor, e.mode, e.setpoint))
    return P.Command(cmd.seq, tuple(entries), cmd.feedback_every, cmd.watchdog_ms)


def _reference(data, last_seq, nodes):
    try:
        return P.parse_command(data, last_seq, nodes)
    except P.Reject as e:
        return e.reason


def _valid(rng, nodes):
    entries = [P.Entry(rng.choice(nodes), rng.randrange(P.MOTORS),
                       rng.choice([0, 1, 2, 3, P.MODE_DISABLE]),
                       rng.randrange(-2 ** 31, 2 ** 31))
               for _ in range(rng.choice([0, 1, 2, 12, rng.randrange(P.MAX_ENTRIES + 1)]))]
    wd = rng.choice([0, P.WATCHDOG_RANGE[0], P.WATCHDOG_RANGE[1], rng.randrange(10, 10001)])
    return P.pack_command(P.Command(rng.randrange(2 ** 32), tuple(entries),
                                    rng.randrange(256), wd))


def _mutate(rng, data):
    data = bytearray(data)
    for _ in range(rng.choice([1, 1, 2, 3])):
        op = rng.randrange(6)
        if op == 0 and data:                         # one byte anywhere
            data[rng.randrange(len(data))] = rng.randrange(256)
        elif op == 1 and len(data) > 16:             # a field of an entry
            k = rng.randrange(16, len(data))
            data[k] = rng.choice([0, 1, 3, 4, 11, 12, 254, 255, rng.randrange(256)])
        elif op == 2:                                # the count
            if len(data) > 5:
                data[5] = rng.choice([0, 1, P.MAX_ENTRIES, P.MAX_ENTRIES + 1, 255])
        elif op == 3:                                # cut or extend
            n = rng.randrange(0, len(data) + 40)
            data = data[:n] if n <= len(data) else data + bytes(rng.randrange(256)
                                                               for _ in range(n - len(data)))
        elif op == 4 and len(data) >= 14:            # watchdog near its limits
            v = rng.choice([0, 1, 9, 10, 10000, 10001, 65535])
            data[12:14] = v.to_bytes(2, "little")
        elif op == 5:                                # oversized / random garbage
            data = bytearray(rng.randrange(256) for _ in range(rng.choice(
                [P.MAX_COMMAND, P.MAX_COMMAND + 1, rng.randrange(1100)])))
    return bytes(data)


def test_firmware_parser_agrees_with_reference(fw):
    rng = random.Random(15)
    seen = {}
    for i in range(N_RANDOM):
        nodes = sorted(rng.sample(range(1, 240), rng.randrange(1, 9)))
        data = _valid(rng, nodes)
        if i % 4:
            data = _mutate(rng, data)
        seq = int.from_bytes(data[8:12], "little") if len(data) >= 12 else 0
        last = rng.choice([None, seq, seq - 1, seq + 1, seq - 2 ** 31, seq - 2 ** 31 + 1,
                           rng.randrange(2 ** 32)])
        if last is not None:
            last %= 2 ** 32
        ref, got = _reference(data, last, nodes), _firmware(fw, data, last, nodes)
        assert got == ref, (data.hex(), last, nodes)
        key = ref if isinstance(ref, str) else "accepted"
        seen[key] = seen.get(key, 0) + 1
    # the generator reaches every verdict (else the comparison proves less than it says)
    assert set(seen) == set(P.REJECTS) | {"accepted"}, seen


def _sdo_valid(rng, nodes):
    op = rng.randrange(2)
    width = rng.choice(P.SDO_WIDTHS) if op else 0
    value = rng.randrange(2 ** (8 * width)) if op else 0
    index = rng.choice([0x1018, 0x1006, 0x6100, *P.SDO_MOTOR_OBJECTS, rng.randrange(2 ** 16)])
    return P.pack_sdo_request(P.SdoRequest(op, rng.choice(nodes), index, rng.randrange(256),
                                           rng.randrange(2 ** 32), value, width))


def _sdo_mutate(rng, data):
    data = bytearray(data)
    for _ in range(rng.choice([1, 1, 2])):
        k = rng.randrange(5)
        if len(data) < P.SDO_REQUEST_S.size and k < 4:   # cut already: cut or extend again
            k = 4
        if k == 0:                                    # one byte after the magic
            data[rng.randrange(4, len(data))] = rng.randrange(256)
        elif k == 1:                                  # op, node, width near their limits
            data[rng.choice([5, 6, 7])] = rng.choice([0, 1, 2, 3, 4, 7, 8, 9, 255])
        elif k == 2:                                  # the value: fits its width or not
            data[16:24] = rng.choice([0, 1, 255, 256, 2 ** 16, 2 ** 32, 2 ** 63]).to_bytes(
                8, "little")
        elif k == 3:                                  # the index: a motor object or not
            data[12:14] = rng.choice([*P.SDO_MOTOR_OBJECTS, 0x6002, 0x5FFF]).to_bytes(
                2, "little")
        elif k == 4:                                  # cut or extend
            n = rng.randrange(4, len(data) + 8)
            data = data[:n] if n <= len(data) else data + bytes(n - len(data))
    return bytes(data)


def test_firmware_sdo_parser_agrees_with_reference(fw):
    rng = random.Random(16)
    seen = {}
    for i in range(N_RANDOM // 2):
        nodes = sorted(rng.sample(range(1, 240), rng.randrange(1, 9)))
        data = _sdo_valid(rng, nodes)
        if i % 3:
            data = _sdo_mutate(rng, data)
        try:
            ref = P.parse_sdo_request(data, nodes)
        except P.Reject as e:
            ref = e.reason
        q, ids = _Sdo(), bytes(nodes)
        r = fw.host_sdo_parse(data, len(data), ids, len(ids), ctypes.byref(q))
        got = P.SDO_REJECTS[r] if r != -1 else P.SdoRequest(q.op, q.node, q.index, q.sub,
                                                            q.tag, q.value, q.width)
        assert got == ref, (data.hex(), nodes)
        key = ref if isinstance(ref, str) else "accepted"
        seen[key] = seen.get(key, 0) + 1
    assert set(seen) == set(P.SDO_REJECTS) | {"accepted"}, seen
