"""Free-running 64-bit cycle counter shared by the SoC's cores.

The counter counts sys-clock cycles from reset (50 MHz on every target: 2^64 cycles is
~11 700 years, so it never wraps in practice).  Other cores take ``count`` as their time base,
e.g. lighthouse hits are stamped with it, so all timestamps of the SoC are comparable.

The CPU reads it through a latch: a write to ``latch`` copies the counter into ``value`` in
the same cycle, so the two 32-bit halves the CPU reads afterwards belong together.
"""
from amaranth import Module, Signal
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from .regmap import Reg, RegisterMap

__all__ = ["Timestamp", "REGS"]

REGS = RegisterMap("timestamp", [
    Reg.simple("latch", "rw", 1, strobe=True,
               desc="Write (any value) to copy the running counter into `value`."),
    Reg.simple("value", "ro", 64, desc="Counter value at the last `latch` write, sys-clock cycles."),
    Reg.simple("clk_hz", "ro", 32, desc="Frequency of the counted clock, Hz (a build constant)."),
], desc="Free-running 64-bit sys-clock cycle counter.")


class Timestamp(wiring.Component):
    """64-bit cycle counter.

    Parameters
    ----------
    clk_hz : int
        Frequency of the ``sync`` clock in Hz (1 .. 2**32-1); reported to the CPU.

    Ports
    -----
    count : Out(64)
        The running counter, for other cores.
    csr : In(REGS.signature())
        CPU registers (see :data:`REGS`).
    """
    regmap = REGS

    def __init__(self, clk_hz):
        if not isinstance(clk_hz, int) or not 0 < clk_hz < (1 << 32):
            self._MustUse__silence = True   # a rejected instance is not an unused design
            raise ValueError(f"clk_hz must be an integer in 1..2**32-1 Hz, not {clk_hz!r}")
        self.clk_hz = clk_hz
        super().__init__({"count": Out(64), "csr": In(REGS.signature())})

    def elaborate(self, platform):
        m = Module()
        count = Signal(64)
        m.d.sync += count.eq(count + 1)
        m.d.comb += [self.count.eq(count), self.csr.clk_hz.eq(self.clk_hz)]
        with m.If(self.csr.latch_stb):
            m.d.sync += self.csr.value.eq(count)
        return m
