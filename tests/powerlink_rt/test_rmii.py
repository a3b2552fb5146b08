"""RMII TX framer and RX deframer, bit-exact against frames.py + zlib."""
import random

from amaranth.hdl import Module
from amaranth.lib import wiring

from cores.powerlink import frames
from cores.powerlink.rmii import RMIIRx, RMIITx, IFG_CLOCKS
from cores.powerlink.tap import DibitDecoder
from .simhelp import run, wire_dibits, drive_frame


def test_tx_bit_exact_padding_and_ifg():
    dut = RMIITx()
    payloads = [bytes(range(20)), bytes(random.Random(1).randrange(256) for _ in range(100)),
                bytes(range(59)), bytes(range(60))]
    dec = DibitDecoder()
    raw = []

    async def producer(ctx):
        for p in payloads:
            for i, b in enumerate(p):
                ctx.set(dut.i.valid, 1)
                ctx.set(dut.i.p, {"data": b, "last": int(i == len(p) - 1)})
                await ctx.tick().until(dut.i.ready)
            ctx.set(dut.i.valid, 0)

    async def monitor(ctx):
        for t in range(4000):
            en, d = ctx.get(dut.tx_en), ctx.get(dut.txd)
            raw.append((en, d))
            dec.sample(t, en, d)
            await ctx.tick()

    run(dut, producer, monitor)
    assert [f.data for f in dec.frames] == [frames.with_fcs(p) for p in payloads]
    for f, p in zip(dec.frames, payloads):
        # preamble + SFD + data + FCS, nothing more, di-bit by di-bit
        assert [d for _, d in raw[f.start:f.end]] == wire_dibits(frames.with_fcs(p))
    gaps = [b.start - a.end for a, b in zip(dec.frames, dec.frames[1:])]
    assert gaps == [IFG_CLOCKS] * 3      # back-to-back frames keep exactly 96 bit times


def test_tx_defers_to_carrier():
    """A frame requested while the RX carrier is up starts 48 idle clocks after it drops."""
    dut = RMIITx()
    starts = []

    async def tb(ctx):
        ctx.set(dut.crs, 1)
        ctx.set(dut.i.valid, 1)
        ctx.set(dut.i.p, {"data": 0xAB, "last": 1})
        for t in range(10):
            await ctx.tick()
        ctx.set(dut.crs, 0)
        for t in range(200):
            if ctx.get(dut.tx_en) and not starts:
                starts.append(t)
            if ctx.get(dut.i.ready):
                ctx.set(dut.i.valid, 0)
            await ctx.tick()

    run(dut, tb)
    assert starts == [IFG_CLOCKS]


class _Loop(wiring.Component):
    def __init__(self):
        self.tx, self.rx = RMIITx(), RMIIRx()
        super().__init__({})

    def elaborate(self, platform):
        m = Module()
        m.submodules.tx, m.submodules.rx = self.tx, self.rx
        m.d.comb += [self.rx.crs_dv.eq(self.tx.tx_en), self.rx.rxd.eq(self.tx.txd)]
        return m


def _collect_rx(ctx, rx, got, cur):
    if ctx.get(rx.rx.sof):
        cur.clear()
    if ctx.get(rx.rx.stb):
        assert ctx.get(rx.rx.index) == len(cur)
        cur.append(ctx.get(rx.rx.data))
    if ctx.get(rx.rx.eof):
        got.append((bytes(cur), ctx.get(rx.rx.fcs_ok), ctx.get(rx.rx.length)))


def test_rx_loopback_and_bad_fcs():
    """TX -> RX loop gives the frames back with fcs_ok; a frame with one flipped FCS bit or
    a flipped data bit, driven from Python, is flagged and counted."""
    dut = _Loop()
    rx = dut.rx
    good = [bytes(range(64)), frames.soc(frames.node_mac(240))]
    bad = bytearray(frames.with_fcs(bytes(range(70))))
    bad[-1] ^= 0x10
    bad2 = bytearray(frames.with_fcs(bytes(range(70))))
    bad2[10] ^= 0x01
    got, cur = [], []

    async def producer(ctx):
        for p in good:
            for i, b in enumerate(p):
                ctx.set(dut.tx.i.valid, 1)
                ctx.set(dut.tx.i.p, {"data": b, "last": int(i == len(p) - 1)})
                await ctx.tick().until(dut.tx.i.ready)
            ctx.set(dut.tx.i.valid, 0)
        await ctx.tick().repeat(200)

    async def monitor(ctx):
        for _ in range(2000):
            _collect_rx(ctx, rx, got, cur)
            await ctx.tick()

    run(dut, producer, monitor)
    assert got == [(frames.with_fcs(p), 1, len(frames.with_fcs(p))) for p in good]

    # bad frames are driven from Python into a deframer of its own (the loop's RX pins are
    # tied to its TX)
    dut2 = RMIIRx()
    got2, cur2 = [], []
    counts = {}

    async def drive(ctx):
        for f in (bytes(bad), frames.with_fcs(bytes(range(70))), bytes(bad2),
                  frames.with_fcs(bytes(range(70)))[:-1]):
            await drive_frame(ctx, dut2.crs_dv, dut2.rxd, f)
        await ctx.tick().repeat(5)
        counts.update(ok=ctx.get(dut2.frames_ok), bad=ctx.get(dut2.frames_bad))

    async def monitor2(ctx):
        for _ in range(3000):
            _collect_rx(ctx, dut2, got2, cur2)
            await ctx.tick()

    run(dut2, drive, monitor2)
    assert [ok for _, ok, _ in got2] == [0, 1, 0, 0]
    assert got2[1][0] == frames.with_fcs(bytes(range(70)))
    assert counts == {"ok": 1, "bad": 3}
