"""MN cycle timer and hub in the Amaranth simulator: SoC grid exact to the clock, bit-exact
MN frames, loss counting without CNs, hub delay and collision counter."""
from cores.powerlink import frames
from cores.powerlink.hub import Hub
from cores.powerlink.mn_timer import MNNode
from cores.powerlink.network import PLNetwork
from cores.powerlink.tap import DibitDecoder, FrameTap
from .simhelp import run, wire_dibits

MN_MAC = frames.node_mac(frames.NODE_MN)


def test_network_small_soc_grid_and_frames():
    """1 CN at a 2000-clock (40 us) cycle: SoC every 2000 clocks exactly, PReq/PRes/SoA
    bit-exact, MN-side turnaround = 2 hops x 5 clocks + the CN's IFG."""
    dut = PLNetwork(1, hub_delay=5)
    tap = FrameTap(2)
    res = {}
    sp = [(1000 * m - 3, m % 3) for m in range(12)]

    async def tb(ctx):
        ctx.set(dut.cycle_ticks, 2000)
        for m, (s, mode) in enumerate(sp):
            ctx.set(dut.setpoints[0][m], {"setpoint": s, "mode": mode})
        for t in range(6500):
            for p in (0, 1):
                tap.ports[p].sample(t, ctx.get(dut.tap_en[p]),
                                    ctx.get(dut.tap_txd[2 * p:2 * p + 2]))
            await ctx.tick()
        res.update({k: ctx.get(getattr(dut, k)) for k in
                    ("cycles", "cycle_overrun", "soc_period_min", "soc_period_max", "late")})
        res["lat"] = ctx.get(dut.lat_max[0])
        res["cn_sp"] = [(v["setpoint"], v["mode"]) for v in ctx.get(dut.cn_setpoints[0])]

    run(dut, tb)
    fr = tap.frames
    socs = [f.start for f in fr if f.data[14] == frames.MT_SOC]
    assert socs == [2, 2002, 4002, 6002]
    assert res == dict(cycles=4, cycle_overrun=0, soc_period_min=2000, soc_period_max=2000,
                       late=0, lat=2 * 5 + 48, cn_sp=sp)
    preq = [f for f in fr if f.data[14] == frames.MT_PREQ]
    assert preq[0].data == frames.with_fcs(frames.preq(MN_MAC, 1, frames.pack_setpoints(sp)))
    soa = [f for f in fr if f.data[14] == frames.MT_SOA]
    assert soa[0].data == frames.with_fcs(frames.soa(MN_MAC))
    pres = [f for f in fr if f.data[14] == frames.MT_PRES]
    assert all(f.port == 1 and frames.check_fcs(f.data) for f in pres) and len(pres) == 3
    # second PRes: the plant took the setpoints at the first PReq, sampled at the 2nd SoC
    fb = frames.unpack_feedback(frames.parse(pres[1].data[:-4])["payload"])
    assert [(x[0], x[4]) for x in fb if sp[fb.index(x)][1] == 0] == \
        [(s, 1) for s, mode in sp if mode == 0]


def test_mn_alone_counts_losses():
    """No CN answers: +8 per missing PRes, lost from the 2nd miss (threshold 15), and the
    timeout is counted from the PReq's end."""
    dut = MNNode(2)
    dec = DibitDecoder()
    snaps = []
    ctx_overrun = []

    async def tb(ctx):
        ctx.set(dut.cycle_ticks, 2000)
        ctx.set(dut.pres_timeout_ticks, 200)
        for t in range(6100):
            dec.sample(t, ctx.get(dut.rmii.tx_en), ctx.get(dut.rmii.txd))
            await ctx.tick()
            if ctx.get(dut.soc_stb):
                snaps.append((ctx.get(dut.thr[0]), ctx.get(dut.lost), ctx.get(dut.pres_miss[1])))
        ctx_overrun.append(ctx.get(dut.cycle_overrun))

    run(dut, tb)
    assert snaps == [(0, 0, 0), (8, 0, 1), (16, 3, 2), (24, 3, 3)]
    assert ctx_overrun == [0]
    f = dec.frames
    # PReq to 1, 200 idle clocks of timeout, then 3 clocks (NEXT, PREQ, framer start)
    assert [x.data[14] for x in f[:4]] == [1, 3, 3, 5]
    assert f[2].start - f[1].end == 200 + 3


def test_hub_delay_and_collisions():
    hub = Hub(3, delay=5)
    seen = {0: [], 1: [], 2: []}
    res = {}

    async def tb(ctx):
        dib = wire_dibits(frames.with_fcs(bytes(60)))
        for t in range(len(dib) + 300):
            if t < len(dib):
                ctx.set(hub.port0.tx_en, 1)
                ctx.set(hub.port0.txd, dib[t])
            else:
                ctx.set(hub.port0.tx_en, 0)
            # port 2 starts talking while port 0 still does: one collision
            ctx.set(hub.port2.tx_en, int(100 <= t < 110 or 200 <= t < 205))
            for p in seen:
                seen[p].append((ctx.get(hub.port(p).crs_dv), ctx.get(hub.port(p).rxd)))
            await ctx.tick()
        res["collisions"] = ctx.get(hub.collisions)

    run(hub, tb)
    dib = wire_dibits(frames.with_fcs(bytes(60)))
    # port 1 hears port 0's frame delayed by exactly 5 clocks, untouched outside the collisions
    first = [t for t, (c, _) in enumerate(seen[1]) if c][0]
    assert first == 5
    assert [d for _, d in seen[1][5:100 + 5]] == dib[:100]
    assert res["collisions"] == 2
    assert all(c == 0 for c, _ in seen[2][:5])
