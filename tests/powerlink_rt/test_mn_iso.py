"""MN isochronous engine (cores/powerlink/mn_iso.py) on its RMII pins, in the Amaranth simulator.

The MNIso's pads are wired to behavioural CNs (:class:`~cores.powerlink.cn_responder.CNNode`,
zero cable delay: each CN hears the pads' TX, the pads' RX is the OR of the CNs' TX).  One
testbench drives every input of clock t (LiteEth's TX from a schedule, csr writes, CN inputs,
timestamp), then samples the outputs of clock t, as in test_assist.py.
"""
import shutil
import subprocess

import pytest
from amaranth.back import verilog
from amaranth.hdl import Elaboratable, Module, Signal
from amaranth.sim import Simulator

from cores.powerlink import frames
from cores.powerlink.cn_responder import CNNode
from cores.powerlink.mn_iso import MNIso
from cores.powerlink.mn_iso_regs import mn_iso_regs, SP_WORDS, FB_WORDS
from cores.powerlink.mn_timer import MN_ASYNC_GUARD
from cores.powerlink.rmii import IFG_CLOCKS
from cores.powerlink.rxfilter import DELAY
from cores.powerlink.tap import DibitDecoder
from soc.amaranth_core import component_ports
from .simhelp import CLK, wire_dibits

MN_MAC = frames.node_mac(frames.NODE_MN)
FIELDS = ("position", "velocity", "displacement", "current", "status")
TS0 = 987_654_321_000


class IsoNet(Elaboratable):
    """MNIso + one CNNode per node id; ``alive`` bit j low mutes CN j's TX."""

    def __init__(self, n_slots, cn_ids):
        self.mn = MNIso(n_slots)
        self.cn_ids = list(cn_ids)
        self.cns = [CNNode() for _ in self.cn_ids]
        self.alive = Signal(len(self.cns), init=(1 << len(self.cns)) - 1)

    def elaborate(self, platform):
        m = Module()
        m.submodules.mn = mn = self.mn
        en, d = 0, 0
        for j, (nid, cn) in enumerate(zip(self.cn_ids, self.cns)):
            m.submodules[f"cn{nid}"] = cn
            m.d.comb += [cn.rmii.crs_dv.eq(mn.pads.tx_en), cn.rmii.rxd.eq(mn.pads.txd),
                         cn.node_id.eq(nid), cn.enable.eq(1)]
            a = self.alive[j]
            en = en | (cn.rmii.tx_en & a)
            d = d | (cn.rmii.txd & a.replicate(2))
        m.d.comb += [mn.pads.crs_dv.eq(en), mn.pads.rxd.eq(d)]
        return m


class Line:
    """LiteEth's TX schedule: ``add(start, bytes incl. FCS)`` returns the clock after the last
    di-bit."""

    def __init__(self):
        self.at = {}

    def add(self, start, data):
        dib = wire_dibits(data)
        assert not any(t in self.at for t in range(start - 1, start + len(dib) + 1)), "overlap"
        self.at.update({start + i: v for i, v in enumerate(dib)})
        return start + len(dib)

    def get(self, t):
        return (1, self.at[t]) if t in self.at else (0, 0)


def run_net(net, n, events, mac=None, on_clock=None):
    """Run ``n`` clocks.  ``events``: {clock: fn(ctx)}; ``on_clock(t, ctx, mac)`` each clock
    after the inputs are set (may schedule LiteEth frames).  Returns the frames on the wire
    (pads' TX: port 0, pads' RX = the CNs: port 1, sorted by start), the pads' TX per clock, the clocks at which soa_count moved, and the clocks at
    which the mac side's RX differed from the pads' DELAY clocks earlier (the RX filter's
    delay; none unless the filter drops frames)."""
    dut = net.mn
    mac = mac or Line()
    pads_tx, soa_moves, rx_diff, pads_rx = [], [], [], []
    wire = []
    dec_rx = DibitDecoder(1, wire)

    async def tb(ctx):
        last_soa = 0
        for t in range(n):
            en, d = mac.get(t)
            ctx.set(dut.mac.tx_en, en)
            ctx.set(dut.mac.txd, d)
            ctx.set(dut.timestamp, TS0 + t)
            if t in events:
                events[t](ctx)
            soa = ctx.get(dut.csr.soa_count)
            if soa != last_soa:
                soa_moves.append(t)
                last_soa = soa
            if on_clock:
                on_clock(t, ctx, mac)
            pads_tx.append((ctx.get(dut.pads.tx_en), ctx.get(dut.pads.txd)))
            dec_rx.sample(t, ctx.get(dut.pads.crs_dv), ctx.get(dut.pads.rxd))
            pads_rx.append((ctx.get(dut.pads.crs_dv), ctx.get(dut.pads.rxd)))
            was = pads_rx[t - DELAY] if t >= DELAY else (0, 0)
            if (ctx.get(dut.mac.crs_dv), ctx.get(dut.mac.rxd)) != was:
                rx_diff.append(t)
            await ctx.tick()
        final.update(read_all(ctx, dut))

    final = {}
    sim = Simulator(net)
    sim.add_clock(CLK)
    sim.add_testbench(tb)
    sim.run()
    dec = DibitDecoder(0, wire)
    for t, (en, d) in enumerate(pads_tx):
        dec.sample(t, en, d)
    return sorted(wire, key=lambda f: f.start), pads_tx, soa_moves, rx_diff, final


def read_all(ctx, dut):
    csr = dut.csr
    out = {k: ctx.get(getattr(csr, k)) for k in
           ("cycles", "soa_count", "soc_ts", "period", "period_min", "period_max",
            "cycle_overrun", "tx_conflicts", "lost", "async_blocked", "rx_filtered")}
    for i in range(dut.n):
        p = getattr(csr, f"pres{i}")
        out[f"pres{i}"] = {f: ctx.get(getattr(p, f)) for f in ("nmt", "flags", "rs", "thr",
                                                                 "lost")}
        lat = getattr(csr, f"lat{i}")
        out[f"lat{i}"] = (ctx.get(lat.last), ctx.get(lat.max))
        out[f"ok{i}"] = ctx.get(getattr(csr, f"pres_ok{i}"))
        out[f"miss{i}"] = ctx.get(getattr(csr, f"pres_miss{i}"))
        words = [ctx.get(getattr(csr, f"feedback{i}_w{k}")) for k in range(FB_WORDS)]
        out[f"fb{i}"] = b"".join(w.to_bytes(4, "little") for w in words)
    return out


# --- stimulus -------------------------------------------------------------------------

def sps(k):
    return [((-1) ** m * (1000 * k + m), (m + k) % 3) for m in range(frames.MOTORS)]


def fbs(k):
    return [(k * 100000 + m - 2**20, (k + m) % 30000 - 15000, -k - m, m * 7 - k,
             (k * 16 + m) & 0xFFFF) for m in range(frames.MOTORS)]


def set_setpoints(dut, slot, payload):
    def ev(ctx):
        for k in range(SP_WORDS):
            ctx.set(getattr(dut.csr, f"setpoints{slot}_w{k}"),
                    int.from_bytes(payload[4 * k:4 * k + 4], "little"))
    return ev


def set_ctrl(dut, run, svid=0, target=0, nmt=frames.ST_OPERATIONAL):
    def ev(ctx):
        ctx.set(dut.csr.ctrl, {"run": run, "soa_svid": svid, "soa_target": target,
                               "mn_nmt": nmt})
    return ev


def set_fb(cn, k):
    def ev(ctx):
        ctx.set(cn.feedback, [dict(zip(FIELDS, v)) for v in fbs(k)])
    return ev


def chain(*fns):
    def ev(ctx):
        for f in fns:
            f(ctx)
    return ev


def setup(net, T, slots, timeout=1250, cn_hdr=None):
    """Clock-0 event: cycle_ticks, timeout, slot table [(node, enable, rd)], CN PRes header
    bytes {node: (nmt, flags, prrs)}, CN j's feedback fbs(node)."""
    dut = net.mn

    def ev(ctx):
        ctx.set(dut.csr.cycle_ticks, T)
        ctx.set(dut.csr.pres_timeout_ticks, timeout)
        for i, (node, en, rd) in enumerate(slots):
            ctx.set(getattr(dut.csr, f"slot{i}"), {"node_id": node, "enable": en, "rd": rd})
        for nid, cn in zip(net.cn_ids, net.cns):
            nmt, fl, prrs = (cn_hdr or {}).get(nid, (frames.ST_OPERATIONAL, frames.FL_RD, 0))
            ctx.set(cn.nmt_status, nmt)
            ctx.set(cn.pres_flags, fl)
            ctx.set(cn.pres_prrs, prrs)
            set_fb(cn, nid)(ctx)
    return ev


def want_soc(slot_clock):
    """SoC requested at ``slot_clock``: NetTime/RelativeTime of the engine's clock there."""
    ns = 20 * slot_clock
    return frames.with_fcs(frames.soc(MN_MAC, ns // 10**9, ns % 10**9, slot_clock // 50))


def want_preq(node, k, rd=True):
    return frames.with_fcs(frames.preq(MN_MAC, node, frames.pack_setpoints(sps(k)),
                                       flags=frames.FL_RD if rd else 0))


def want_pres(node, k, hdr=(frames.ST_OPERATIONAL, frames.FL_RD, 0)):
    return frames.with_fcs(frames.pres(node, frames.pack_feedback(fbs(k)), *hdr))


def want_soa(svid=0, target=0, nmt=frames.ST_OPERATIONAL):
    return frames.with_fcs(frames.soa(MN_MAC, nmt, svid, target))


def assert_raw(pads_tx, start, data):
    dib = wire_dibits(data)
    assert pads_tx[start - 1][0] == 0
    assert pads_tx[start:start + len(dib)] == [(1, v) for v in dib]
    assert pads_tx[start + len(dib)][0] == 0


# --- tests ----------------------------------------------------------------------------

def test_iso_cycle_bit_exact_feedback_sampling_and_async_passthrough():
    """3 slots (node 1 RD, node 2 without RD, node 3 disabled) over 4 SoCs: SoC on the grid
    (R + 2 + k*T, period exact), PReq payload = setpoints words with RD per slot, no PReq to
    the disabled slot, PRes -> feedback/pres registers, SoA from ctrl (sampled when the SoA
    starts: a write during the SoA applies to the next one), setpoints sampled at the PReq's
    start, soa_count 2 clocks after the SoA's last di-bit (soa_last then holds what that
    SoA carried), a LiteEth frame sent after soa_count moved passes through the mux
    bit-exact.  RX filter: from cycle 2 on (rx_filter.pres set after SoA 1) the PRes no
    longer reach LiteEth, everything else does, DELAY clocks after the pads."""
    R, T = 60, 3600
    net = IsoNet(3, [1, 2, 3])
    dut = net.mn
    cn1 = net.cns[0]
    hdr2 = (0x6D, 0x00, 0x0B)          # CN 2: PreOp2, no RD, PR/RS bits
    mac_frame = frames.with_fcs(frames.pres(frames.NODE_MN, bytes(range(50)), flags=0x33))
    mac_starts = []
    ev = {0: chain(setup(net, T, [(1, 1, 1), (2, 1, 0), (3, 0, 1)], cn_hdr={2: hdr2}),
                   set_ctrl(dut, 0), set_setpoints(dut, 0, frames.pack_setpoints(sps(1))),
                   set_setpoints(dut, 1, frames.pack_setpoints(sps(2))),
                   set_setpoints(dut, 2, frames.pack_setpoints(sps(3)))),
          R: set_ctrl(dut, 1)}
    state = {"soa": 0, "moves": [], "rises": [], "prev": 0}

    def on_clock(t, ctx, mac):
        en = ctx.get(dut.pads.tx_en)
        if en and not state["prev"]:
            state["rises"].append(t)
            if len(state["rises"]) == 4:
                # pads TX of cycle 1: SoC, PReq 1, PReq 2, SoA; cycle 3's PReq to node 1 and
                # SoA start 2*T after cycle 1's (checked below)
                r = state["rises"]
                state["preq3"], state["soa3"] = r[1] + 2 * T + 8, r[3] + 2 * T + 8
        state["prev"] = en
        soa = ctx.get(dut.csr.soa_count)
        if soa != state["soa"]:
            state["soa"] = soa
            state["moves"].append(t)
            last = ctx.get(dut.csr.soa_last)
            state.setdefault("soa_last", []).append((last["svid"], last["target"]))
            if soa == 1:
                # async phase of cycle 1: LiteEth sends; new setpoints, SoA fields, feedback
                mac_starts.append(t + 5)
                mac.add(t + 5, mac_frame)
                set_setpoints(dut, 0, frames.pack_setpoints(sps(4)))(ctx)
                set_ctrl(dut, 1, frames.SV_UNSPEC, 2, 0x6D)(ctx)
                set_fb(cn1, 11)(ctx)
                ctx.set(dut.csr.rx_filter, {"pres": 1, "unicast": 1})
        # writes 8 clocks into cycle 3's PReq to node 1 and its SoA: too late for them
        if t == state.get("preq3"):
            set_setpoints(dut, 0, frames.pack_setpoints(sps(5)))(ctx)
        if t == state.get("soa3"):
            set_ctrl(dut, 1, 1, 7, 0x1D)(ctx)

    n = R + 3 * T + 400
    soc0 = R + 2
    got, pads_tx, moves, rx_diff, res = run_net(net, n, ev, on_clock=on_clock)
    first_soa = [f for f in got if f.data[14] == frames.MT_SOA][0]
    gone = [f for f in got if f.port == 1 and f.start > first_soa.start]
    assert len(gone) == 4 and all(f.data[14] == frames.MT_PRES for f in gone)
    assert rx_diff == [t + DELAY for f in gone for t in range(f.start, f.end)]
    assert res["rx_filtered"] == 4

    # frame sequence per cycle, bit-exact
    soc_starts = [soc0 + k * T for k in range(4)]
    want = []
    for c in range(3):
        want += [("soc", want_soc(R + c * T)),
                 ("preq", want_preq(1, 4 if c >= 1 else 1, rd=True)),
                 ("pres", want_pres(1, 11 if c >= 1 else 1)),
                 ("preq", want_preq(2, 2, rd=False)),
                 ("pres", want_pres(2, 2, hdr2)),
                 ("soa", want_soa() if c == 0 else want_soa(frames.SV_UNSPEC, 2, 0x6D))]
        if c == 0:
            want.append(("mac", mac_frame))
    want.append(("soc", want_soc(R + 3 * T)))
    assert [f.data for f in got] == [d for _, d in want]
    assert [f.start for f in got if f.data[14] == frames.MT_SOC] == soc_starts
    assert [f.port for f in got] == [int(k == "pres") for k, _ in want]
    for f in got:
        if f.port == 0:
            assert_raw(pads_tx, f.start, f.data)
    # on a free wire every frame of the cycle follows the previous one after exactly one IFG
    # (the CNs answer one IFG after the PReq, zero cable delay)
    cycles = [got[0:6], got[7:13], got[13:19]]
    for c in cycles:
        assert [b.start - a.end for a, b in zip(c, c[1:])] == [IFG_CLOCKS] * 5
    assert got[6].start == mac_starts[0]
    # the late writes fell into cycle 3's PReq to node 1 and its SoA (before their payload)
    assert cycles[2][1].start + 8 == state["preq3"] and cycles[2][5].start + 8 == state["soa3"]
    soas = [f for f in got if f.data[14] == frames.MT_SOA]
    assert moves == [f.end + 1 for f in soas]       # end = clock after the last di-bit
    assert state["moves"] == moves
    # soa_last = what each SoA carried (SoA 3 kept cycle 2's plan: its ctrl write came late)
    assert state["soa_last"] == [(0, 0), (frames.SV_UNSPEC, 2), (frames.SV_UNSPEC, 2)]
    assert res["cycles"] == 4 and res["soa_count"] == 3
    assert (res["period"], res["period_min"], res["period_max"]) == (T, T, T)
    assert res["soc_ts"] == TS0 + soc_starts[-1]
    assert (res["cycle_overrun"], res["tx_conflicts"], res["lost"]) == (0, 0, 0)
    assert res["fb0"] == frames.pack_feedback(fbs(11))
    assert res["fb1"] == frames.pack_feedback(fbs(2))
    assert res["fb2"] == bytes(frames.PRES_PAYLOAD)
    assert res["pres0"] == dict(nmt=frames.ST_OPERATIONAL, flags=frames.FL_RD, rs=0, thr=0,
                                lost=0)
    assert res["pres1"] == dict(nmt=0x6D, flags=0, rs=0x0B, thr=0, lost=0)
    assert res["pres2"] == dict(nmt=0, flags=0, rs=0, thr=0, lost=0)
    assert (res["ok0"], res["ok1"], res["ok2"]) == (3, 3, 0)
    assert (res["miss0"], res["miss1"], res["miss2"]) == (0, 0, 0)
    assert res["lat0"] == (IFG_CLOCKS, IFG_CLOCKS) and res["lat1"] == (IFG_CLOCKS, IFG_CLOCKS)


def test_iso_loss_threshold_deferred_soc_and_conflict():
    """2 slots, CN 2 muted for cycles 2 and 3: pres_miss +1 each, thr +8 each, lost at the
    2nd miss (threshold 15), cleared by the good PRes of cycle 4.  A LiteEth frame sent after
    SoA 1 that is still on the wire at slot 2 delays SoC 2 to one IFG after it (SoC intact,
    NetTime of the slot, counted in cycle_overrun); SoC 3 is back on the grid.  LiteEth
    starting during SoC 3 is a conflict: suppressed (nothing of it on the pads), counted."""
    R, T, TO = 40, 3600, 300
    net = IsoNet(2, [1, 2])
    dut = net.mn
    long_mac = frames.with_fcs(bytes(range(200)) + bytes(100))
    short_mac = frames.with_fcs(bytes(60))
    slots = [R + k * T for k in range(5)]
    ev = {0: chain(setup(net, T, [(1, 1, 1), (2, 1, 1)], timeout=TO), set_ctrl(dut, 0),
                   set_setpoints(dut, 0, frames.pack_setpoints(sps(1))),
                   set_setpoints(dut, 1, frames.pack_setpoints(sps(2)))),
          R: set_ctrl(dut, 1)}
    state = {"soa": 0, "snaps": [], "mac": []}

    def mute(ctx):
        ctx.set(net.alive, 0b01)

    def unmute(ctx):
        ctx.set(net.alive, 0b11)

    ev[slots[1] + 10] = mute
    ev[slots[3] + 10] = unmute

    def on_clock(t, ctx, mac):
        soa = ctx.get(dut.csr.soa_count)
        if soa != state["soa"]:
            state["soa"] = soa
            p = dut.csr.pres1
            state["snaps"].append((ctx.get(p.thr), ctx.get(p.lost), ctx.get(dut.csr.lost),
                                   ctx.get(dut.csr.pres_miss1), ctx.get(dut.csr.pres_ok1)))
            if soa == 1:
                end = mac.add(t + 5, long_mac)
                state["mac"].append((t + 5, end))
                assert end > slots[1]          # still on the wire at slot 2
        if t == slots[2] + 2 + 100:         # during SoC 3
            state["conflict"] = (t, mac.add(t, short_mac))

    n = slots[4] + 400
    got, pads_tx, moves, rx_diff, res = run_net(net, n, ev, on_clock=on_clock)
    assert rx_diff == []
    (m_start, m_end), = state["mac"]
    soc_starts = [slots[0] + 2, m_end + IFG_CLOCKS, slots[2] + 2, slots[3] + 2, slots[4] + 2]
    socs = [f for f in got if f.data[14] == frames.MT_SOC]
    assert [(f.start, f.data) for f in socs] == [(s, want_soc(sl))
                                                 for s, sl in zip(soc_starts, slots)]
    for f in socs:
        assert_raw(pads_tx, f.start, f.data)
    # the long LiteEth frame went out whole; the conflicting one never reached the pads
    macs = [f for f in got if f.port == 0 and f.data[14] not in
            (frames.MT_SOC, frames.MT_PREQ, frames.MT_SOA)]
    assert [(f.start, f.data) for f in macs] == [(m_start, long_mac)]
    assert_raw(pads_tx, m_start, long_mac)
    # cycles 2 and 3: PReq to node 2, no PRes, SoA one IFG + timeout + 3 clocks after it
    pres2 = [f for f in got if f.port == 1 and f.data[16] == 2]
    assert len(pres2) == 2
    kinds = [(f.port, f.data[14], f.data[15] if f.data[14] == frames.MT_PREQ else None)
             for f in got if f not in macs]
    one = [(0, 1, None), (0, 3, 1), (1, 4, None), (0, 3, 2)]
    assert kinds == (one + [(1, 4, None), (0, 5, None)] + one + [(0, 5, None)] + one +
                     [(0, 5, None)] + one + [(1, 4, None), (0, 5, None), (0, 1, None)])
    for c in (1, 2):
        preq2 = [f for f in got if f.data[14] == frames.MT_PREQ and f.data[15] == 2][c]
        soa = [f for f in got if f.data[14] == frames.MT_SOA][c]
        assert soa.start - preq2.end == TO + 3
    # snapshots at each soa_count move: (thr, lost, lost mask, pres_miss1, pres_ok1)
    assert state["snaps"] == [(0, 0, 0, 0, 1), (8, 0, 0, 1, 1), (16, 1, 0b10, 2, 1),
                              (0, 0, 0, 2, 2)]
    periods = [b - a for a, b in zip(soc_starts, soc_starts[1:])]
    assert res["cycles"] == 5 and res["soa_count"] == 4
    assert (res["period"], res["period_min"], res["period_max"]) == \
        (periods[-1], min(periods), max(periods))
    assert (res["cycle_overrun"], res["tx_conflicts"]) == (1, 1)
    assert (res["ok0"], res["miss0"], res["ok1"], res["miss1"]) == (4, 0, 2, 2)
    assert res["pres1"]["thr"] == 0 and res["lost"] == 0
    assert res["fb1"] == frames.pack_feedback(fbs(2))


def test_async_gate_keeps_the_soc_on_its_slot():
    """The async gate: a minimum-size LiteEth frame started at the last open clock (slot -
    async_guard - 1) goes out whole and the next SoC is still exactly on its slot; one at the
    first closed clock (slot - async_guard), one in the isochronous phase (between a PReq and
    its PRes) and one in the slot's own clock are suppressed (nothing of them on the pads, the
    PRes intact) and counted in async_blocked, none in tx_conflicts; every SoC period exact.
    With run clear the gate is open."""
    R, T, G = 40, 3000, MN_ASYNC_GUARD
    net = IsoNet(1, [1])
    dut = net.mn
    slots = [R + k * T for k in range(5)]
    f = [frames.with_fcs(bytes([0x40 + k]) * 60) for k in range(5)]
    ev = {0: chain(setup(net, T, [(1, 1, 1)]), set_ctrl(dut, 0),
                   set_setpoints(dut, 0, frames.pack_setpoints(sps(1)))),
          R: set_ctrl(dut, 1), slots[4] - 1: set_ctrl(dut, 0)}
    # cycle 3's PReq ends (free wire): SoC at slot + 2, 288 clocks, IFG, PReq 384 clocks
    preq_end = slots[2] + 2 + 4 * (8 + 64) + IFG_CLOCKS + 4 * (8 + 88)
    starts = [slots[1] - G - 1, slots[2] - G, preq_end + 5, slots[3], slots[4] + 600]
    mac = Line()
    for st, fr in zip(starts, f):
        mac.add(st, fr)
    n = slots[4] + 1200
    got, pads_tx, moves, rx_diff, res = run_net(net, n, ev, mac=mac)
    assert rx_diff == []
    assert [g.end for g in got if g.data[14] == frames.MT_PREQ][2] == preq_end
    socs = [g.start for g in got if g.data[14] == frames.MT_SOC]
    assert socs == [s + 2 for s in slots[:4]]
    macs = [(g.start, g.data) for g in got if g.port == 0 and g.data in f]
    assert macs == [(starts[0], f[0]), (starts[4], f[4])]
    assert_raw(pads_tx, starts[0], f[0])
    assert len([g for g in got if g.port == 1]) == 4          # every PRes, none hit
    assert (res["period_min"], res["period_max"]) == (T, T)
    assert (res["cycle_overrun"], res["tx_conflicts"]) == (0, 0)
    assert res["async_blocked"] == 3
    assert res["ok0"] == 4 and res["miss0"] == 0
    assert MN_ASYNC_GUARD == 4 * (8 + 64) + IFG_CLOCKS


def test_regmap_size_and_ports():
    """n_slots 8 fits the CSR space (< 1024 words); register and port names."""
    rm = mn_iso_regs(8)
    assert rm.name == "pl_iso"
    assert rm.csr_words == 475 < 1024
    names = [r.name for r in rm]
    assert names[:4] == ["ctrl", "cycle_ticks", "pres_timeout_ticks", "threshold"]
    for base, cnt in (("slot", 8), ("setpoints0_w", SP_WORDS), ("setpoints7_w", SP_WORDS),
                      ("pres", 8), ("feedback0_w", FB_WORDS), ("feedback7_w", FB_WORDS),
                      ("pres_ok", 8), ("pres_miss", 8), ("lat", 8)):
        assert rm.arrays[base][0] == cnt
    # all setpoint words, then all feedback words, consecutive: word k of slot i at w0 + 15i + k
    i0 = names.index("setpoints0_w0")
    assert names[i0:i0 + 8 * SP_WORDS] == [f"setpoints{i}_w{k}" for i in range(8)
                                           for k in range(SP_WORDS)]
    i0 = names.index("feedback0_w0")
    assert names[i0:i0 + 8 * FB_WORDS] == [f"feedback{i}_w{k}" for i in range(8)
                                           for k in range(FB_WORDS)]
    assert rm["pres0"].width == 33 and rm["soc_ts"].width == 64
    assert rm["cycle_ticks"].reset == 20000 and rm["pres_timeout_ticks"].reset == 1250
    assert rm["threshold"].reset == 15
    ports = component_ports(MNIso())
    assert {k: v for k, v in ports.items() if not k.startswith("csr__")} == {
        "pads__tx_en": ("o", 1), "pads__txd": ("o", 2), "pads__crs_dv": ("i", 1),
        "pads__rxd": ("i", 2), "mac__tx_en": ("i", 1), "mac__txd": ("i", 2),
        "mac__crs_dv": ("o", 1), "mac__rxd": ("o", 2), "timestamp": ("i", 64)}
    assert {k[5:] for k in ports if k.startswith("csr__")} == set(names)


def test_bad_parameters():
    with pytest.raises(ValueError, match="n_slots"):
        MNIso(0)
    with pytest.raises(ValueError, match="n_slots"):
        MNIso(33)
    with pytest.raises(ValueError, match="5 bytes"):
        MNIso(2, mac_prefix=b"\x01")


def test_verilator_lint(tmp_path):
    assert shutil.which("verilator"), "verilator missing: run scripts/setup.sh"
    path = tmp_path / "mn_iso.v"
    path.write_text(verilog.convert(MNIso(), name="mn_iso", emit_src=False))
    r = subprocess.run(["verilator", "--lint-only", "-Wall", "-Wno-WIDTH", "-Wno-CASEINCOMPLETE",
                        "-Wno-UNUSEDSIGNAL", "-Wno-DECLFILENAME", str(path)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
