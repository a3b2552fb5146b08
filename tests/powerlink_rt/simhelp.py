"""Helpers for the Amaranth-simulator tests of cores/powerlink: run a testbench, drive RMII
di-bits of a frame, capture a TX port."""
from amaranth.sim import Simulator

from cores.powerlink import frames

CLK = 20e-9     # 50 MHz RMII reference clock


def run(dut, *testbenches, background=()):
    """Run testbenches to completion; ``background`` testbenches (monitors looping forever)
    stop with them."""
    sim = Simulator(dut)
    sim.add_clock(CLK)
    for tb in testbenches:
        sim.add_testbench(tb)
    for tb in background:
        sim.add_testbench(tb, background=True)
    sim.run()


class Driver:
    """Drives RMII RX pins frame by frame and counts the clocks it waited (``t``): a value
    set when ``t == c`` is on the wire in clock c, the same numbering a monitor testbench
    gets by counting its own ticks from 0."""

    def __init__(self, ctx, crs_dv, rxd):
        self.ctx, self.crs_dv, self.rxd, self.t = ctx, crs_dv, rxd, 0
        self.ends = []      # clock after the last di-bit of each frame

    async def idle(self, n):
        for _ in range(n):
            await self.ctx.tick()
            self.t += 1

    async def frame(self, data, idle_after=48):
        for d in wire_dibits(data):
            self.ctx.set(self.crs_dv, 1)
            self.ctx.set(self.rxd, d)
            await self.idle(1)
        self.ctx.set(self.crs_dv, 0)
        self.ctx.set(self.rxd, 0)
        self.ends.append(self.t)
        await self.idle(idle_after)


def wire_dibits(frame_bytes_with_fcs):
    """Di-bits of a frame on the wire: preamble 0x55 x7, SFD 0xD5, bytes LSB di-bit first."""
    out = []
    for b in bytes([0x55] * 7 + [0xD5]) + bytes(frame_bytes_with_fcs):
        out += [(b >> s) & 3 for s in (0, 2, 4, 6)]
    return out


async def drive_frame(ctx, crs_dv, rxd, data, idle_after=48):
    """Put one frame (bytes after the SFD, FCS included) on an RX port, then idle clocks."""
    for d in wire_dibits(data):
        ctx.set(crs_dv, 1)
        ctx.set(rxd, d)
        await ctx.tick()
    ctx.set(crs_dv, 0)
    ctx.set(rxd, 0)
    for _ in range(idle_after):
        await ctx.tick()


def fcs_frame(frame):
    return frames.with_fcs(frame)
