"""Destination-MAC filter on the RMII RX path toward LiteEth.

On a POWERLINK hub every node receives every frame: per cycle the MN gets each CN's PRes (its
engine already collects them in gateware) and a CN gets the other CNs' PReqs and PRes.  In
LiteEth each of them takes one of the few RX slots until the polled firmware frees it; a
firmware held up for a cycle or two (console output) then finds the slots full of frames it
would have thrown away, and the frame it waited for - a CN's SDO answer, a SoA - is dropped
by LiteEth (``hw_dropped``).  The filter keeps those frames out of LiteEth altogether.

The decision needs the destination MAC (frame bytes 0..5), which is on the wire 56 clocks
after the carrier rose (preamble + SFD 32 clocks, 6 bytes at 4 clocks).  So the stream toward
LiteEth is delayed by :data:`DELAY` clocks and a dropped frame never starts there: LiteEth
sees nothing of it (no slot, no error count).  A frame whose verdict is not known when its
delayed copy starts (a preamble of 10 bytes or more, a carrier glitch) is passed whole.
"""
from amaranth.hdl import Module, Signal, Cat, Const, Mux
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from . import frames
from .rmii import RxBytesSignature

__all__ = ["RxFilter", "DELAY"]

DELAY = 64      # clocks (1.28 us): > 57, the clock the verdict is registered after the rise


class RxFilter(wiring.Component):
    """``crs_dv``/``rxd`` in (the pads), ``rx`` in (the same stream's bytes, from an
    :class:`~.rmii.RMIIRx` on it), ``mac_crs_dv``/``mac_rxd`` out: the input delayed by
    :data:`DELAY` clocks, except frames whose destination MAC is

    * the PRes multicast address (01:11:1E:00:00:02) while ``drop_pres`` is high, or
    * a unicast address other than ``own_mac`` (48 bit, first byte in bits 7:0) while
      ``drop_unicast`` is high;

    those stay off the output (``crs_dv`` low, ``rxd`` 0) and count ``filtered`` (16 bit,
    wrapping).  Broadcast and the other multicast groups always pass.  The controls are
    taken per frame, when the destination MAC has been received.
    """

    def __init__(self):
        super().__init__({
            "crs_dv": In(1), "rxd": In(2), "rx": In(RxBytesSignature()),
            "drop_pres": In(1), "drop_unicast": In(1), "own_mac": In(48),
            "mac_crs_dv": Out(1), "mac_rxd": Out(2),
            "filtered": Out(16),
        })

    def elaborate(self, platform):
        m = Module()
        rx = self.rx

        # --- verdict on the undelayed stream
        carrier_prev = Signal()
        since_rise = Signal(range(DELAY + 2))    # clocks since the carrier last rose
        dst = Signal(48)
        decided, drop = Signal(), Signal()
        m.d.sync += carrier_prev.eq(self.crs_dv)
        with m.If(self.crs_dv & ~carrier_prev):
            m.d.sync += [since_rise.eq(1), decided.eq(0)]
        with m.Elif(since_rise != DELAY + 1):
            m.d.sync += since_rise.eq(since_rise + 1)
        with m.If(rx.stb & (rx.index < 6)):
            m.d.sync += dst.word_select(rx.index[:3], 8).eq(rx.data)
        with m.If(rx.stb & (rx.index == 5)):
            addr = Cat(dst[:40], rx.data)
            pres = Const(int.from_bytes(frames.MAC_PRES, "little"), 48)
            unicast = ~addr[0]                   # I/G bit: the LSB of the first byte
            m.d.sync += [decided.eq(1),
                         drop.eq((self.drop_pres & (addr == pres)) |
                                 (self.drop_unicast & unicast & (addr != self.own_mac)))]

        # --- the delayed stream: a frame's copy starts DELAY clocks after it did; its verdict
        # is valid only if no other carrier rose in between (since_rise == DELAY)
        line = Signal(3 * DELAY)
        m.d.sync += line.eq(Cat(self.crs_dv, self.rxd, line[:-3]))
        d_crs, d_rxd = line[-3], line[-2:]
        d_prev, gate = Signal(), Signal()
        m.d.sync += d_prev.eq(d_crs)
        start = d_crs & ~d_prev
        shut = Signal()
        m.d.comb += shut.eq(Mux(start, decided & drop & (since_rise == DELAY), gate))
        with m.If(start):
            m.d.sync += gate.eq(shut)
            with m.If(shut):
                m.d.sync += self.filtered.eq(self.filtered + 1)
        m.d.comb += [self.mac_crs_dv.eq(d_crs & ~shut),
                     self.mac_rxd.eq(Mux(shut, 0, d_rxd))]
        return m
