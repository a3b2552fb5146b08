"""The controlling PC against the MN sim's host port: prints ``BENCH <name> <value> <unit>``.

The plnet model (targets/plnet.py: MN with its host port, hub, 5 CNs with 12 virtual
MyoControl motors each) runs inside a network namespace this script creates, the host port on
a TAP there; the "PC" is the project's host library (software/host/client.py) on a UDP socket
opened inside the namespace. NETWORK RULE: nothing touches the machine's own namespace.

Simulated time is the measure. The model runs ~25 k clocks per wall second, so the PC (a few
hundred us of wall time per reaction) answers within a few clocks of simulated time: it stands
for an infinitely fast PC, and what is measured is the MN's and the network's part.

- ``host.motors_at_1khz[cns=N]``: motors (of N x 12) for which every setpoint the PC sent
  is in a PReq on the wire (the capture; the CN's gateware hands the PReq's records to
  MyoControl in the same cycle), each first seen <= 1 ms after the previous one, AND whose
  record reached the PC in every feedback datagram, <= 1 ms of MN time apart, while the PC
  answers every feedback datagram with one command for all N x 12 motors, over ``--cycles``
  cycles; the PRes must show MyoControl in the commanded mode at the end.
- ``host.roundtrip_us`` (median; ``_max``) and ``host.roundtrip_cycles``: feedback of cycle c
  reaches the PC, the PC sends a new setpoint at once, the first feedback showing it (the
  setpoint the PReq carried) is cycle c'; the time is the MN's SoC time of c' minus that of c
  (both datagrams leave the MN at the same point of their cycles, so that offset cancels).
- ``host.soc_jitter_ns[host=idle|loop|flood]``: SoC period max - min in the capture while the
  host port is idle (no datagram at all), during the closed loop, and during a flood of
  malformed datagrams from the PC (as fast as its socket sends: the MN's mailbox holds one,
  drops the rest in gateware and counts them; the firmware rejects what it takes):
  must be 0 like without a host port. ``host.flood_dropped`` / ``host.flood_rejected``: the
  MN's counters for that flood.
- ``host.sdo_read_cycles`` (median): an SDO read of a CN object through the MN's SDO gateway
  (request after a feedback datagram -> the first feedback after the result), in cycles.
- virtual Ethernet (docs/host.md): ``host.veth_echo_cycles`` (median): a UDP echo from the
  PC's own IP stack to CN 1 (192.168.100.1:7) through the MN's bridge and back, in SoCs
  between sending and receiving it; ``host.soc_jitter_ns[host=veth_flood]`` during a flood of
  such datagrams, ``host.veth_flood_to_segment`` (what the MN let onto the segment, at most
  one per cycle) and ``host.veth_flood_dropped`` (dropped in LiteEth's slots and counted).

Usage: .venv/bin/python bench/hostport.py [--cns 5] [--cycle-us 1000] [--cycles 40] [--smoke]
(needs root: network namespace and TAP; uses the model tests/plnet_model.py builds,
build/plnet-test, built first if missing: ~7 min)
"""
import argparse
import os
import re
import socket
import statistics
import subprocess
import sys
import threading
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from cores.powerlink import frames as plf  # noqa: E402
from cores.powerlink.pcap import read_pcap  # noqa: E402
from sim.powerlink.netns import NsConsole, PlNet, ns_socket  # noqa: E402
from software.host import protocol as P  # noqa: E402
from software.host.client import Client  # noqa: E402
from targets import plnet  # noqa: E402
from tests import plnet_model  # noqa: E402

PORT = 2490                # consoles inside the namespace (MN; CN k on PORT + k)
TAP = "hosttap0"
CLK_NS = 20
PWM = 3                    # MyoControl's PWM mode: the virtual board turns without gains
CMD_TIMEOUT_S = 180        # console replies: the simulated UART is cycle-accurate


class Failed(Exception):
    pass


def bench(name, value, unit):
    print(f"BENCH {name} {value:.4g} {unit}", flush=True)


def info(msg):
    print(f"[bench] {msg}", file=sys.stderr, flush=True)


def wait(what, fn, timeout, interval=2.0):
    end = time.time() + timeout
    while time.time() < end:
        v = fn()
        if v:
            return v
        time.sleep(interval)
    raise Failed(f"timeout ({timeout:.0f} s) waiting for {what}")


def kv(text):
    return dict(w.split("=", 1) for w in text.split() if "=" in w)


def operational(pcap, n0, cns):
    """Every CN's latest PRes since the MN's boot after frame n0 says OPERATIONAL."""
    last = plf.cn_states_since_boot(read_pcap(pcap)[n0:])
    return all(last.get(k) == plf.ST_OPERATIONAL for k in cns)


def socs(pcap, n0):
    return [f.start for f in read_pcap(pcap)[n0:] if f.data[14] == plf.MT_SOC]


def jitter_window(pcap, cycles, timeout):
    """SoC period max - min (ns) and the periods over the next ``cycles`` cycles."""
    n0 = len(read_pcap(pcap))
    wait(f"{cycles} cycles", lambda: len(socs(pcap, n0)) > cycles, timeout)
    t = socs(pcap, n0)[:cycles + 1]
    per = [b - a for a, b in zip(t, t[1:])]
    return (max(per) - min(per)) * CLK_NS, sorted(set(per))


def drain(c):
    while c.recv(0.05) is not None:
        pass


def roundtrips(c, targets, n, timeout):
    """n round trips: (us, cycles) each."""
    out = []
    for k in range(n):
        drain(c)
        f0 = c.recv(timeout)
        if f0 is None:
            raise Failed("no feedback datagram")
        v = 1000 + 37 * k + 11                       # not a value any earlier step sent
        c.set_many([(node, m, PWM, v) for node, m in targets])
        end = time.time() + timeout
        s = None
        while time.time() < end and s is None:
            s = c.recv(timeout)
            if s is not None and not all(mo.setpoint == v for mo in s.motors().values()):
                s = None
        if s is None:      # (a silent MN, too: never a round trip left out unseen)
            raise Failed(f"round trip {k}: setpoint {v} not in the feedback")
        fb0, fb1 = f0.feedback, s.feedback
        out.append(((fb1.time_ns - fb0.time_ns) / 1000, fb1.cycle - fb0.cycle))
    return out


def closed_loop(c, targets, cycles, timeout):
    """The PC answers every feedback datagram with a command for every target motor (its
    setpoint: a value new each cycle). Returns the received feedback."""
    got = []
    while len(got) < cycles:
        s = c.recv(timeout)
        if s is None:
            raise Failed(f"feedback stopped after {len(got)} of {cycles} cycles")
        got.append(s.feedback)
        c.set_many([(node, m, PWM, loop_value(s.feedback.cycle)) for node, m in targets])
    return got


def loop_value(cycle):
    """The setpoint the PC answers the feedback of ``cycle`` with: new each cycle (a small
    PWM, +-500 of 4000), apart from every round-trip value."""
    return cycle % 1000 - 500


def motors_at_1khz(pcap, n0, fbs, targets):
    """Motors for which every setpoint the PC sent in the loop (but the last two, still in
    flight) is in a PReq on the wire, each first seen <= 1 ms after the one before, whose
    record was in every feedback datagram (<= 1 ms apart) and whose PRes shows MyoControl in
    the commanded mode at the end."""
    ms = 1_000_000 // CLK_NS
    preqs = [f for f in read_pcap(pcap)[n0:] if f.data[14] == plf.MT_PREQ]
    sent = [loop_value(f.cycle) for f in fbs[:-2]]
    fb_t = [f.time_ns for f in fbs]
    fb_gap = max(b - a for a, b in zip(fb_t, fb_t[1:]))
    records = {}                # node -> [(start, its 12 (setpoint, mode))], unpacked once
    for f in preqs:
        records.setdefault(f.data[15], []).append(
            (f.start, plf.unpack_setpoints(f.data[plf.HDR:plf.HDR + plf.PREQ_PAYLOAD])))
    ok = 0
    for node, m in targets:
        first = {}
        for start, sps in records.get(node, ()):
            first.setdefault(sps[m][0], start)
        t = [first.get(v) for v in sent]
        sp_ok = None not in t and all(0 < b - a <= ms for a, b in zip(t, t[1:]))
        fb_ok = fb_gap <= 1_000_000 and all(any(nd.node == node for nd in f.nodes) for f in fbs)
        last = next(nd for nd in fbs[-1].nodes if nd.node == node).motors[m]
        ok += sp_ok and fb_ok and (last.status >> 4) & 3 == PWM
    return ok, fb_gap


def sdo_cycles(sock, n, timeout):
    """n SDO reads of CN 1's 0x1018/2 through the MN: MN cycles from the feedback after
    which the request left to the first feedback after its result came (an upper bound).
    On the raw socket, not Client.sdo_read: the figure needs the order of result and
    feedback datagrams, which the client hides (it keeps feedback aside during a call)."""
    out = []
    sock.settimeout(timeout)
    for k in range(n):
        f0 = None
        while f0 is None:
            d = sock.recv(2048)
            f0 = P.parse_feedback(d) if d[:4] == P.FB_MAGIC else None
        sock.sendto(P.pack_sdo_request(P.SdoRequest(0, 1, 0x1018, 2, 900 + k)),
                    (P.MN_HOST_IP, P.COMMAND_PORT))
        res = None
        while True:
            d = sock.recv(2048)
            if d[:4] == P.SDR_MAGIC:
                res = P.parse_sdo_result(d)
                if res.status:
                    raise Failed(f"SDO read: {P.SDO_STATUS[res.status]} {res}")
            elif d[:4] == P.FB_MAGIC and res is not None:
                out.append(P.parse_feedback(d).cycle - f0.cycle)
                break
    return out


def flood(sock, stop):
    junk = bytes(64)                                 # magic 0: rejected as "magic"
    n = 0
    while not stop.is_set():
        try:
            sock.sendto(junk, (P.MN_HOST_IP, P.COMMAND_PORT))
            n += 1
        except OSError:                              # the TAP's queue is full: go on
            time.sleep(0.001)
    return n


def flooded(fn, sock, pcap, cycles, per_cycle_s):
    """SoC jitter over ``cycles`` cycles while a thread runs fn(sock, stop) (a flood; it
    returns how many it sent): (jitter ns, periods, sent). The socket is closed after."""
    stop, sent = threading.Event(), []
    th = threading.Thread(target=lambda: sent.append(fn(sock, stop)))
    th.start()
    try:
        j, per = jitter_window(pcap, cycles, per_cycle_s * cycles + 60)
    finally:
        stop.set()
        th.join()
        sock.close()
    return j, per, sent[0]


VETH_PC_IP, VETH_CN1 = "192.168.100.254", ("192.168.100.1", 7)


def veth_setup(ns):
    """The PC on the CNs' subnet; the kernel's ARP retransmit stretched to the model's speed
    (an ARP round trip is seconds of wall time)."""
    for cmd in (["ip", "addr", "replace", f"{VETH_PC_IP}/24", "dev", TAP],
                ["sysctl", "-w", f"net.ipv4.neigh.{TAP}.retrans_time_ms=30000"]):
        subprocess.run(["ip", "netns", "exec", ns, *cmd], check=True, capture_output=True)


def veth_echoes(ns, pcap, n, timeout):
    """SoCs between sending a UDP echo to CN 1 and receiving it, n times (the first one also
    resolves CN 1's address: not counted)."""
    u = ns_socket(ns, socket.AF_INET, socket.SOCK_DGRAM, connect=VETH_CN1)
    u.settimeout(timeout)
    out = []
    try:
        for k in range(n + 1):
            n0 = len(read_pcap(pcap))
            u.send(b"echo %d" % k)
            while u.recv(100) != b"echo %d" % k:
                pass
            if k:
                out.append(len(socs(pcap, n0)))
    finally:
        u.close()
    return out


def veth_flood(sock, stop):
    n = 0
    while not stop.is_set():
        try:
            sock.send(b"flood")
            n += 1
        except OSError:                              # the TAP's queue is full: go on
            time.sleep(0.001)
    return n


def run(args, build, work):
    cns = list(range(1, args.cns + 1))
    targets = [(n, m) for n in cns for m in range(P.MOTORS)]
    per_cycle_s = args.cycle_us * 50 / 20000 + 5     # wall time of one cycle, generously
    failed = False
    with PlNet(build, work, 0) as net:
        log = open(os.path.join(work, "vsim.log"), "w")
        pcap = os.path.join(work, "capture.pcap")
        proc = plnet.run(build, port=PORT, pcap=pcap, netns=net.ns, host_tap=TAP,
                         workdir=os.path.join(work, "run"), stdout=log,
                         stderr=subprocess.STDOUT, start_new_session=True)
        w0 = time.time()
        try:
            con = NsConsole(net.ns, PORT, timeout=120)
            con.read_until_prompt(300)
            n0 = len(read_pcap(pcap))
            out = con.command(f"pl mn {args.cycle_us} -r 1000 {' '.join(map(str, cns))}",
                              CMD_TIMEOUT_S)
            if re.search(r"^error", out, re.M):
                raise Failed(f"pl mn: {out.strip()}")
            wait("CNs OPERATIONAL", lambda: operational(pcap, n0, cns), 300 + 300 * len(cns))
            info(f"{len(cns)} CNs OPERATIONAL at {args.cycle_us} us "
                 f"({time.time() - w0:.0f} s wall)")
            j_idle, per = jitter_window(pcap, args.quiet, per_cycle_s * args.quiet + 60)
            info(f"host port idle: SoC periods {per} clocks")
            sock = ns_socket(net.ns, socket.AF_INET, socket.SOCK_DGRAM, bind=("0.0.0.0", 0))
            # watchdog: 10 s of MN time, many wall minutes: never trips during the bench
            with Client(P.MN_HOST_IP, watchdog_ms=10000, feedback_every=1, sock=sock) as c:
                c.wait_ack(c.keepalive(), per_cycle_s * 4 + 30)
                rt = roundtrips(c, targets, args.roundtrips, per_cycle_s * 6 + 30)
                us = sorted(r[0] for r in rt)
                bench("host.roundtrip_us", statistics.median(us), "us")
                bench("host.roundtrip_max_us", us[-1], "us")
                bench("host.roundtrip_cycles", statistics.median(r[1] for r in rt), "cycles")
                n1 = len(read_pcap(pcap))
                t_loop = time.time()
                fbs = closed_loop(c, targets, args.cycles, per_cycle_s * 4 + 30)
                info(f"closed loop: {len(fbs)} cycles in {time.time() - t_loop:.0f} s wall")
                # the loop's window: from its second cycle on (its first command is in flight)
                soc_t = socs(pcap, n1)
                per = [b - a for a, b in zip(soc_t, soc_t[1:])]
                j_loop = (max(per) - min(per)) * CLK_NS
                info(f"closed loop: SoC periods {sorted(set(per))} clocks")
                n_at, gap = motors_at_1khz(pcap, n1, fbs, targets)
                gaps = {b.cycle - a.cycle for a, b in zip(fbs, fbs[1:])}
                info(f"feedback cycle steps {sorted(gaps)}, largest gap {gap / 1000:.0f} us")
                bench(f"host.motors_at_1khz[cns={len(cns)}]", n_at, "motors")
                bench(f"host.motors_at_1khz_ratio[cns={len(cns)}]", n_at / len(targets),
                      "of_all")
                c.stop_keepalive()
                sc = sdo_cycles(c.sock, 2 if args.smoke else 5, per_cycle_s * 20 + 60)
                bench("host.sdo_read_cycles", statistics.median(sc), "cycles")
            before = kv(con.command("pl host", CMD_TIMEOUT_S))
            fsock = ns_socket(net.ns, socket.AF_INET, socket.SOCK_DGRAM, bind=("0.0.0.0", 0))
            j_flood, per, sent = flooded(flood, fsock, pcap, args.quiet, per_cycle_s)
            info(f"flood: {sent} datagrams sent, SoC periods {per} clocks")
            after = kv(con.command("pl host", CMD_TIMEOUT_S))

            def delta(*keys):
                return sum(int(after.get(k, 0)) - int(before.get(k, 0)) for k in keys)
            for name, v in (("idle", j_idle), ("loop", j_loop), ("flood", j_flood)):
                bench(f"host.soc_jitter_ns[host={name}]", v, "ns")
            bench("host.flood_dropped", delta("gw_full", "gw_long"), "datagrams")
            bench("host.flood_rejected", delta(*P.REJECTS), "datagrams")
            if delta("accepted"):
                raise Failed(f"the flood's malformed datagrams were accepted: {before} {after}")
            veth_setup(net.ns)
            ec = veth_echoes(net.ns, pcap, 2 if args.smoke else 5, per_cycle_s * 12 + 60)
            bench("host.veth_echo_cycles", statistics.median(ec), "cycles")
            vb = kv(con.command("pl veth", CMD_TIMEOUT_S))
            fsock = ns_socket(net.ns, socket.AF_INET, socket.SOCK_DGRAM, connect=VETH_CN1)
            fsock.setblocking(False)
            j_veth, per, sent = flooded(veth_flood, fsock, pcap, args.quiet, per_cycle_s)
            va = kv(con.command("pl veth", CMD_TIMEOUT_S))
            info(f"veth flood: {sent} datagrams sent, SoC periods {per} clocks")
            bench("host.soc_jitter_ns[host=veth_flood]", j_veth, "ns")
            for name, key in (("to_segment", "to_segment"), ("dropped", "hw_dropped")):
                bench(f"host.veth_flood_{name}", int(va[key]) - int(vb[key]), "frames")
            clocks = socs(pcap, 0)[-1]
            bench("host.plnet_clocks_per_s", clocks / (time.time() - w0), "clocks/s")
        except Exception as e:         # noqa: BLE001 - reported as a failed case
            print(f"BENCH-FAIL hostport: {type(e).__name__}: {e}", file=sys.stderr, flush=True)
            log.flush()
            print(open(log.name, errors="replace").read()[-1500:], file=sys.stderr)
            failed = True
        finally:
            os.killpg(proc.pid, 9)
            proc.wait()
            log.close()
    return 1 if failed else 0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cns", type=int, default=5, choices=range(1, plnet_model.N + 1),
                    metavar="N", help=f"CNs booted (1..{plnet_model.N}, default 5)")
    ap.add_argument("--cycle-us", type=int, default=1000,
                    help="POWERLINK cycle (us, default 1000)")
    ap.add_argument("--cycles", type=int, default=40,
                    help="closed-loop cycles measured (default 40)")
    ap.add_argument("--roundtrips", type=int, default=8, help="round trips (default 8)")
    ap.add_argument("--quiet", type=int, default=20,
                    help="cycles of each jitter window (idle, flood; default 20)")
    ap.add_argument("--smoke", action="store_true",
                    help="1 CN, 6 closed-loop cycles, 2 round trips, 4-cycle windows")
    a = ap.parse_args()
    if a.smoke:
        a.cns, a.cycles, a.roundtrips, a.quiet = 1, 6, 2, 4
    for name in ("cycle_us", "cycles", "roundtrips", "quiet"):
        if getattr(a, name) < (2 if name != "roundtrips" else 1):
            ap.error(f"--{name.replace('_', '-')} must be at least 2, not {getattr(a, name)}")
    if os.geteuid() != 0:
        print("error: bench/hostport.py needs root (a network namespace and a TAP)",
              file=sys.stderr)
        return 2
    t0 = time.time()
    try:
        build = plnet_model.BUILD
        if not (a.smoke and os.path.exists(os.path.join(build, "gateware", "obj_dir", "Vsim"))):
            build = plnet_model.build()        # --smoke: the model as the tests left it
    except Exception as e:             # noqa: BLE001 - nothing to run
        print(f"BENCH-FAIL hostport.build: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
    info(f"plnet model {build} ready in {time.time() - t0:.0f} s")
    return run(a, build, os.path.join(os.path.dirname(build), "hostport-bench"))


if __name__ == "__main__":
    sys.exit(main())
