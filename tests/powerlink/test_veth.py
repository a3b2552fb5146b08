"""The CN's virtual Ethernet host (software/firmware/pl_veth.c veth_answer), compiled for this
machine with gcc and called through ctypes: ARP (RFC 826), ICMP echo (RFC 792), UDP echo
(RFC 862), Etherbone reads (UDP 1234), destination unreachable for the rest; every rejection
counted under its reason. The answers are checked by independent peers - tshark's dissectors
(checksums verified, request/response matched), LiteX's own Etherbone codec
(litex.tools.remote.etherbone, what litex_server and CommUDP use) - bit-exact where the RFC
fixes every byte, and on thousands of random and mutated frames (never a write beyond the
buffer, every answer well-formed).
"""
import ctypes
import os
import random
import shutil
import struct
import subprocess

import pytest

from cores.powerlink.pcap import write_pcap
from soc.base import FIRMWARE_DIR

MAC = bytes.fromhex("025242590001")          # CN 1 (pl_cn.c cn_start)
IP = bytes([192, 168, 100, 1])              # veth_cn_ip(1)
PC_MAC = bytes.fromhex("aab624697721")
PC_IP = bytes([192, 168, 100, 254])
MAX = 14 + 300                              # the CN's async frame: 14 + its MTU (PL_CN_MTU)
N_FUZZ = 3000
FIELDS = ("rx", "arp", "icmp", "udp_echo", "unreachable", "not_for_us", "bad", "unsupported",
          "too_long", "etherbone", "eb_refused")
CSR_BASE = 0xF0000000                       # the CN's CSR region: what its bus hook reads
_READ_FN = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_uint32, ctypes.POINTER(ctypes.c_uint32))


class _Stats(ctypes.Structure):
    _fields_ = [(f, ctypes.c_uint32) for f in FIELDS]


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    if not shutil.which("gcc"):
        pytest.skip("no gcc for the host")
    so = tmp_path_factory.mktemp("veth") / "pl_veth.so"
    subprocess.run(["gcc", "-O1", "-Wall", "-Werror", "-shared", "-fPIC", "-DVETH_ONLY",
                    f"-I{FIRMWARE_DIR}", "-o", str(so), os.path.join(FIRMWARE_DIR, "pl_veth.c")],
                   check=True)
    lib = ctypes.CDLL(str(so))
    lib.veth_answer.restype = ctypes.c_int
    lib.veth_answer.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                                ctypes.c_char_p, ctypes.c_char_p, ctypes.c_int,
                                ctypes.POINTER(_Stats)]
    return lib


class Host:
    """One CN's host state (its counters) around the C function."""

    def __init__(self, lib, max_len=MAX):
        self.lib, self.max, self.st = lib, max_len, _Stats()

    def answer(self, frame):
        guard = 64
        out = ctypes.create_string_buffer(b"\xA5" * (self.max + guard), self.max + guard)
        n = self.lib.veth_answer(frame, len(frame), MAC, IP, out, self.max,
                                 ctypes.byref(self.st))
        raw = out.raw
        assert 0 <= n <= self.max
        assert raw[self.max:] == b"\xA5" * guard, "written beyond max"
        return raw[:n]

    def counts(self):
        return {f: getattr(self.st, f) for f in FIELDS}


def _csum(data):
    if len(data) % 2:
        data += b"\0"
    s = sum(struct.unpack(f">{len(data) // 2}H", data))
    while s >> 16:
        s = (s & 0xFFFF) + (s >> 16)
    return ~s & 0xFFFF


def ipv4(payload, proto, src=PC_IP, dst=IP, ident=0x1234, flags=0x4000, ttl=64):
    h = struct.pack(">BBHHHBBH4s4s", 0x45, 0, 20 + len(payload), ident, flags, ttl, proto, 0,
                    src, dst)
    h = h[:10] + struct.pack(">H", _csum(h)) + h[12:]
    return h + payload


def eth(payload, etype, dst=MAC, src=PC_MAC):
    return dst + src + struct.pack(">H", etype) + payload


def icmp_echo(ident=0x77, seq=1, data=bytes(range(56)), typ=8):
    m = struct.pack(">BBHHH", typ, 0, 0, ident, seq) + data
    return m[:2] + struct.pack(">H", _csum(m)) + m[4:]


def udp(payload, dport, sport=40000, src=PC_IP, dst=IP, checksum=True):
    u = struct.pack(">HHHH", sport, dport, 8 + len(payload), 0) + payload
    if checksum:
        pseudo = src + dst + struct.pack(">BBH", 0, 17, len(u))
        c = _csum(pseudo + u) or 0xFFFF
        u = u[:6] + struct.pack(">H", c) + u[8:]
    return u


def arp_request(target=IP, op=1):
    return eth(struct.pack(">HHBBH6s4s6s4s", 1, 0x0800, 6, 4, op, PC_MAC, PC_IP, bytes(6),
                           target), 0x0806, dst=b"\xff" * 6)


def ping(**kw):
    return eth(ipv4(icmp_echo(**kw), 1), 0x0800)


def _tshark(frames, tmp_path, *fields, prefs=("ip.check_checksum:TRUE",
                                             "udp.check_checksum:TRUE")):
    pcap = str(tmp_path / "veth.pcap")
    write_pcap(pcap, [(i * 1000, f) for i, f in enumerate(frames)], strip_fcs=False)
    args = ["tshark", "-r", pcap, "-T", "fields", "-E", "separator=|"]
    for p in prefs:
        args += ["-o", p]
    for f in fields:
        args += ["-e", f]
    r = subprocess.run(args, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return [ln.split("|") for ln in r.stdout.splitlines()]


def test_arp_request_for_its_address_is_answered_bit_exactly(lib):
    h = Host(lib)
    req = arp_request() + bytes(18)                         # padded to 60, as on the wire
    want = (PC_MAC + MAC + b"\x08\x06" + struct.pack(">HHBBH", 1, 0x0800, 6, 4, 2) +
            MAC + IP + PC_MAC + PC_IP)
    assert h.answer(req) == want
    assert h.answer(arp_request(target=bytes([192, 168, 100, 2]))) == b""   # CN 2's
    assert h.answer(arp_request(op=2)) == b""                               # a reply
    assert h.counts() == dict.fromkeys(FIELDS, 0) | {"rx": 3, "arp": 1, "not_for_us": 1,
                                                          "unsupported": 1}


def test_ping_is_answered_and_tshark_matches_the_reply(lib, tmp_path):
    h = Host(lib)
    req = ping(ident=0x4242, seq=7, data=b"roboy" * 11)
    rep = h.answer(req)
    assert len(rep) == len(req)
    assert rep[:6] == PC_MAC and rep[6:12] == MAC
    assert rep[26:30] == IP and rep[30:34] == PC_IP                # addresses swapped
    assert rep[34] == 0 and rep[38:] == req[38:]                   # echo reply, id/seq/data
    rows = _tshark([req, rep], tmp_path, "icmp.type", "icmp.checksum.status",
                   "ip.checksum.status", "icmp.resp_to", "_ws.malformed")
    assert rows == [["8", "1", "1", "", ""], ["0", "1", "1", "1", ""]], rows


def test_udp_echo_and_unreachable(lib, tmp_path):
    h = Host(lib)
    echo = eth(ipv4(udp(b"hello roboy", 7), 17), 0x0800)
    nosum = eth(ipv4(udp(b"no checksum", 7, checksum=False), 17), 0x0800)
    port9 = eth(ipv4(udp(b"discard?", 9), 17), 0x0800)
    tcp = eth(ipv4(bytes(20), 6), 0x0800)
    reps = [h.answer(f) for f in (echo, nosum, port9, tcp)]
    assert all(reps)
    assert reps[0][42:] == b"hello roboy" and reps[1][42:] == b"no checksum"
    assert struct.unpack(">HH", reps[0][34:38]) == (7, 40000)      # ports swapped
    # the unreachable quotes the offending IP header and the first 8 bytes after it
    assert reps[2][34:36] == b"\x03\x03" and reps[2][42:] == port9[14:14 + 28]
    assert reps[3][34:36] == b"\x03\x02" and reps[3][42:] == tcp[14:14 + 28]
    rows = _tshark(reps, tmp_path, "udp.checksum.status", "icmp.type", "icmp.code",
                   "icmp.checksum.status", "ip.checksum.status", "_ws.malformed")
    assert rows[0][0] == "1" and rows[1][0] == "1", rows               # both answers summed
    # type, code, ICMP checksum good, both IP headers' checksums good (answer's and quoted)
    assert rows[2][1:5] == ["3", "3", "1", "1,1"], rows
    assert rows[3][1:5] == ["3", "2", "1", "1,1"], rows
    assert not any(r[-1] for r in rows), rows
    assert h.counts()["udp_echo"] == 2 and h.counts()["unreachable"] == 2


def _bad(frame, at, value):
    f = bytearray(frame)
    f[at] = value
    return bytes(f)


def test_every_rejection_is_counted_under_its_reason(lib):
    good = ping()
    other_ip = eth(ipv4(icmp_echo(), 1, dst=bytes([192, 168, 100, 9])), 0x0800)
    frag = eth(ipv4(icmp_echo(), 1, flags=0x2000), 0x0800)             # MF set
    cases = {
        "bad": [good[:13], _bad(good, 24, good[24] ^ 1),                # IP header checksum
                good[:40],                                              # total length > frame
                _bad(good, 40, good[40] ^ 0xFF),                        # ICMP checksum
                eth(ipv4(udp(b"x", 7)[:6] + b"\x12\x34" + b"x", 17), 0x0800),  # UDP checksum
                arp_request()[:30]],
        "not_for_us": [other_ip],
        "unsupported": [frag, eth(ipv4(icmp_echo(typ=13), 1), 0x0800),   # timestamp request
                        eth(bytes(40), 0x86DD)],                        # IPv6
    }
    for reason, frames in cases.items():
        h = Host(lib)
        for f in frames:
            assert h.answer(f) == b"", (reason, f.hex())
        c = h.counts()
        assert c[reason] == len(frames) and c["rx"] == len(frames), (reason, c)
    h = Host(lib, max_len=60)                                           # answer won't fit
    assert h.answer(good) == b"" and h.counts()["too_long"] == 1


def test_fuzz_never_overruns_and_every_answer_is_well_formed(lib, tmp_path):
    rnd = random.Random(15)
    seeds = [ping(), arp_request(), eth(ipv4(udp(b"abc" * 9, 7), 17), 0x0800),
             eth(ipv4(udp(b"q", 53), 17), 0x0800)]
    h = Host(lib)
    answers = []
    for i in range(N_FUZZ):
        f = bytearray(rnd.choice(seeds))
        if i % 3 == 0:
            f = bytearray(rnd.randbytes(rnd.randrange(0, 120)))
        else:
            for _ in range(rnd.randrange(1, 4)):
                if f:
                    f[rnd.randrange(len(f))] = rnd.randrange(256)
            if rnd.random() < 0.2:
                f = f[:rnd.randrange(len(f) + 1)]
        a = h.answer(bytes(f))
        if a:
            answers.append(a)
    c = h.counts()
    assert c["rx"] == N_FUZZ == sum(v for k, v in c.items() if k != "rx"), c
    assert len(answers) == c["arp"] + c["icmp"] + c["udp_echo"] + c["unreachable"] > 100, c
    rows = _tshark(answers, tmp_path, "_ws.malformed", "_ws.expert.severity")
    bad = [i for i, r in enumerate(rows) if r[0] or "8388608" in r[1].split(",")]  # error
    assert not bad, [answers[i].hex() for i in bad[:3]]


@pytest.fixture
def bus(lib):
    """A fake CSR bus behind the Etherbone hook: reads of CSR_BASE.. give addr ^ 0x5A5A5A5A,
    anything else is refused (as the CN's hook refuses non-CSR addresses)."""
    seen = []

    def read(addr, value):
        seen.append(addr)
        if not CSR_BASE <= addr < CSR_BASE + 0x10000 or addr & 3:
            return -1
        value[0] = addr ^ 0x5A5A5A5A
        return 0
    fn = _READ_FN(read)
    hook = ctypes.c_void_p.in_dll(lib, "veth_bus_read")
    hook.value = ctypes.cast(fn, ctypes.c_void_p).value
    yield seen
    hook.value = None


def _eb(records=(), probe=False):
    from litex.tools.remote.etherbone import EtherbonePacket
    pkt = EtherbonePacket(32)
    pkt.pf = int(probe)
    pkt.records = list(records)
    pkt.encode()
    return bytes(pkt.bytes) + (bytes(4) if probe else b"")


def _eb_reads(addrs, ret):
    from litex.tools.remote.etherbone import EtherboneReads, EtherboneRecord
    r = EtherboneRecord(addr_size=4)
    r.reads = EtherboneReads(addr_size=4, base_ret_addr=ret, addrs=list(addrs))
    r.rcount = len(addrs)
    return r


def _eb_decode(frame):
    from litex.tools.remote.etherbone import EtherbonePacket
    pkt = EtherbonePacket(32, frame[42:])
    pkt.decode()
    return pkt


def test_etherbone_reads_come_back_as_litex_decodes_them(lib, bus, tmp_path):
    h = Host(lib)
    addrs = [CSR_BASE + 4 * k for k in (0, 1, 0x300, 0x3FFF)]
    req = eth(ipv4(udp(_eb([_eb_reads(addrs, 0x1234)]), 1234, sport=1234), 17), 0x0800)
    rep = h.answer(req)
    assert struct.unpack(">HH", rep[34:38]) == (1234, 1234)
    pkt = _eb_decode(rep)
    assert (pkt.magic, pkt.version, pkt.pr, pkt.pf) == (0x4E6F, 1, 0, 0)
    (rec,) = pkt.records
    assert (rec.wcount, rec.rcount, rec.writes.base_addr) == (4, 0, 0x1234)
    assert rec.writes.get_datas() == [a ^ 0x5A5A5A5A for a in addrs]
    probe = h.answer(eth(ipv4(udp(_eb(probe=True), 1234), 17), 0x0800))
    assert _eb_decode(probe).pr == 1                  # what CommUDP.probe asserts
    rows = _tshark([rep, probe], tmp_path, "udp.checksum.status", "_ws.malformed")
    assert rows == [["1", ""], ["1", ""]], rows
    assert h.counts()["etherbone"] == 2 and bus == addrs


def test_etherbone_writes_and_foreign_addresses_are_refused(lib, bus):
    from litex.tools.remote.etherbone import EtherboneRecord, EtherboneWrites
    w = EtherboneRecord(addr_size=4)
    w.writes = EtherboneWrites(addr_size=4, base_addr=CSR_BASE, datas=[1])
    w.wcount = 1
    h = Host(lib)
    for payload in (_eb([w]),                                   # a write: never
                    _eb([_eb_reads([CSR_BASE, 0x40000000], 1)]),  # SRAM: not the CSRs
                    _eb([_eb_reads([CSR_BASE + 2], 1)])):        # unaligned
        assert h.answer(eth(ipv4(udp(payload, 1234), 17), 0x0800)) == b""
    assert h.counts()["eb_refused"] == 3
    bad = bytearray(_eb([_eb_reads([CSR_BASE], 1)]))
    bad[0] ^= 1                                                 # magic
    assert h.answer(eth(ipv4(udp(bytes(bad), 1234), 17), 0x0800)) == b""
    long = _eb([_eb_reads([CSR_BASE + 4 * k for k in range(70)], 1)])   # answer > MTU
    assert h.answer(eth(ipv4(udp(long, 1234), 17), 0x0800)) == b""
    c = h.counts()
    assert (c["bad"], c["too_long"], c["etherbone"]) == (1, 1, 0), c


def test_without_the_bus_hook_etherbone_is_a_closed_port(lib):
    h = Host(lib)
    rep = h.answer(eth(ipv4(udp(_eb(probe=True), 1234), 17), 0x0800))
    assert rep[34:36] == b"\x03\x03" and h.counts()["unreachable"] == 1
