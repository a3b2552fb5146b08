"""CN auto-response: only its own PReq, bit-exact PRes, turnaround in clocks, double buffer."""
import pytest

from cores.powerlink import frames
from cores.powerlink.cn_responder import CNNode, CNResponder
from cores.powerlink.rmii import IFG_CLOCKS
from cores.powerlink.tap import DibitDecoder
from .simhelp import run, Driver

MN_MAC = frames.node_mac(frames.NODE_MN)
NODE = 3
FIELDS = ("position", "velocity", "displacement", "current", "status")


def sample(t):
    """Feedback of 12 motors all derived from one number t: a mixed PRes is detectable."""
    return [(t * 16 + m - 2**20, (t + m) % 30000 - 15000, -(t % 1000) - m, m * 7 - (t % 50),
             (t + m) & 0xFFFF) for m in range(frames.MOTORS)]


def set_feedback(ctx, dut, fb):
    ctx.set(dut.feedback, [dict(zip(FIELDS, v)) for v in fb])


def sps(k):
    return [((-1) ** m * (1000 * k + m), m % 4) for m in range(frames.MOTORS)]


def make_preq(node, k, flags=frames.FL_RD, size=None):
    return frames.with_fcs(frames.preq(MN_MAC, node, frames.pack_setpoints(sps(k)),
                                       flags=flags, size=size))


def monitor(dut, dec, stbs=None, feed=None, sampled=None):
    async def tb(ctx):
        t = 0
        while True:
            if feed:
                set_feedback(ctx, dut, feed(t))
            dec.sample(t, ctx.get(dut.rmii.tx_en), ctx.get(dut.rmii.txd))
            await ctx.tick()
            t += 1
            if stbs is not None and ctx.get(dut.setpoints_stb):
                stbs.append([(v["setpoint"], v["mode"]) for v in ctx.get(dut.setpoints)])
            if sampled is not None and ctx.get(dut.sample_stb):
                sampled.append(t - 1)    # fill took the inputs set in clock t-1
    return tb


def test_answers_only_own_preq_bit_exact():
    dut = CNNode()
    dec = DibitDecoder()
    stbs, res, ends = [], {}, []

    async def tb(ctx):
        ctx.set(dut.node_id, NODE)
        ctx.set(dut.enable, 1)
        ctx.set(dut.pres_flags, frames.FL_RD)
        ctx.set(dut.pres_prrs, 0x05)
        ctx.set(dut.pdo_version, 0x11)
        set_feedback(ctx, dut, sample(7))
        d = Driver(ctx, dut.rmii.crs_dv, dut.rmii.rxd)
        await d.frame(frames.with_fcs(frames.soc(MN_MAC, 1, 2, 3)))
        set_feedback(ctx, dut, sample(8))            # not sampled: no SoC since
        await d.frame(make_preq(5, 1), 900)          # another CN's PReq
        await d.frame(make_preq(NODE, 2), 900)
        bad = bytearray(make_preq(NODE, 3))
        bad[30] ^= 4
        await d.frame(bytes(bad), 900)
        await d.frame(make_preq(NODE, 4, flags=0), 900)
        await d.frame(make_preq(NODE, 5, size=40), 900)
        ctx.set(dut.enable, 0)
        await d.frame(make_preq(NODE, 6), 900)
        ends.extend(d.ends)
        res.update({k: ctx.get(getattr(dut, k)) for k in
                    ("preq_ok", "preq_rejected", "pres_sent", "soc_seen", "latency",
                     "latency_max")})

    run(dut, tb, background=[monitor(dut, dec, stbs)])
    fb = frames.pack_feedback(sample(7))
    want = frames.with_fcs(frames.pres(NODE, fb, frames.ST_OPERATIONAL, frames.FL_RD, 0x05, 0x11))
    # own PReq k=2, RD-clear k=4 and short-size k=5 answered; other node, bad FCS, disabled not
    assert [f.data for f in dec.frames] == [want] * 3
    assert [f.start - ends[i] for f, i in zip(dec.frames, (2, 4, 5))] == [IFG_CLOCKS] * 3
    assert stbs == [sps(2)]
    assert res == dict(preq_ok=1, preq_rejected=3, pres_sent=3, soc_seen=1,
                       latency=IFG_CLOCKS, latency_max=IFG_CLOCKS)


def test_double_buffer_never_mixes():
    """Feedback inputs change every clock; each PRes carries exactly the sample taken at the
    clock of the last SoC's sample_stb, although the inputs change during the PRes."""
    dut = CNNode()
    dec = DibitDecoder()
    sampled = []

    async def tb(ctx):
        ctx.set(dut.node_id, NODE)
        ctx.set(dut.enable, 1)
        d = Driver(ctx, dut.rmii.crs_dv, dut.rmii.rxd)
        for k in range(3):
            await d.frame(frames.with_fcs(frames.soc(MN_MAC)), 100)
            await d.frame(make_preq(NODE, k), 900)

    run(dut, tb, background=[monitor(dut, dec, feed=sample, sampled=sampled)])
    assert len(dec.frames) == 3 and len(sampled) == 3
    for f, t in zip(dec.frames, sampled):
        p = frames.parse(f.data[:-4])
        assert frames.unpack_feedback(p["payload"]) == sample(t)


def test_bad_mac_prefix():
    with pytest.raises(ValueError, match=r"b'\\x01'"):
        CNResponder(mac_prefix=b"\x01")
