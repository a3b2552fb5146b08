"""The virtual board: gateware plant == Python plant (bit-exact), and its SPI slave side."""
import random
from dataclasses import replace

import pytest
from amaranth.hdl import Module
from amaranth.lib import wiring

from cores.myocontrol.model import (FAST_TENDON, THESIS_PLANT, MyoBoardBus, Plant, PlantModel,
                                    PlantParams)
from cores.myocontrol.spi_phy import SPIPhy
from .simhelp import run


@pytest.mark.parametrize("params", [replace(THESIS_PLANT, step_cycles=1),
                                    replace(FAST_TENDON, step_cycles=1, f_load=300_000)])
def test_plant_matches_python(params):
    dut = Plant(params)
    ref = PlantModel(params)
    rng = random.Random(5)
    pwms = [rng.randrange(-4000, 4001) for _ in range(40)]
    seen = set()

    async def tb(ctx):
        for pwm in pwms:
            ctx.set(dut.pwm, pwm)
            ref.pwm = pwm
            for _ in range(15):
                await ctx.tick()
                ref.step()
                got = tuple(ctx.get(s) for s in (dut.xm, dut.vm, dut.xl, dut.vl, dut.position,
                                                 dut.velocity, dut.current, dut.displacement,
                                                 dut.load_position))
                want = (ref.xm, ref.vm, ref.xl, ref.vl, ref.position, ref.velocity,
                        ref.current, ref.displacement, ref.load_position)
                assert got == want
                seen.add(ref.xl > 0)

    run(dut, tb)
    if params.k_spring:
        assert seen == {True, False}, "the load should both rest and lift in this run"


def test_plant_params_validation():
    with pytest.raises(ValueError, match="k_pwm.*-1"):
        PlantParams(k_pwm=-1)
    with pytest.raises(ValueError, match="step_cycles.*0"):
        PlantParams(step_cycles=0)


def test_board_answers_frame_and_unplugged_reads_ones():
    """A PHY talks to a 2-board MyoBoardBus: word-late answers, PWM taken from word 1."""
    m = Module()
    m.submodules.phy = phy = SPIPhy(2)
    m.submodules.bb = bb = MyoBoardBus(2, replace(THESIS_PLANT, step_cycles=10**6), first_id=7)
    wiring.connect(m, phy.bus, bb.bus)
    frame = [0x8000, 0x7FFB, 0x0102, 0x0304] + [0] * 8
    got = []

    async def xfer(ctx, sel, words):
        rx = []
        for w in words:
            ctx.set(phy.sel, sel)
            ctx.set(phy.tx, w)
            ctx.set(phy.start, 1)
            await ctx.tick().until(phy.ready)
            ctx.set(phy.start, 0)
            await ctx.tick().until(phy.done)
            rx.append(ctx.get(phy.rx))
        return rx

    async def tb(ctx):
        ctx.set(phy.div, 6)
        ctx.set(phy.gap, 3)
        got.append(await xfer(ctx, 1, frame))
        got.append(await xfer(ctx, 1, frame))
        got.append(ctx.get(bb.pwm1))
        got.append(ctx.get(bb.pwm0))
        ctx.set(bb.plugged, 0b01)
        got.append(await xfer(ctx, 1, frame))

    run(m, tb)
    first, second, pwm1, pwm0, unplugged = got
    # one word late: error flags, message-type echo, then the PWM/ctrl words just received
    assert first[:5] == second[:5] == [0x0000, 0x8000, 0x7FFB, 0x0102, 0x0304]
    assert first[11] == 8                                     # sensor2 = board id 7 + 1
    assert pwm1 == -5 and pwm0 == 0
    assert unplugged == [0xFFFF] * 12
