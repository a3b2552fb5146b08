"""N-port Ethernet hub (repeater) on RMII, for the network model.

Every port's TX goes to every *other* port's RX after a fixed ``delay`` in clocks (default 23
= 460 ns, the latency of a class-2 repeater).  When two or more ports transmit at the same
clock (at the hub's inputs) the outputs carry the OR of the signals, which no receiver
accepts (bad FCS), and ``collisions`` counts the event once; ``collision`` is high while it
lasts.  No jam pattern or fragment extension is generated: POWERLINK's schedule never
produces collisions, the counter is there to prove it.
"""
from amaranth.hdl import Module, Signal, Cat
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from .rmii import RMIISignature

__all__ = ["Hub"]


class Hub(wiring.Component):
    """``n_ports`` (2..64) RMII ports ``port0`` .. (PHY side: ``tx_en``/``txd`` in from the
    node, ``crs_dv``/``rxd`` out to it); ``delay`` clocks (1..1000) from any input to the
    other outputs; ``collisions`` (16 bit) and ``collision``."""

    def __init__(self, n_ports, delay=23):
        if not isinstance(n_ports, int) or not 2 <= n_ports <= 64:
            self._MustUse__silence = True
            raise ValueError(f"Hub n_ports must be an integer in 2..64, not {n_ports!r}")
        if not isinstance(delay, int) or not 1 <= delay <= 1000:
            self._MustUse__silence = True
            raise ValueError(f"Hub delay must be an integer in 1..1000 clocks, not {delay!r}")
        self.n, self.delay = n_ports, delay
        members = {f"port{i}": In(RMIISignature()) for i in range(n_ports)}
        members.update(collisions=Out(16), collision=Out(1))
        super().__init__(members)

    def port(self, i):
        return getattr(self, f"port{i}")

    def elaborate(self, platform):
        m = Module()
        delayed = []
        for i in range(self.n):
            p = self.port(i)
            # one 3-bit word per clock: a shift register is the repeater's FIFO
            line = [Signal(3, name=f"dly{i}_{k}") for k in range(self.delay)]
            m.d.sync += line[0].eq(Cat(p.txd & p.tx_en.replicate(2), p.tx_en))
            for a, b in zip(line, line[1:]):
                m.d.sync += b.eq(a)
            delayed.append(line[-1])
        for i in range(self.n):
            others = [d for j, d in enumerate(delayed) if j != i]
            word = others[0]
            for d in others[1:]:
                word = word | d
            m.d.comb += [self.port(i).rxd.eq(word[:2]), self.port(i).crs_dv.eq(word[2])]
        active = Cat(self.port(i).tx_en for i in range(self.n))
        two = Signal()
        # at least two bits set: active & (active - 1) clears the lowest one
        m.d.comb += two.eq((active & (active - 1)).any())
        m.d.sync += self.collision.eq(two)
        with m.If(two & ~self.collision):
            m.d.sync += self.collisions.eq(self.collisions + 1)
        return m
