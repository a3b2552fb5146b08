"""The MN's host port in the plnet model (the same build as tests/powerlink/test_plnet.py,
tests/plnet_model.py): the model runs inside a network namespace this module creates, the
host port on a TAP there (LiteX's ethernet sim module, address SIM_PC_IP for the "PC"), the
"PC" is a UDP socket opened inside the namespace (ns_socket). NETWORK RULE: nothing touches
the machine's own namespace.

Speed: ~25 k clocks per wall second, so one 400 us POWERLINK cycle is ~0.8 s and 1 ms of MN
time ~2 s; watchdog times below are short in MN time for that reason. Frame-level facts are
asserted in the hub's capture (clock-exact), not through the slow console.
"""
import os
import socket
import subprocess
import sys
import threading
import time

import pytest

from cores.powerlink import frames as plf
from cores.powerlink.pcap import read_pcap
from sim.powerlink.netns import NsConsole, PlNet, ns_socket
from soc.hostport import MN_HOST_IP, SIM_PC_IP
from software.host import protocol as P
from tests import plnet_model
from tests.powerlink.conftest import cn_lines, kv, wait_for

PORT = 2480                    # consoles inside the namespace: MN, CN k on PORT + k
CNS = (1, 2)                   # booted by the MN (two: a shorter boot; 3..5 stay idle)
CYCLE_US = 400
TAP = "hosttap0"
PWM = 4000                     # MyoControl PWM units


class _Console(NsConsole):
    def command(self, line, timeout=60.0):      # ~75 console characters per wall second
        return super().command(line, timeout)

    cmd = command


@pytest.fixture(scope="module")
def mn():
    if os.geteuid() != 0:
        pytest.skip("the host port test needs root (network namespace, TAP)")
    build = plnet_model.build()
    work = os.path.join(os.path.dirname(build), "mnport-test")
    with PlNet(build, work, 0) as net:
        log = open(os.path.join(work, "vsim.log"), "w")
        proc = __import__("targets.plnet", fromlist=["run"]).run(
            build, port=PORT, pcap=os.path.join(work, "capture.pcap"), netns=net.ns,
            host_tap=TAP, workdir=os.path.join(work, "run"), stdout=log,
            stderr=subprocess.STDOUT, start_new_session=True)
        try:
            con = _Console(net.ns, PORT, timeout=60)
            # the banner's prompt, with no input before it: a newline sent while the model
            # boots (Console.wait_prompt) was seen to leave its console dead for good
            con.read_until_prompt(120)
            sock = ns_socket(net.ns, socket.AF_INET, socket.SOCK_DGRAM, bind=("0.0.0.0", 0))
            sock.settimeout(0.2)
            yield net, con, sock, os.path.join(work, "capture.pcap"), build
        finally:
            os.killpg(proc.pid, 9)
            proc.wait()
            log.close()


def _send(sock, data):
    sock.sendto(data, (MN_HOST_IP, P.COMMAND_PORT))


def _drain(sock):
    while True:
        try:
            sock.recv(2048)
        except socket.timeout:
            return


def _feedback(sock, until, timeout=60.0, what="feedback"):
    """Feedback datagrams until one satisfies ``until`` (returns it)."""
    deadline = time.time() + timeout
    last = None
    while time.time() < deadline:
        try:
            data = sock.recv(2048)
        except socket.timeout:
            continue
        last = P.parse_feedback(data)
        if until(last):
            return last
    pytest.fail(f"no {what} in {timeout} s; last: {last}")


def _cycles(sock, n=2):
    """Waits for n more feedback datagrams: the MN firmware has passed its loop since (a
    wall-clock pause would depend on the machine's load)."""
    _drain(sock)
    for _ in range(n):
        _feedback(sock, lambda f: True)


def _motor(fb, node, m):
    return next(n for n in fb.nodes if n.node == node).motors[m]


def _preqs(pcap, node, n0=0):
    """(setpoint, mode) of motor records of every PReq to ``node`` in the capture from n0."""
    out = []
    for f in read_pcap(pcap)[n0:]:
        if f.data[14] == plf.MT_PREQ and f.data[15] == node:
            out.append(plf.unpack_setpoints(f.data[24:24 + plf.PREQ_PAYLOAD]))
    return out


def test_etherbone_lists_the_registers(mn):
    """LiteX's own tools over the host port: litex_server --udp and litex_cli --regs."""
    net, con, sock, pcap, build = mn
    bindir = os.path.dirname(sys.executable)          # the venv's LiteX tools
    srv = subprocess.Popen(["ip", "netns", "exec", net.ns, os.path.join(bindir, "litex_server"),
                            "--udp", "--udp-ip", MN_HOST_IP, "--udp-port",
                            str(P.ETHERBONE_PORT)],
                           stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    cli = ["ip", "netns", "exec", net.ns, os.path.join(bindir, "litex_cli"), "--csr-csv",
           os.path.join(build, "csr.csv")]
    try:
        for _ in range(20):                 # the server listens after a moment
            time.sleep(1)
            r = subprocess.run(cli + ["--ident"], capture_output=True, text=True, timeout=120)
            if r.returncode == 0:
                break
        assert "Roboy POWERLINK MN (plnet)" in r.stdout, r.stdout + r.stderr
        r = subprocess.run(cli + ["--regs"], capture_output=True, text=True, timeout=300)
        regs = {ln.split()[-1]: int(ln.split()[2], 16) for ln in r.stdout.splitlines()
                if ln.startswith("0x")}
        with open(os.path.join(build, "csr.csv")) as f:
            names = {ln.split(",")[1] for ln in f if ln.startswith("csr_register,")}
        assert names <= set(regs), sorted(names - set(regs))[:10]
        assert regs["ctrl_scratch"] == 0x12345678       # LiteX's reset value: a real read
    finally:
        srv.kill()
        srv.wait()


def test_network_up(mn):
    net, con, sock, pcap, build = mn
    con.command(f"pl mn {CYCLE_US} -r 1000 {' '.join(map(str, CNS))}")
    wait_for("CNs OPERATIONAL", lambda: [v.get("state") for v in cn_lines(con).values()]
             == ["OPERATIONAL"] * len(CNS), 600, interval=3.0)


def test_command_moves_a_motor(mn):
    """A command sets CN 1's motor 3 to PWM 4000 (MyoControl's PWM mode: no controller gains
    needed; the virtual board turns ~150 ticks/ms): the next PReqs carry it, the feedback
    acknowledges the seq, shows the setpoint sent and the motor's position moving."""
    net, con, sock, pcap, build = mn
    _send(sock, P.pack_command(P.Command(1, (P.Entry(1, 3, 3, PWM),), 1, 10000)))
    fb = _feedback(sock, lambda f: f.seq_ack == 1 and _motor(f, 1, 3).setpoint == PWM)
    assert fb.parts == 1 and fb.part == 0 and [n.node for n in fb.nodes] == list(CNS)
    assert all(n.nmt == 0xFD and len(n.motors) == P.MOTORS for n in fb.nodes)
    assert not fb.flags & P.FB_SAFE
    # the MyoControl board follows: mode 3 in the PRes status, the position moves
    fb = _feedback(sock, lambda f: (_motor(f, 1, 3).status >> 4) & 3 == 3, what="mode 3")
    p0 = _motor(fb, 1, 3).position
    fb = _feedback(sock, lambda f: _motor(f, 1, 3).position != p0, what="position moving")
    # the capture: the PReqs to CN 1 carry (PWM, mode 3) for motor 3, the other motors 0
    sp = _preqs(pcap, 1)
    assert sp and sp[-1][3] == (PWM, 3) and sp[-1][0] == (0, 0), sp[-1]
    # time and cycle count advance with the MN's cycle
    f1 = _feedback(sock, lambda f: True)
    f2 = _feedback(sock, lambda f: f.cycle > f1.cycle)
    assert (f2.time_ns - f1.time_ns) == (f2.cycle - f1.cycle) * CYCLE_US * 1000


def test_bad_datagrams_are_counted_and_harmless(mn):
    """One datagram for every reject reason (and one the gateware drops as too long): each
    counted under its reason, none moves a setpoint."""
    net, con, sock, pcap, build = mn
    before = kv(con.command("pl host"))
    seq = int(before["seq"])
    good = P.pack_command(P.Command(seq + 1, (P.Entry(1, 3, 1, 999),), 1, 10000))
    hdr = bytearray(good[:16])

    def cmd(**kw):
        d = bytearray(good)
        for off, val in kw.values():
            d[off] = val
        return bytes(d)
    bad = {
        "short": good[:15],
        "magic": cmd(m=(0, ord("X"))),
        "version": cmd(v=(4, 2)),
        "length": good + b"\0",
        "oversized": bytes(hdr) + bytes(P.MAX_COMMAND),
        "stale": P.pack_command(P.Command(seq, (P.Entry(1, 3, 1, 999),), 1, 10000)),
        "flags": cmd(f=(7, 1)),
        "node": cmd(n=(16, 9)),
        "motor": cmd(m=(17, 12)),
        "mode": cmd(m=(18, 7)),
        "watchdog": cmd(w=(12, 5), w2=(13, 0)),
        "reserved": cmd(r=(19, 1)),
    }
    for reason, data in bad.items():
        with pytest.raises(P.Reject) as e:
            P.parse_command(data, seq, CNS)
        assert e.value.reason == reason
        _send(sock, data)
        _cycles(sock)                       # one datagram in the mailbox at a time
    _send(sock, bytes(1100))                # longer than the RX buffer: dropped in gateware
    _cycles(sock)
    after = kv(con.command("pl host"))
    for reason in P.REJECTS:
        assert int(after[reason]) == int(before[reason]) + 1, (reason, before, after)
    assert int(after["accepted"]) == int(before["accepted"])
    assert int(after["gw_long"]) == int(before["gw_long"]) + 1
    assert int(after["gw_full"]) == int(before["gw_full"])
    _drain(sock)
    fb = _feedback(sock, lambda f: True)
    assert fb.seq_ack == seq and _motor(fb, 1, 3).setpoint == PWM
    assert fb.rejected >= len(P.REJECTS)
    assert all(s == (PWM, 3) for s in (p[3] for p in _preqs(pcap, 1)[-5:]))


def test_full_mailbox_drops_in_gateware(mn):
    """While the console holds the MN firmware up (a page of output on the cycle-accurate
    UART), the first datagram waits in the mailbox and the next ones are dropped and counted
    in gateware; the waiting one is taken afterwards."""
    net, con, sock, pcap, build = mn
    before = kv(con.command("pl host"))
    seq = int(before["seq"])
    t = threading.Thread(target=con.command, args=("pl stats",))
    t.start()
    time.sleep(1.5)                         # the page is being printed now
    for k in range(1, 4):
        _send(sock, P.pack_command(P.Command(seq + k, (), 1, 0)))   # keep-alives
        time.sleep(0.2)
    t.join()
    after = kv(con.command("pl host"))
    full = int(after["gw_full"]) - int(before["gw_full"])
    taken = int(after["gw_rx"]) - int(before["gw_rx"])
    assert full >= 1 and full + taken == 3, (before, after)
    assert int(after["accepted"]) - int(before["accepted"]) == taken


def test_silent_pc_trips_the_watchdog(mn):
    """A command with a 10 ms watchdog, then silence: every motor the PC commanded gets
    MODE_DISABLE in the PReq (mode 255 in the capture), the feedback carries FB_SAFE."""
    net, con, sock, pcap, build = mn
    seq = int(kv(con.command("pl host"))["seq"]) + 1
    n0 = len(read_pcap(pcap))
    _send(sock, P.pack_command(P.Command(seq, (P.Entry(2, 0, 0, 100),), 1, 10)))
    fb = _feedback(sock, lambda f: f.seq_ack == seq, what="the command's ack")
    fb = _feedback(sock, lambda f: f.flags & P.FB_SAFE, timeout=120, what="FB_SAFE")
    # the trip is planned into the cycle after the next SoA: a few cycles later the capture
    # holds PReqs with it
    _cycles(sock, 3)
    sp1, sp2 = _preqs(pcap, 1, n0), _preqs(pcap, 2, n0)
    assert sp1[-1][3][1] == P.MODE_DISABLE and sp2[-1][0][1] == P.MODE_DISABLE
    assert sp1[-1][0][1] == 0                        # never commanded: untouched
    st = con.command("pl host")
    assert "host_watchdog=tripped" in st and int(kv(st)["watchdog_trips"]) == 1, st
    # a new command after the trip is taken with any seq (the PC program restarted)
    _send(sock, P.pack_command(P.Command(1, (), 1, 10000)))
    _feedback(sock, lambda f: f.seq_ack == 1 and not f.flags & P.FB_SAFE, what="recovery")


def _sdo(sock, req, timeout=120.0):
    """Sends an SDO request; returns its result (feedback datagrams on the way are skipped)."""
    _send(sock, P.pack_sdo_request(req))
    deadline = time.time() + timeout
    while time.time() < deadline:
        try:
            data = sock.recv(2048)
        except socket.timeout:
            continue
        if data[:4] == P.SDR_MAGIC:
            r = P.parse_sdo_result(data)
            if r.tag == req.tag:
                return r
    pytest.fail(f"no SDO result for {req} in {timeout} s")


def _od_default(index, sub, node):
    from software.powerlink import od
    s = next(s for o, s in od.entries() if o.index == index and s.sub == sub)
    return node if s.default == od.NODEID else s.default


def _cycle_timing(frames):
    """SoC periods (clocks) and PReq end -> PRes start per CN (clocks) in a capture slice."""
    soc = [f.start for f in frames if f.data[14] == plf.MT_SOC]
    per = {b - a for a, b in zip(soc, soc[1:])}
    lat = {}
    for a, b in zip(frames, frames[1:]):
        if a.data[14] == plf.MT_PREQ and b.data[14] == plf.MT_PRES:
            lat.setdefault(a.data[15], set()).add(b.start - a.end)
    return per, lat


def test_sdo_reads_and_writes_a_cn_object(mn):
    """The PC reads CN 1's identity (0x1018) and writes/reads back a writable object through
    the MN's SDO client: the SDO frames travel as ASnd in the asynchronous phase (after a SoA,
    never between SoC and SoA), and the SoC period and every CN's PReq -> PRes time stay what
    they were before (clock-exact in the capture)."""
    net, con, sock, pcap, build = mn
    n0 = len(read_pcap(pcap))
    _cycles(sock, 3)
    before = _cycle_timing(read_pcap(pcap)[n0:])
    n1 = len(read_pcap(pcap))
    for tag, sub in ((101, 2), (102, 4)):
        r = _sdo(sock, P.SdoRequest(0, 1, 0x1018, sub, tag))
        assert (r.status, r.op, r.node, r.index, r.sub) == (0, 0, 1, 0x1018, sub), r
        assert (r.value, r.width) == (_od_default(0x1018, sub, 1), 4), r
    # a writable object the running CN does not act on: CFM_VerifyConfiguration's ConfDate
    # (the .cdc's date, checked at boot), changed and put back. (Not 0x1C14, the loss-of-SoC
    # tolerance: 1000 ns written there took CN 2 out of the cycle - the write works, and a
    # PC can break a CN with it, like any configuration tool.)
    old = _sdo(sock, P.SdoRequest(0, 2, 0x1020, 1, 103)).value
    w = _sdo(sock, P.SdoRequest(1, 2, 0x1020, 1, 104, old + 1000, 4))
    assert (w.status, w.abort) == (0, 0), w
    assert _sdo(sock, P.SdoRequest(0, 2, 0x1020, 1, 105)).value == old + 1000
    assert _sdo(sock, P.SdoRequest(1, 2, 0x1020, 1, 106, old, 4)).status == 0
    # a missing object: the CN's abort code (DS 301: object does not exist)
    r = _sdo(sock, P.SdoRequest(0, 1, 0x2345, 0, 107))
    assert (r.status, r.abort) == (P.SDO_STATUS.index("abort"), 0x06020000), r
    fr = read_pcap(pcap)[n1:]
    assert _cycle_timing(fr) == before, (before, _cycle_timing(fr))
    sdo_frames, phase = 0, None
    for f in fr:
        t = f.data[14]
        if t in (plf.MT_SOC, plf.MT_SOA):
            phase = t
        elif t == plf.MT_ASND and f.data[17] == 0x05:          # ASnd service SDO
            sdo_frames += 1
            assert phase == plf.MT_SOA, f"SDO frame at clock {f.start} outside the async phase"
    assert sdo_frames >= 2 * 7                # request + answer per transfer, at least


def test_bad_sdo_requests_are_counted_and_unanswered(mn):
    """A write to a motor object, an unknown node, a wrong width: counted under their
    reasons, no answer, no PReq changed."""
    net, con, sock, pcap, build = mn
    before = kv(con.command("pl host"))
    sp0 = _preqs(pcap, 1)[-1]
    good = P.SdoRequest(1, 1, 0x1C14, 0, 201, 5, 4)
    bad = {"sdo_motor": P.pack_sdo_request(P.SdoRequest(1, 1, 0x6000, 3, 202, 99, 4)),
           "sdo_node": P.pack_sdo_request(P.SdoRequest(0, 3, 0x1018, 1, 203)),
           "sdo_width": P.pack_sdo_request(P.SdoRequest(1, 1, 0x1C14, 0, 204, 5, 3)),
           "sdo_length": P.pack_sdo_request(good)[:20]}
    for reason, data in bad.items():
        with pytest.raises(P.Reject) as e:
            P.parse_sdo_request(data, CNS)
        assert e.value.reason == reason
        _send(sock, data)
        _cycles(sock)
    _drain(sock)
    _cycles(sock, 2)
    after = kv(con.command("pl host"))
    for reason in bad:
        assert int(after[reason]) == int(before[reason]) + 1, (reason, before, after)
    assert int(after["sdo_answered"]) == int(before["sdo_answered"])
    assert all(p == sp0 for p in _preqs(pcap, 1)[-3:])


PC_VETH_IP = "192.168.100.254"    # the PC on the CNs' subnet (DS 301: 192.168.100.<node id>)


def _cn_ip(node):
    return f"192.168.100.{node}"


def _veth_pc(net):
    """The PC (the namespace) on the CNs' subnet; returns a runner of commands in it."""
    def ns(*args, **kw):
        return subprocess.run(["ip", "netns", "exec", net.ns, *args], capture_output=True,
                              text=True, **kw)
    ns("ip", "addr", "replace", f"{PC_VETH_IP}/24", "dev", TAP).check_returncode()  # idempotent
    # the model runs ~2000x slower than real time: an ARP round trip (4-5 POWERLINK cycles)
    # is seconds of wall time, the kernel's 1 s retransmit would give up before it
    ns("sysctl", "-w", f"net.ipv4.neigh.{TAP}.retrans_time_ms=30000").check_returncode()
    return ns


def _veth_frames(frames):
    """Every non-POWERLINK frame of a capture slice with the SoA before it and the SoC after
    it: (frame, soa, next_soc)."""
    out, soa, pending = [], None, []
    for f in frames:
        if f.data[12:14] != b"\x88\xab":
            pending.append((f, soa))
        elif f.data[14] == plf.MT_SOA:
            soa = f
        elif f.data[14] == plf.MT_SOC:
            out += [(p, s, f) for p, s in pending]
            pending = []
    return out


def test_virtual_ethernet_ping_and_udp_reach_the_cns_in_the_async_phase(mn):
    """Requirement 5 (thesis 1.2): ordinary IP between the PC and the CNs on the POWERLINK
    cabling. The PC's own IP stack (Linux ping, UDP sockets in the namespace) reaches CN 1 and
    CN 2 at 192.168.100.<id> through the MN's bridge: ARP, ICMP echo, UDP echo (port 7) and
    ICMP port unreachable (a refused UDP port). On the segment (clock-exact capture) every
    such frame is in an asynchronous phase, ends before the next SoC, and was invited: the
    PC's after a SoA that names the MN (UnspecifiedInvite to 240), a CN's after one that
    names that CN (its PRes had RS > 0). SoC period and PReq -> PRes times are unchanged, also
    under a flood of datagrams from the PC, which the MN throttles and counts."""
    net, con, sock, pcap, build = mn

    ns = _veth_pc(net)
    n0 = len(read_pcap(pcap))
    _cycles(sock, 3)
    before = _cycle_timing(read_pcap(pcap)[n0:])
    cn1 = _Console(net.ns, PORT + 1)
    m0, c0 = kv(con.command("pl veth")), kv(cn1.command("pl veth"))
    n1 = len(read_pcap(pcap))

    # -w: wait for all three (a reply comes seconds of wall time later; without it ping
    # gives up two round-trip times after its last request)
    r = ns("ping", "-n", "-c", "3", "-i", "1", "-w", "300", _cn_ip(1), timeout=600)
    assert r.returncode == 0 and "3 received" in r.stdout, r.stdout + r.stderr
    u = ns_socket(net.ns, socket.AF_INET, socket.SOCK_DGRAM, connect=(_cn_ip(2), 7))
    u.settimeout(120)
    u.send(b"hello roboy")
    assert u.recv(100) == b"hello roboy"
    u.close()
    u = ns_socket(net.ns, socket.AF_INET, socket.SOCK_DGRAM, connect=(_cn_ip(2), 9))
    u.settimeout(120)
    u.send(b"anyone?")
    with pytest.raises(ConnectionRefusedError):      # ICMP port unreachable from CN 2
        u.recv(100)
    u.close()

    # a flood: datagrams to CN 2's echo port as fast as the socket takes them, for 20 s
    u = ns_socket(net.ns, socket.AF_INET, socket.SOCK_DGRAM, connect=(_cn_ip(2), 7))
    u.setblocking(False)
    sent, t_end = 0, time.time() + 20
    while time.time() < t_end:
        try:
            u.send(b"flood %d" % sent)
            sent += 1
        except (BlockingIOError, ConnectionRefusedError):
            time.sleep(0.001)
    u.close()
    # until it has drained (the TAP's queue, LiteEth's two RX slots, CN 2's four-frame queue):
    # the bridge's counters stand still over 8 cycles
    m1 = kv(con.command("pl veth"))
    for _ in range(60):
        _cycles(sock, 8)
        m2 = kv(con.command("pl veth"))
        if (m2["to_segment"], m2["to_pc"]) == (m1["to_segment"], m1["to_pc"]):
            break
        m1 = m2
    c1 = kv(cn1.command("pl veth"))
    fr = read_pcap(pcap)[n1:]
    d = {k: int(m1[k]) - int(m0[k]) for k in m1}
    assert _cycle_timing(fr) == before, (before, _cycle_timing(fr))

    cn_mac = {n: bytes([0x02, 0x52, 0x42, 0x59, 0x00, n]) for n in CNS}
    kinds = {}
    for f, soa, soc in _veth_frames(fr):
        assert soa is not None and soa.data[20] == 0xFF, f"frame at {f.start}: not invited"
        assert f.end < soc.start, f"frame at {f.start} runs into the SoC at {soc.start}"
        src = f.data[6:12]
        node = next((n for n, m in cn_mac.items() if m == src), None)
        assert soa.data[21] == (node if node else 240), \
            f"frame at {f.start} from {src.hex()} after a SoA inviting {soa.data[21]}"
        kinds[(node, f.data[12:14].hex())] = kinds.get((node, f.data[12:14].hex()), 0) + 1
    # ARP both ways (CN 1 and CN 2 were asked), 3 pings + their replies, 2 UDP + echo and
    # unreachable, then the flood's part that got through
    assert kinds.get((None, "0806"), 0) >= 2 and kinds.get((1, "0806"), 0) >= 1, kinds
    assert kinds.get((1, "0800"), 0) >= 3 and kinds.get((2, "0800"), 0) >= 2, kinds
    assert d["to_segment"] == sum(v for (n, _), v in kinds.items() if n is None), (d, kinds)
    assert d["to_pc"] == sum(v for (n, _), v in kinds.items() if n), (d, kinds)
    # throttled: at most one PC frame per cycle reached the segment, the rest was dropped in
    # LiteEth's slots (hw_dropped) and counted; nothing was lost silently on the MN
    cycles = sum(1 for f in fr if f.data[12:14] == b"\x88\xab" and f.data[14] == plf.MT_SOC)
    assert d["to_segment"] <= cycles and d["hw_dropped"] > 0, (d, cycles, sent)
    assert d["late"] == 0 and d["pc_busy"] == 0 and d["from_unknown"] == 0, d
    # every echo reply on the wire is one CN 1 built for a request it got (ping -w sends one
    # a second until three replies are in; a built answer that finds CN 1's async queue full
    # is dropped and counted, async_overrun, and a request can be lost in its RX slots)
    def icmp(typ, src):
        return sum(1 for f, _, _ in _veth_frames(fr) if f.data[12:14] == b"\x08\x00" and
                   f.data[23] == 1 and f.data[34] == typ and (f.data[6:12] == cn_mac[1]) == src)
    built = int(c1["icmp"]) - int(c0["icmp"])
    assert 3 <= icmp(0, True) <= built <= icmp(8, False), (icmp(0, True), built, icmp(8, False))
    assert built - icmp(0, True) <= int(c1["async_overrun"]) - int(c0["async_overrun"]), (c0, c1)
    # the motor service went on: feedback still arrives every cycle
    f1 = _feedback(sock, lambda f: True)
    assert _feedback(sock, lambda f: f.cycle == f1.cycle + 1)


_COMMUDP = """
import sys
from litex.tools.remote.comm_udp import CommUDP
c = CommUDP(sys.argv[1], 1234, csr_csv=sys.argv[2], timeout=60)
c.open()                                   # LiteX's probe: answered with the probe reply
before = c.regs.ctrl_scratch.read()
c.regs.ctrl_scratch.write(0xDEADBEEF)      # refused by the CN: writes never
after = c.regs.ctrl_scratch.read()
print(hex(before), hex(after), hex(c.regs.pl_cn_ctrl.read()))
c.close()
"""


def test_litex_etherbone_reads_a_cn_register_through_the_bridge(mn):
    """LiteX's own Etherbone client (CommUDP, what litex_server --udp runs) in the PC's
    namespace reads CN 1's CSRs at 192.168.100.1 through the MN's bridge, in the async phase:
    ctrl_scratch is LiteX's reset value, pl_cn_ctrl holds its node id and the assist's enable;
    a write is refused by the CN (counted, the register unchanged)."""
    net, con, sock, pcap, build = mn
    ns = _veth_pc(net)
    cn1 = _Console(net.ns, PORT + 1)
    c0 = kv(cn1.command("pl veth"))
    n0 = len(read_pcap(pcap))
    r = ns(sys.executable, "-c", _COMMUDP, _cn_ip(1), os.path.join(build, "cn", "csr.csv"),
           timeout=900)
    assert r.returncode == 0, r.stdout + r.stderr
    before, after, ctrl = (int(v, 16) for v in r.stdout.split())
    assert before == after == 0x12345678, r.stdout
    # pl_cn_ctrl: enable (bit 0) and node id 1 (cores/powerlink/assist_regs.py)
    from cores.powerlink.assist_regs import cn_assist_regs
    lsb = {f.name: at for f, at in cn_assist_regs()["ctrl"].offsets()}
    assert (ctrl >> lsb["enable"]) & 1 == 1 and (ctrl >> lsb["node_id"]) & 0xFF == 1, hex(ctrl)
    c1 = kv(cn1.command("pl veth"))
    assert int(c1["etherbone"]) - int(c0["etherbone"]) == 4        # probe + three reads
    assert int(c1["eb_refused"]) - int(c0["eb_refused"]) == 1      # the write
    for f, soa, soc in _veth_frames(read_pcap(pcap)[n0:]):
        assert soa is not None and soa.data[20] == 0xFF and f.end < soc.start, f.start
