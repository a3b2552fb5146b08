"""ESP8266 SPI bridge: an SPI master (mode 0: SCK idles low, MOSI set up before the rising
edge and changed after the falling edge, MSB first) that, on each trigger (a non-skip sync),
sends the latest result word of every sensor as the ESP8266 slave's "write data" transfers:

    CS low | 0x02 (write command) | 0x00 (address) | 8 x u32 little-endian | CS high

i.e. 34 bytes per transfer and ceil(N / 8) transfers, sensors 8t .. 8t+7 in transfer t
(missing sensors of the last transfer are sent as 0).  SCK runs at ``clk / (2 * half)``;
``gap`` idle cycles separate transfers (the ESP needs them to re-arm its slave buffer).
A trigger while a burst is still running is ignored and counted (``ev_skipped``).
"""
from amaranth import *
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

__all__ = ["EspSpiBridge", "ESP_TRANSFER_BYTES"]

ESP_TRANSFER_BYTES = 34


class EspSpiBridge(wiring.Component):
    """``rd_addr``/``rd_data``: synchronous read port (1 cycle) of the latest-word memory."""

    def __init__(self, sensors, half=13, gap=500):
        if not isinstance(half, int) or half < 2:
            raise ValueError(f"ESP SPI half period {half!r} must be an integer >= 2 cycles")
        if not isinstance(gap, int) or gap < 1:
            raise ValueError(f"ESP SPI gap {gap!r} must be an integer >= 1 cycle")
        self.n, self.half, self.gap = sensors, half, gap
        self.transfers = (sensors + 7) // 8
        super().__init__({
            "enable": In(1), "trigger": In(1),
            "rd_addr": Out(range(max(2, sensors))), "rd_data": In(32),
            "sck": Out(1), "mosi": Out(1), "cs_n": Out(1, init=1),
            "busy": Out(1), "ev_skipped": Out(1),
        })

    def elaborate(self, platform):
        m = Module()
        cnt = Signal(range(max(self.half, self.gap) + 1))
        t = Signal(range(self.transfers))
        b = Signal(range(ESP_TRANSFER_BYTES))
        bit = Signal(3)
        sr = Signal(8)
        shift = Signal()
        sensor = Signal(range(8 * self.transfers))
        m.d.comb += sensor.eq(t * 8 + ((b - 2) >> 2)[:3])
        m.d.comb += self.rd_addr.eq(sensor)
        q = (b - 2)[:2]
        word_byte = Array(self.rd_data[8 * i:8 * i + 8] for i in range(4))[q]
        value = Mux(b == 0, 0x02, Mux(b == 1, 0x00, Mux(sensor < self.n, word_byte, 0)))
        m.d.comb += self.mosi.eq(sr[7])
        m.d.sync += self.ev_skipped.eq(0)

        with m.FSM():
            with m.State("IDLE"):
                m.d.comb += self.cs_n.eq(1)
                with m.If(self.trigger & self.enable):
                    m.d.sync += [t.eq(0), cnt.eq(0)]
                    m.next = "SETUP"
            with m.State("SETUP"):
                m.d.comb += [self.busy.eq(1), self.cs_n.eq(0)]
                with m.If(cnt == self.half - 1):
                    m.d.sync += [b.eq(0), cnt.eq(0)]
                    m.next = "LOAD"
                with m.Else():
                    m.d.sync += cnt.eq(cnt + 1)
            with m.State("LOAD"):          # rd_addr valid now, data next cycle
                m.d.comb += [self.busy.eq(1), self.cs_n.eq(0)]
                m.next = "LOAD2"
            with m.State("LOAD2"):
                m.d.comb += [self.busy.eq(1), self.cs_n.eq(0)]
                m.d.sync += [sr.eq(value), bit.eq(7), cnt.eq(0)]
                m.next = "LOW"
            with m.State("LOW"):
                m.d.comb += [self.busy.eq(1), self.cs_n.eq(0)]
                # MOSI moves one cycle after the falling edge: hold time for the slave
                with m.If(shift):
                    m.d.sync += [sr.eq(sr << 1), shift.eq(0)]
                with m.If(cnt == self.half - 1):
                    m.d.sync += cnt.eq(0)
                    m.next = "HIGH"
                with m.Else():
                    m.d.sync += cnt.eq(cnt + 1)
            with m.State("HIGH"):
                m.d.comb += [self.busy.eq(1), self.sck.eq(1), self.cs_n.eq(0)]
                with m.If(cnt == self.half - 1):
                    m.d.sync += cnt.eq(0)
                    with m.If(bit == 0):
                        with m.If(b == ESP_TRANSFER_BYTES - 1):
                            m.next = "HOLD"
                        with m.Else():
                            m.d.sync += b.eq(b + 1)
                            m.next = "LOAD"
                    with m.Else():
                        m.d.sync += [shift.eq(1), bit.eq(bit - 1)]
                        m.next = "LOW"
                with m.Else():
                    m.d.sync += cnt.eq(cnt + 1)
            with m.State("HOLD"):
                m.d.comb += [self.busy.eq(1), self.cs_n.eq(0)]
                with m.If(cnt == self.half - 1):
                    m.d.sync += cnt.eq(0)
                    m.next = "GAP"
                with m.Else():
                    m.d.sync += cnt.eq(cnt + 1)
            with m.State("GAP"):
                m.d.comb += [self.busy.eq(1), self.cs_n.eq(1)]
                with m.If(cnt == self.gap - 1):
                    m.d.sync += cnt.eq(0)
                    with m.If(t == self.transfers - 1):
                        m.next = "IDLE"
                    with m.Else():
                        m.d.sync += t.eq(t + 1)
                        m.next = "SETUP"
                with m.Else():
                    m.d.sync += cnt.eq(cnt + 1)
        with m.If(self.busy & self.trigger):
            m.d.sync += self.ev_skipped.eq(1)
        return m
