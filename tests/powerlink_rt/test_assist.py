"""SoC assists (cores/powerlink/assist.py) on their RMII pins, in the Amaranth simulator.

One testbench per test drives every input of clock t (the pads' RX, LiteEth's TX, csr) from
precomputed schedules, then samples every output of clock t: the numbering of clocks is the
same for inputs and outputs, and the mux's combinational paths are seen without races.
"""
import shutil
import subprocess

import pytest
from amaranth.back import verilog
from amaranth.sim import Simulator

from cores.powerlink import frames
from cores.powerlink.assist import CNAssist, MNAssist, NetTime
from cores.powerlink.cn_responder import CN_ASYNC_GUARD
from cores.powerlink.rmii import IFG_CLOCKS
from cores.powerlink.rxfilter import DELAY
from cores.powerlink.tap import DibitDecoder
from .simhelp import CLK, wire_dibits

MN_MAC = frames.node_mac(frames.NODE_MN)
NODE = 3
FIELDS = ("position", "velocity", "displacement", "current", "status")
SOC_CLOCKS = 4 * (8 + 64)       # a SoC on the wire: preamble+SFD, 60 bytes, FCS


class Line:
    """Frames scheduled on one RMII pin pair (en, d): ``add(start, bytes incl. FCS)``."""

    def __init__(self):
        self.at = {}

    def add(self, start, data):
        d = wire_dibits(data)
        assert not any(t in self.at for t in range(start - 1, start + len(d) + 1)), "overlap"
        self.at.update({start + i: v for i, v in enumerate(d)})
        return start + len(d)       # clock after the last di-bit

    def get(self, t):
        return (1, self.at[t]) if t in self.at else (0, 0)


def bench(dut, n, rx, mac, events=None, sample=None):
    """Run ``n`` clocks; returns the pads' TX per clock [(en, d)] and the clocks at which the
    RX on the mac side differed from the pads (must be none): the same clock for MNAssist,
    rxfilter.DELAY clocks later behind the RX filter (CNAssist; filter off by default)."""
    events = events or {}
    delay = DELAY if hasattr(dut.csr, "rx_filter") else 0
    pads_tx, rx_diff = [], []

    async def tb(ctx):
        for t in range(n):
            en, d = rx.get(t)
            ctx.set(dut.pads.crs_dv, en)
            ctx.set(dut.pads.rxd, d)
            en, d = mac.get(t)
            ctx.set(dut.mac.tx_en, en)
            ctx.set(dut.mac.txd, d)
            if t in events:
                events[t](ctx)
            pads_tx.append((ctx.get(dut.pads.tx_en), ctx.get(dut.pads.txd)))
            if (ctx.get(dut.mac.crs_dv), ctx.get(dut.mac.rxd)) != rx.get(t - delay):
                rx_diff.append(t)
            if sample:
                sample(t, ctx)
            await ctx.tick()

    sim = Simulator(dut)
    sim.add_clock(CLK)
    sim.add_testbench(tb)
    sim.run()
    return pads_tx, rx_diff


def decode(pads_tx):
    dec = DibitDecoder()
    for t, (en, d) in enumerate(pads_tx):
        dec.sample(t, en, d)
    return dec.frames


def assert_raw(pads_tx, start, data):
    """The pads carry exactly this frame's di-bits from ``start`` on, then idle."""
    d = wire_dibits(data)
    assert pads_tx[start - 1][0] == 0
    assert pads_tx[start:start + len(d)] == [(1, v) for v in d]
    assert pads_tx[start + len(d)][0] == 0


def csr_counters(ctx, dut, names):
    return {k: ctx.get(getattr(dut.csr, k)) for k in names}


# --- CN -------------------------------------------------------------------------------

def fb_sample(t):
    return [(t * 16 + m - 2**20, (t + m) % 30000 - 15000, -(t % 1000) - m, m * 7 - (t % 50),
             (t + m) & 0xFFFF) for m in range(frames.MOTORS)]


def sps(k):
    return [((-1) ** m * (1000 * k + m), m % 4) for m in range(frames.MOTORS)]


def make_preq(node, k, flags=frames.FL_RD):
    return frames.with_fcs(frames.preq(MN_MAC, node, frames.pack_setpoints(sps(k)), flags=flags))


def want_pres(fb, flags=frames.FL_RD, prrs=0x05, pdo=0x11):
    return frames.with_fcs(frames.pres(NODE, frames.pack_feedback(fb), frames.ST_OPERATIONAL,
                                       flags, prrs, pdo))


def cn_setup(dut, fb):
    def ev(ctx):
        ctx.set(dut.csr.ctrl, {"enable": 1, "node_id": NODE})
        ctx.set(dut.csr.pres, {"nmt_status": frames.ST_OPERATIONAL, "flags": frames.FL_RD,
                               "prrs": 0x05, "pdo_version": 0x11})
        ctx.set(dut.feedback, [dict(zip(FIELDS, v)) for v in fb])
    return ev


CN_COUNTERS = ("preq_ok", "preq_rejected", "pres_sent", "soc_seen", "rx_frames_bad",
               "tx_conflicts")


def test_cn_pres_bit_exact_mac_passthrough_setpoints_valid():
    """PReq on the pads -> PRes on the pads one IFG later, bit-exact; LiteEth's frames pass
    the mux di-bit for di-bit in the same clock while the CN is idle; RX reaches the mac side
    unchanged; setpoints_valid rises with the first setpoints_stb after enable and falls with
    enable."""
    dut = CNAssist()
    rx, mac = Line(), Line()
    mac_a = frames.with_fcs(frames.soa(frames.node_mac(NODE)))
    mac_b = frames.with_fcs(frames.pres(NODE, bytes(range(100)), flags=0))
    mac.add(10, mac_a)
    rx.add(400, frames.with_fcs(frames.soc(MN_MAC, 1, 2, 3)))
    preq1_end = rx.add(800, make_preq(NODE, 1))
    mac.add(2100, mac_b)
    preq2_end = rx.add(2700, make_preq(NODE, 2))
    stb, valid, res = [], [], {}

    def disable(ctx):
        ctx.set(dut.csr.ctrl, {"enable": 0, "node_id": NODE})

    def enable(ctx):
        ctx.set(dut.csr.ctrl, {"enable": 1, "node_id": NODE})

    def sample(t, ctx):
        if ctx.get(dut.setpoints_stb):
            stb.append((t, [(v["setpoint"], v["mode"]) for v in ctx.get(dut.setpoints)]))
        valid.append(ctx.get(dut.setpoints_valid))
        assert ctx.get(dut.csr.status.setpoints_valid) == valid[-1]
        if t == 3990:
            res.update(csr_counters(ctx, dut, CN_COUNTERS))
            res["latency"] = (ctx.get(dut.csr.latency.last), ctx.get(dut.csr.latency.max))

    pads_tx, rx_diff = bench(dut, 4000, rx, mac,
                             {0: cn_setup(dut, fb_sample(7)), 2500: disable, 2600: enable},
                             sample)
    assert rx_diff == []
    got = decode(pads_tx)
    pres = want_pres(fb_sample(7))
    p1, p2 = preq1_end + IFG_CLOCKS, preq2_end + IFG_CLOCKS
    assert [(f.start, f.data) for f in got] == [(10, mac_a), (p1, pres), (2100, mac_b),
                                                (p2, pres)]
    for start, data in ((10, mac_a), (p1, pres), (2100, mac_b), (p2, pres)):
        assert_raw(pads_tx, start, data)
    # setpoints_stb 2 clocks after the PReq's last di-bit (eof, then the responder's register)
    assert stb == [(preq1_end + 2, sps(1)), (preq2_end + 2, sps(2))]
    s1, s2 = preq1_end + 2, preq2_end + 2
    assert valid == [0] * s1 + [1] * (2500 - s1) + [0] * (s2 - 2500) + [1] * (4000 - s2)
    assert res == dict(preq_ok=2, preq_rejected=0, pres_sent=2, soc_seen=1, rx_frames_bad=0,
                       tx_conflicts=0, latency=(IFG_CLOCKS, IFG_CLOCKS))


def test_cn_mac_frame_delays_pres_and_conflict():
    """A LiteEth frame in progress at the PReq's end delays the PRes to one IFG after it (both
    frames intact); LiteEth starting during our PRes counts a conflict and is suppressed (no
    fragment on the pads, our PRes intact); a bad FCS is rejected and counted; RD clear is
    answered without setpoints."""
    dut = CNAssist()
    rx, mac = Line(), Line()
    rx.add(10, frames.with_fcs(frames.soc(MN_MAC)))
    preq1_end = rx.add(400, make_preq(NODE, 1))
    m1 = frames.with_fcs(bytes(range(200)))
    m1_end = mac.add(700, m1)                   # LiteEth sends across the PReq's end
    p1 = m1_end + IFG_CLOCKS
    m2_end = mac.add(p1 + 100, frames.with_fcs(bytes(300)))     # during our PRes: conflict
    bad = bytearray(make_preq(NODE, 3))
    bad[40] ^= 0x08
    bad_end = rx.add(m2_end + 300, bytes(bad))
    m3 = frames.with_fcs(frames.soa(frames.node_mac(NODE)))
    m3_start = bad_end + 100
    mac.add(m3_start, m3)
    preq4_end = rx.add(m3_start + 600, make_preq(NODE, 4, flags=0))
    p4 = preq4_end + IFG_CLOCKS
    n = p4 + 4 * (8 + 172) + 60
    stb, res = [], {}

    def sample(t, ctx):
        if ctx.get(dut.setpoints_stb):
            stb.append(t)
        if t == n - 1:
            res.update(csr_counters(ctx, dut, CN_COUNTERS))
            res["latency"] = (ctx.get(dut.csr.latency.last), ctx.get(dut.csr.latency.max))

    pads_tx, rx_diff = bench(dut, n, rx, mac, {0: cn_setup(dut, fb_sample(9))}, sample)
    assert rx_diff == []
    got = decode(pads_tx)
    pres = want_pres(fb_sample(9))
    assert [(f.start, f.data) for f in got] == [(700, m1), (p1, pres), (m3_start, m3),
                                                (p4, pres)]
    for start, data in ((700, m1), (p1, pres), (m3_start, m3), (p4, pres)):
        assert_raw(pads_tx, start, data)
    assert stb == [preq1_end + 2]
    assert res == dict(preq_ok=1, preq_rejected=2, pres_sent=2, soc_seen=1, rx_frames_bad=1,
                       tx_conflicts=1, latency=(IFG_CLOCKS, p1 - preq1_end))


def test_cn_async_gate_measured_cycle_after_soa_and_guard():
    """The CN's async gate measures the cycle from the SoCs (smaller of the last two periods,
    armed from the 3rd good SoC) and then lets a LiteEth frame start only after this cycle's
    SoA and while (clocks since the SoC's first di-bit) + async_guard < cycle_clk: frames
    before the gate is armed, right after a SoA, at the last open clock and 8.5 cycles after
    the last SoC go out bit-exact; one before the SoA, one at the first closed clock and one in
    a cycle whose SoC was corrupted are suppressed (nothing on the pads) and counted in
    async_blocked.  The corrupted SoC (a 2 T period) does not change cycle_clk.  soa_last
    holds each SoA's invitation from the clock the gate opens on it."""
    T, G = 4000, CN_ASYNC_GUARD
    dut = CNAssist()
    rx, mac = Line(), Line()
    soc = frames.with_fcs(frames.soc(MN_MAC))
    bad_soc = bytearray(soc)
    bad_soc[30] ^= 1
    # each cycle's SoA invites someone else (soa_last follows them)
    inv = [(frames.SV_UNSPEC, NODE), (0x02, 9), (0x01, NODE),   # StatusRequest, IdentRequest
           (frames.SV_UNSPEC, 240), (0x05, 4)]                   # SDO
    s = [10 + k * T for k in range(5)]
    soa_end = {}
    for k in range(5):
        rx.add(s[k], bytes(bad_soc) if k == 3 else soc)
        soa_end[k] = rx.add(s[k] + 1000, frames.with_fcs(frames.soa(
            MN_MAC, frames.ST_OPERATIONAL, *inv[k])))
    starts = [500,                      # cycle 0: gate not armed yet          -> out
              s[2] + 500,               # cycle 2: before its SoA              -> blocked
              soa_end[2] + 10,          # right after the SoA                  -> out
              s[2] + T - G - 1,         # last open clock                      -> out
              soa_end[3] + 10,          # cycle 3: its SoC was bad             -> blocked
              s[4] + T - G,             # cycle 4: first closed clock          -> blocked
              s[4] + 8 * T + T // 2 + 5]    # 8.5 cycles without a SoC: no cycle -> out
    f = [frames.with_fcs(bytes([0x30 + k]) * 60) for k in range(len(starts))]
    for st, fr in zip(starts, f):
        mac.add(st, fr)
    n = s[4] + 9 * T
    opens, cyc, res = {}, {}, {}

    lasts = {}

    def sample(t, ctx):
        opens[t] = ctx.get(dut.csr.status.async_open)
        cyc[t] = ctx.get(dut.csr.cycle_clk)
        last = ctx.get(dut.csr.soa_last)
        lasts[t] = (last["svid"], last["target"])
        if t == n - 1:
            res.update(csr_counters(ctx, dut, ("async_blocked", "tx_conflicts", "soc_seen",
                                               "rx_frames_bad")))

    pads_tx, rx_diff = bench(dut, n, rx, mac, {0: cn_setup(dut, fb_sample(1))}, sample)
    assert rx_diff == []
    out = (0, 2, 3, 6)
    assert [(g.start, g.data) for g in decode(pads_tx)] == [(starts[k], f[k]) for k in out]
    for k in out:
        assert_raw(pads_tx, starts[k], f[k])
    assert res == dict(async_blocked=3, tx_conflicts=0, soc_seen=4, rx_frames_bad=1)
    # cycle_clk from the 3rd good SoC's eof (+2: eof, then registered), kept over the bad one
    soc_eof = s[2] + 4 * (8 + 64) + 2
    assert cyc[soc_eof - 1] == 0 and all(cyc[t] == T for t in range(soc_eof, n))
    # the gate: closed up to the SoA's end (+2), open to the last open clock, closed from
    # there through cycle 3 (bad SoC) and cycle 4 up to 8.5 cycle_clk after SoC 4
    assert not any(opens[t] for t in range(soc_eof, soa_end[2] + 2))
    assert all(opens[t] for t in range(soa_end[2] + 2, s[2] + T - G))
    assert not any(opens[t] for t in range(s[2] + T - G, soa_end[4] + 2))
    assert all(opens[t] for t in range(soa_end[4] + 2, s[4] + T - G))
    assert not any(opens[t] for t in range(s[4] + T - G, s[4] + 8 * T + T // 2))
    assert all(opens[t] for t in range(s[4] + 8 * T + T // 2, n))
    # soa_last: each SoA's invitation from the clock the gate opens on it (SoA end + 2)
    assert lasts[soa_end[0] + 1] == (0, 0)
    for k in range(5):
        assert lasts[soa_end[k] + 2] == inv[k]
        if k:
            assert lasts[soa_end[k] + 1] == inv[k - 1]
    assert CN_ASYNC_GUARD == (frames.wire_time_ns(314) + 2000) // 20


# --- MN -------------------------------------------------------------------------------

TS0 = 123_456_789_000


def want_soc(start, run_at):
    """The SoC whose first di-bit is at clock ``start``, run set (first read 1) at ``run_at``."""
    k = start - run_at
    ns = 20 * k
    return frames.with_fcs(frames.soc(MN_MAC, ns // 10**9, ns % 10**9, k // 50))


def mn_bench(dut, n, rx, mac, events, sample_extra=None):
    stbs, res = [], {}

    def sample(t, ctx):
        ctx.set(dut.timestamp, TS0 + t)
        if ctx.get(dut.soc_stb):
            stbs.append((t, ctx.get(dut.timestamp)))
        if sample_extra:
            sample_extra(t, ctx)
        if t == n - 1:
            res.update(csr_counters(ctx, dut, ("cycles", "soc_ts", "period", "period_min",
                                               "period_max", "soc_deferred", "soc_skipped",
                                               "tx_conflicts")))

    pads_tx, rx_diff = bench(dut, n, rx, mac, events, sample)
    return pads_tx, rx_diff, stbs, res


def set_run(dut, run, ticks=None):
    def ev(ctx):
        if ticks is not None:
            ctx.set(dut.csr.cycle_ticks, ticks)
        ctx.set(dut.csr.ctrl, {"run": run})
    return ev


def test_mn_soc_grid_bit_exact_and_ticks_change():
    """SoC right after run, then exactly every cycle_ticks clocks; bit-exact with NetTime and
    RelativeTime of the first di-bit's clock; soc_ts = timestamp there; a cycle_ticks change
    applies from the next SoC on; a LiteEth frame between SoCs passes untouched."""
    dut = MNAssist()
    R, T = 100, 3000
    rx, mac = Line(), Line()
    m1 = frames.with_fcs(frames.preq(MN_MAC, 1, bytes(60)))
    mac.add(R + 1500, m1)
    rx.add(R + 4000, frames.with_fcs(frames.pres(1, bytes(144))))
    n = R + 11000 + SOC_CLOCKS + 10

    def change(ctx):
        ctx.set(dut.csr.cycle_ticks, 2500)

    pads_tx, rx_diff, stbs, res = mn_bench(dut, n, rx, mac,
                                           {0: set_run(dut, 0, T), R: set_run(dut, 1),
                                            R + 4500: change})
    assert rx_diff == []
    starts = [R + 1 + s for s in (0, 3000, 6000, 8500, 11000)]
    got = decode(pads_tx)
    socs = [(f.start, f.data) for f in got if f.data[14] == frames.MT_SOC]
    assert socs == [(s, want_soc(s, R)) for s in starts]
    assert [(f.start, f.data) for f in got if f.data[14] != frames.MT_SOC] == [(R + 1500, m1)]
    for s in starts:
        assert_raw(pads_tx, s, want_soc(s, R))
    assert stbs == [(s, TS0 + s) for s in starts]
    assert res == dict(cycles=5, soc_ts=TS0 + starts[-1], period=2500, period_min=2500,
                       period_max=3000, soc_deferred=0, soc_skipped=0, tx_conflicts=0)


def test_mn_deferred_soc_keeps_grid_and_conflict():
    """A LiteEth frame over slot 1 and an incoming frame ending just before slot 2 defer
    those SoCs to one IFG after the frame (counted), without moving the next slot; LiteEth
    starting during SoC 3 is a conflict (suppressed, SoC intact); afterwards LiteEth passes."""
    dut = MNAssist()
    R, T = 100, 3000
    slots = [R + k * T for k in range(4)]
    rx, mac = Line(), Line()
    m1 = frames.with_fcs(bytes(range(100)))
    m1_end = mac.add(slots[1] - 100, m1)
    r1_end = rx.add(slots[2] - 10 - 4 * (8 + 64), frames.with_fcs(frames.soa(frames.node_mac(5))))
    starts = [slots[0] + 1, m1_end + IFG_CLOCKS, r1_end + IFG_CLOCKS, slots[3] + 1]
    mac.add(starts[3] + 50, frames.with_fcs(bytes(60)))           # conflict
    m3 = frames.with_fcs(frames.soa(MN_MAC))
    mac.add(starts[3] + 700, m3)
    n = starts[3] + 700 + SOC_CLOCKS + 10

    pads_tx, rx_diff, stbs, res = mn_bench(dut, n, rx, mac,
                                           {0: set_run(dut, 0, T), R: set_run(dut, 1)})
    assert rx_diff == []
    got = decode(pads_tx)
    want = [(s, want_soc(s, R)) for s in starts]
    want.insert(1, (slots[1] - 100, m1))
    want.append((starts[3] + 700, m3))
    assert [(f.start, f.data) for f in got] == want
    for s, data in want:
        assert_raw(pads_tx, s, data)
    assert [t for t, _ in stbs] == starts
    periods = [b - a for a, b in zip(starts, starts[1:])]
    assert res == dict(cycles=4, soc_ts=TS0 + starts[3], period=periods[-1],
                       period_min=min(periods), period_max=max(periods), soc_deferred=2,
                       soc_skipped=0, tx_conflicts=1)


def test_mn_long_frame_skips_slots_and_run_clear_stops():
    """cycle_ticks 400: a LiteEth frame of 1232 clocks over slots 1..4 defers slot 1's SoC
    (sent one IFG after the frame) and skips the slots it still waits through; LiteEth
    starting in the clock right after a SoC is a conflict (the frames would merge); clearing
    run stops the SoCs."""
    dut = MNAssist()
    R, T = 50, 400
    rx, mac = Line(), Line()
    m1 = frames.with_fcs(bytes(296))
    m1_end = mac.add(R + T - 50, m1)
    s1 = m1_end + IFG_CLOCKS
    assert R + 4 * T < s1 < R + 5 * T
    starts = [R + 1, s1, R + 5 * T + 1]
    mac.add(starts[2] + SOC_CLOCKS, frames.with_fcs(bytes(60)))    # no idle clock between
    n = R + 7 * T

    pads_tx, rx_diff, stbs, res = mn_bench(dut, n, rx, mac,
                                           {0: set_run(dut, 0, T), R: set_run(dut, 1),
                                            R + 5 * T + 200: set_run(dut, 0)})
    got = decode(pads_tx)
    assert [(f.start, f.data) for f in got] == [(R + 1, want_soc(R + 1, R)), (R + T - 50, m1),
                                                (s1, want_soc(s1, R)),
                                                (starts[2], want_soc(starts[2], R))]
    assert_raw(pads_tx, starts[2], want_soc(starts[2], R))
    assert (res["cycles"], res["soc_deferred"], res["soc_skipped"], res["tx_conflicts"]) == \
        (3, 1, 3, 1)


def test_nettime_wraps_without_dividers():
    dut = NetTime(second_ns=1000)
    seen = []

    async def tb(ctx):
        ctx.set(dut.clear, 1)
        await ctx.tick().repeat(3)
        ctx.set(dut.clear, 0)
        for k in range(260):
            seen.append((ctx.get(dut.sec), ctx.get(dut.ns), ctx.get(dut.us)))
            await ctx.tick()
        ctx.set(dut.clear, 1)
        await ctx.tick()
        seen.append((ctx.get(dut.sec), ctx.get(dut.ns), ctx.get(dut.us)))

    sim = Simulator(dut)
    sim.add_clock(CLK)
    sim.add_testbench(tb)
    sim.run()
    assert seen == [(20 * k // 1000, 20 * k % 1000, k // 50) for k in range(260)] + [(0, 0, 0)]


def test_bad_parameters():
    with pytest.raises(ValueError, match="5 bytes"):
        MNAssist(mac_prefix=b"\x01")
    with pytest.raises(ValueError, match="5 bytes"):
        CNAssist(mac_prefix=b"\x01")
    with pytest.raises(ValueError, match="divisor"):
        NetTime(clk_ns=30)


@pytest.mark.parametrize("cls", [CNAssist, MNAssist])
def test_verilator_lint(cls, tmp_path):
    assert shutil.which("verilator"), "verilator missing: run scripts/setup.sh"
    name = cls.__name__.lower()
    path = tmp_path / f"{name}.v"
    path.write_text(verilog.convert(cls(), name=name, emit_src=False))
    r = subprocess.run(["verilator", "--lint-only", "-Wall", "-Wno-WIDTH", "-Wno-CASEINCOMPLETE",
                        "-Wno-UNUSEDSIGNAL", "-Wno-DECLFILENAME", str(path)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
