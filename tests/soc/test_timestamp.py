"""Timestamp core in the Amaranth simulator: exact counts, latch timing, constants."""
import pytest
from amaranth.sim import Simulator

from cores.timestamp import Timestamp


def test_counts_every_cycle_and_latches_in_the_strobe_cycle():
    dut = Timestamp(50_000_000)
    sim = Simulator(dut)
    sim.add_clock(20e-9)
    seen = {}

    async def bench(ctx):
        assert ctx.get(dut.csr.clk_hz) == 50_000_000
        await ctx.tick().repeat(10)
        seen["before"] = ctx.get(dut.count)
        ctx.set(dut.csr.latch_stb, 1)
        await ctx.tick()
        ctx.set(dut.csr.latch_stb, 0)
        seen["latched"] = ctx.get(dut.csr.value)
        await ctx.tick().repeat(5)
        seen["later"] = ctx.get(dut.count)
        seen["held"] = ctx.get(dut.csr.value)

    sim.add_testbench(bench)
    sim.run()
    assert seen["before"] == 10                       # one count per clock from reset
    assert seen["latched"] == seen["before"]          # value of the strobe cycle, not later
    assert seen["later"] == seen["before"] + 6
    assert seen["held"] == seen["latched"]            # stays until the next latch


@pytest.mark.parametrize("bad", [0, -5, 2**32, 1.5e6])
def test_rejects_bad_clock(bad):
    with pytest.raises(ValueError, match=repr(bad)):
        Timestamp(bad)
