"""RxFilter (cores/powerlink/rxfilter.py): the RX stream toward LiteEth is the pads' stream
delayed by DELAY clocks, di-bit for di-bit, minus the frames the filter drops (nothing of
them reaches LiteEth), with back-to-back frames at the minimum IFG."""
from amaranth.hdl import Module
from amaranth.lib import wiring

from cores.powerlink import frames
from cores.powerlink.rmii import RMIIRx
from cores.powerlink.rxfilter import DELAY, RxFilter

from .simhelp import Driver, run, wire_dibits

OWN = frames.node_mac(3)


class _Rig(wiring.Component):
    """RMIIRx + RxFilter on the same pins, wired as assist._phy_core does."""

    def __init__(self):
        self.rx = RMIIRx()
        self.filt = RxFilter()
        super().__init__({})

    def elaborate(self, platform):
        m = Module()
        m.submodules.rx, m.submodules.filt = self.rx, self.filt
        m.d.comb += [self.filt.crs_dv.eq(self.rx.crs_dv), self.filt.rxd.eq(self.rx.rxd)]
        wiring.connect(m, self.rx.rx, self.filt.rx)
        return m


def _payload(n):
    return bytes(i & 0xFF for i in range(n))


def test_delay_exact_and_drops():
    """Each frame's verdict: PRes dropped only while drop_pres, a unicast to another MAC only
    while drop_unicast, own unicast / broadcast / other multicast always pass; a frame whose
    preamble is too long (10 bytes) for the verdict to be ready passes whole (fail-safe)."""
    dut = _Rig()
    mn = frames.node_mac(240)
    pres = frames.with_fcs(frames.pres(2, _payload(frames.PRES_PAYLOAD)))
    cases = [   # (frame bytes with FCS, drop_pres, drop_unicast, dropped?, extra preamble)
        (pres, 1, 0, True, 0),
        (frames.with_fcs(frames.soc(mn)), 1, 1, False, 0),
        (frames.with_fcs(frames.preq(mn, 3, _payload(frames.PREQ_PAYLOAD))), 1, 1, False, 0),
        (frames.with_fcs(frames.preq(mn, 4, _payload(frames.PREQ_PAYLOAD))), 1, 1, True, 0),
        (frames.with_fcs(frames.preq(mn, 4, _payload(frames.PREQ_PAYLOAD))), 1, 0, False, 0),
        (frames.with_fcs(b"\xff" * 6 + mn + b"\x08\x00" + bytes(46)), 1, 1, False, 0),
        (frames.with_fcs(frames.soa(mn)), 1, 1, False, 0),
        (pres, 0, 1, False, 0),
        (pres, 1, 1, True, 0),
        (pres, 1, 1, True, 1),           # 9-byte preamble: verdict 3 clocks before the copy
        (pres, 1, 1, False, 2),          # 10 bytes: verdict 1 clock too late, passed whole
    ]
    wire = []                            # (crs_dv, rxd) per clock as driven
    sent = []                            # (first clock, last clock + 1, dropped)
    out = []

    async def drive(ctx):
        ctx.set(dut.filt.own_mac, int.from_bytes(OWN, "little"))
        d = Driver(ctx, dut.rx.crs_dv, dut.rx.rxd)
        await d.idle(5)
        wire.extend([(0, 0)] * 5)
        for data, dp, du, dropped, extra in cases:
            ctx.set(dut.filt.drop_pres, dp)
            ctx.set(dut.filt.drop_unicast, du)
            bits = [1] * (4 * extra) + wire_dibits(data)
            sent.append((d.t, d.t + len(bits), dropped))
            for b in bits:
                ctx.set(dut.rx.crs_dv, 1)
                ctx.set(dut.rx.rxd, b)
                wire.append((1, b))
                await d.idle(1)
            ctx.set(dut.rx.crs_dv, 0)
            ctx.set(dut.rx.rxd, 0)
            wire.extend([(0, 0)] * 48)   # the minimum IFG
            await d.idle(48)
        wire.extend([(0, 0)] * (DELAY + 10))
        await d.idle(DELAY + 10)
        assert ctx.get(dut.filt.filtered) == sum(c[3] for c in cases)

    async def monitor(ctx):
        while True:
            out.append((ctx.get(dut.filt.mac_crs_dv), ctx.get(dut.filt.mac_rxd)))
            await ctx.tick()

    run(dut, drive, background=[monitor])
    assert len(out) >= len(wire)
    want = [(0, 0)] * len(wire)
    for t0, t1, dropped in sent:
        if not dropped:
            for t in range(t0, t1):
                want[t + DELAY] = wire[t]
    assert out[:len(wire)] == want
    assert sum(c[3] for c in cases) == 4


def test_cn_assist_filter_uses_its_node_id():
    """In CNAssist the filter's own MAC is prefix + ctrl.node_id: with both filter bits set
    (what the CN firmware writes) the PReq to this node reaches LiteEth, the PReq to another
    node and a PRes do not; a SoC always does.  rx_filtered counts the two."""
    from cores.powerlink.assist import CNAssist
    from .test_assist import Line, bench
    dut = CNAssist()
    mn = frames.node_mac(240)
    rx, mac = Line(), Line()
    sent = [(frames.with_fcs(frames.soc(mn)), True),
            (frames.with_fcs(frames.preq(mn, 9, _payload(frames.PREQ_PAYLOAD))), True),
            (frames.with_fcs(frames.preq(mn, 4, _payload(frames.PREQ_PAYLOAD))), False),
            (frames.with_fcs(frames.pres(2, _payload(frames.PRES_PAYLOAD))), False)]
    starts, t = [], 20
    for data, _ in sent:
        starts.append(t)
        t = rx.add(t, data) + 60
    carrier, res = {}, {}

    def setup(ctx):
        ctx.set(dut.csr.ctrl, {"enable": 0, "node_id": 9})
        ctx.set(dut.csr.rx_filter, {"pres": 1, "unicast": 1})

    def sample(t, ctx):
        carrier[t] = ctx.get(dut.mac.crs_dv)
        res["filtered"] = ctx.get(dut.csr.rx_filtered)

    n = t + DELAY + 10
    _, rx_diff = bench(dut, n, rx, mac, {0: setup}, sample)
    for (data, passes), st in zip(sent, starts):
        span = range(st + DELAY, st + DELAY + len(wire_dibits(data)))
        assert all(carrier[k] == int(passes) for k in span), (data[14], passes)
    assert res["filtered"] == 2
