"""SPI mode-1 master PHY for MyoRobotics motor boards: one 16-bit word per request.

Timing of one word, in clock cycles (``div`` = SCK period, ``H = div // 2``, ``L = div - H``)::

    ss_n  ‾‾‾‾\\_________________ ... ______________/‾‾‾‾ gap ‾‾‾‾\\___
    sck   _____|L|‾H‾|_L_|‾H‾|_ ... _L_|‾H‾|_______         (16 pulses)
               ^ SS low L cycles before the 1st rising edge (setup)
                   MOSI changes on rising edges (CPHA=1), MISO is sampled on falling edges,
                   SS rises 1 cycle after the 16th falling edge (hold).

SS is low for ``16*div + 1`` cycles and high for exactly ``gap`` cycles between words when the
next request is already waiting, so a word costs ``16*div + 1 + gap`` cycles (224 at 5 MHz
with the 63-cycle gap: 99.55 % of the wire limit 16/f_sck + t_gap).

MISO passes a 2-flip-flop synchroniser (it comes from another board), hence ``H >= 3``:
``div`` below 6 is treated as 6 (8.33 MHz at 50 MHz).
"""
from amaranth.hdl import Module, Mux, Signal, Cat, Const
from amaranth.lib import wiring
from amaranth.lib.cdc import FFSynchronizer
from amaranth.lib.wiring import In, Out

__all__ = ["SPIBusSignature", "SPIPhy", "MIN_DIV"]

MIN_DIV = 6


class SPIBusSignature(wiring.Signature):
    """Pins of one shared SPI bus with ``n_ss`` active-low slave selects (master view)."""

    def __init__(self, n_ss):
        if not isinstance(n_ss, int) or n_ss < 1:
            raise ValueError(f"n_ss must be a positive integer, not {n_ss!r}")
        super().__init__({
            "sck": Out(1),
            "mosi": Out(1),
            "miso": In(1),
            "ss_n": Out(n_ss, init=(1 << n_ss) - 1),
        })


class SPIPhy(wiring.Component):
    """Word-level SPI mode-1 master.

    Parameters: ``n_ss`` slave selects (1..64).

    Ports:
      * ``bus``: the pins (:class:`SPIBusSignature`).
      * ``div`` (8 bit, cycles per SCK period, 6..255) and ``gap`` (10 bit, SS-high cycles,
        1..1023): sampled when a word starts.
      * ``start``/``ready``: a word starts in a cycle where both are high (``tx`` sent MSB
        first to slave ``sel``).  ``ready`` rises in the last gap cycle, so a request held
        high gives back-to-back words with exactly ``gap`` SS-high cycles.
      * ``done``: one-cycle pulse with the received word on ``rx``.
    """

    def __init__(self, n_ss=1):
        if not isinstance(n_ss, int) or not 1 <= n_ss <= 64:
            raise ValueError(f"SPIPhy n_ss must be an integer in 1..64, not {n_ss!r}")
        self.n_ss = n_ss
        super().__init__({
            "bus": Out(SPIBusSignature(n_ss)),
            "div": In(8, init=10),
            "gap": In(10, init=63),
            "start": In(1),
            "sel": In(range(n_ss)),
            "tx": In(16),
            "ready": Out(1),
            "done": Out(1),
            "rx": Out(16),
        })

    def elaborate(self, platform):
        m = Module()
        miso = Signal()
        m.submodules.miso_sync = FFSynchronizer(self.bus.miso, miso, stages=2)

        div = Signal(8)
        m.d.comb += div.eq(Mux(self.div < MIN_DIV, MIN_DIV, self.div))
        hi = Signal(8)      # high phase length, latched per word
        lo = Signal(8)      # low phase length
        cnt = Signal(10)
        bit = Signal(range(16))
        shreg = Signal(16)
        rxreg = Signal(16)
        m.d.comb += self.rx.eq(rxreg)

        with m.FSM():
            with m.State("IDLE"):
                # cnt holds the remaining gap; the request is taken in the last gap cycle.
                m.d.comb += self.ready.eq(cnt == 0)
                with m.If(cnt != 0):
                    m.d.sync += cnt.eq(cnt - 1)
                with m.If(self.start & (cnt == 0)):
                    m.d.sync += [
                        shreg.eq(self.tx),
                        self.bus.ss_n.eq(~(Const(1, self.n_ss) << self.sel)),
                        hi.eq(div >> 1),
                        lo.eq(div - (div >> 1)),
                        cnt.eq(div - (div >> 1) - 1),
                        bit.eq(0),
                    ]
                    m.next = "LOW"
            with m.State("LOW"):
                m.d.sync += cnt.eq(cnt - 1)
                with m.If(cnt == 0):
                    # rising edge: mode 1 changes data on the leading edge
                    m.d.sync += [self.bus.sck.eq(1), self.bus.mosi.eq(shreg[15]),
                                 shreg.eq(shreg << 1), cnt.eq(hi - 1)]
                    m.next = "HIGH"
            with m.State("HIGH"):
                m.d.sync += cnt.eq(cnt - 1)
                with m.If(cnt == 0):
                    # falling edge: sample (the slave changed MISO H cycles ago)
                    m.d.sync += [self.bus.sck.eq(0), rxreg.eq(Cat(miso, rxreg[:15])),
                                 bit.eq(bit + 1), cnt.eq(lo - 1)]
                    with m.If(bit == 15):
                        m.next = "HOLD"
                    with m.Else():
                        m.next = "LOW"
            with m.State("HOLD"):
                # one cycle of SS hold after the last falling edge, then the gap
                m.d.comb += self.done.eq(1)
                m.d.sync += [self.bus.ss_n.eq(~0), self.bus.mosi.eq(0),
                             cnt.eq(Mux(self.gap == 0, 0, self.gap - 1))]
                m.next = "IDLE"
        return m
