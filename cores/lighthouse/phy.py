"""Sensor PHY: two-flop synchroniser and glitch filter for N lighthouse sensor lines.

A TS3633/TS4231-style sensor drives a digital envelope of the IR light (high = light).  The
lines are asynchronous to the gateware clock, so each passes two flops first.  The filter
then only follows a level that has been stable for ``glitch_cycles`` consecutive cycles:
shorter pulses and dropouts (ringing, EMI spikes) never reach the decoder.  Both edges are
delayed by the same ``glitch_cycles + 2`` cycles, so pulse widths and the time between pulses
are preserved exactly.
"""
from amaranth import *
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

__all__ = ["SensorPHY"]


class SensorPHY(wiring.Component):
    """``sensors`` raw lines in, ``filt`` clean lines out; ``glitch`` pulses for one cycle
    whenever a pulse or dropout shorter than ``glitch_cycles`` (1..64) was removed on any line.
    """

    def __init__(self, sensors, glitch_cycles=4):
        if not isinstance(sensors, int) or sensors < 1:
            raise ValueError(f"sensors {sensors!r} must be a positive integer")
        if not isinstance(glitch_cycles, int) or not 1 <= glitch_cycles <= 64:
            raise ValueError(f"glitch_cycles {glitch_cycles!r} must be an integer in 1..64")
        self.n = sensors
        self.g = glitch_cycles
        super().__init__({"pins": In(sensors), "filt": Out(sensors), "glitch": Out(1)})

    def elaborate(self, platform):
        m = Module()
        s1 = Signal(self.n)
        s2 = Signal(self.n)
        # the first flop may go metastable; nothing but the second flop reads it
        m.d.sync += [s1.eq(self.pins), s2.eq(s1)]
        glitches = []
        for i in range(self.n):
            cnt = Signal(range(self.g), name=f"cnt{i}")
            with m.If(s2[i] != self.filt[i]):
                with m.If(cnt == self.g - 1):
                    m.d.sync += [self.filt[i].eq(s2[i]), cnt.eq(0)]
                with m.Else():
                    m.d.sync += cnt.eq(cnt + 1)
            with m.Else():
                m.d.sync += cnt.eq(0)
            # a level change that went back before it was accepted: one removed glitch
            glitches.append((cnt != 0) & (s2[i] == self.filt[i]))
        m.d.sync += self.glitch.eq(Cat(glitches).any())
        return m
