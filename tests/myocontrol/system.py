"""Test system: MyoControl + one MyoBoardBus of virtual boards per bus, MISO overridable."""
from amaranth.hdl import Module, Signal, Mux, Elaboratable

from cores.myocontrol import MyoControl
from cores.myocontrol.model import FAST_PLANT, MyoBoardBus

FAST_SPI = dict(sck_freq=50e6 / 6, ss_gap=2)   # 12 * (16*6 + 1 + 2) = 1188 cycles per frame
FRAME = 1188


class System(Elaboratable):
    """``force_en[b]``/``force_val[b]`` replace bus b's MISO (stuck line)."""

    def __init__(self, buses=1, boards=1, plant=FAST_PLANT, **kw):
        self.mc = MyoControl(buses, boards, **{**FAST_SPI, **kw})
        self.bbs = [MyoBoardBus(boards, plant, first_id=16 * b) for b in range(buses)]
        self.force_en = Signal(buses)
        self.force_val = Signal(buses)

    def elaborate(self, platform):
        m = Module()
        m.submodules.mc = self.mc
        for b, bb in enumerate(self.bbs):
            m.submodules[f"bb{b}"] = bb
            spi = getattr(self.mc, f"spi{b}")
            m.d.comb += [bb.bus.sck.eq(spi.sck), bb.bus.mosi.eq(spi.mosi), bb.bus.ss_n.eq(spi.ss_n),
                         spi.miso.eq(Mux(self.force_en[b], self.force_val[b], bb.bus.miso))]
        return m
