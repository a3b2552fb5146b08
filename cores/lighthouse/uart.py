"""UART bridge: every good OOTX frame goes out as bytes on a TX-only UART (8N1).

Framing (42 bytes; multi-byte numbers big-endian, the thesis' "8-bit big-endian chunks"):

=====  ======  ================================================================
byte   value   meaning
=====  ======  ================================================================
0, 1   A5 5A   start marker
2      0 / 1   station (0 = A: second of a sync pair, 1 = B: first of a pair)
3, 4   00 21   payload length (33), big-endian
5..37          the 33 payload bytes in received order (their fields stay little-endian)
38..41         CRC32 (zlib) of the payload, big-endian
=====  ======  ================================================================

A receiver checks ``zlib.crc32(payload) == crc``.  Frames of both stations are queued (one
pending frame per station); a frame that completes while the same station's previous frame is
still queued replaces it.  At 115 200 baud a frame takes 3.6 ms, frames come every ~3 s.
"""
from amaranth import *
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from .ootx import OOTX_LENGTH

__all__ = ["UartTx", "OOTXUartBridge", "UART_FRAME_BYTES"]

UART_FRAME_BYTES = 5 + OOTX_LENGTH + 4


class UartTx(wiring.Component):
    """8N1 transmitter: ``data``/``valid`` accepted when ``ready``; ``divisor`` cycles per bit."""

    def __init__(self, divisor):
        if not isinstance(divisor, int) or divisor < 4:
            raise ValueError(f"UART divisor {divisor!r} must be an integer >= 4 cycles per bit")
        self.divisor = divisor
        super().__init__({"data": In(8), "valid": In(1), "ready": Out(1),
                          "tx": Out(1, init=1)})

    def elaborate(self, platform):
        m = Module()
        cnt = Signal(range(self.divisor))
        sr = Signal(10)               # stop, data[7..0], start: shifted out LSB first
        left = Signal(range(11))
        m.d.comb += self.ready.eq(left == 0)
        with m.If(self.ready):
            with m.If(self.valid):
                m.d.sync += [sr.eq(Cat(C(0, 1), self.data, C(1, 1))), left.eq(10),
                             cnt.eq(0)]
        with m.Else():
            m.d.comb += self.tx.eq(sr[0])
            with m.If(cnt == self.divisor - 1):
                m.d.sync += [cnt.eq(0), sr.eq(sr >> 1), left.eq(left - 1)]
            with m.Else():
                m.d.sync += cnt.eq(cnt + 1)
        with m.If(self.ready):
            m.d.comb += self.tx.eq(1)
        return m


class OOTXUartBridge(wiring.Component):
    """Queues good frames of the two stations and sends them through a :class:`UartTx`."""

    def __init__(self, clk_hz=50e6, baud=115200):
        if not isinstance(baud, (int, float)) or baud <= 0:
            raise ValueError(f"uart_baud {baud!r} must be a positive number")
        self.divisor = int(round(clk_hz / baud))
        if self.divisor < 4:
            raise ValueError(f"uart_baud {baud!r} too high for clk_hz {clk_hz!r}")
        L = 8 * OOTX_LENGTH
        super().__init__({
            "enable": In(1),
            "frame_stb": In(2), "payload0": In(L), "payload1": In(L),
            "crc0": In(32), "crc1": In(32),
            "tx": Out(1, init=1), "busy": Out(1),
        })

    def elaborate(self, platform):
        m = Module()
        m.submodules.tx = tx = UartTx(self.divisor)
        m.d.comb += self.tx.eq(tx.tx)
        pending = Signal(2)
        sending = Signal()
        k = Signal(range(UART_FRAME_BYTES))
        m.d.comb += self.busy.eq(sending | pending.any())

        # the whole frame is loaded into a shift register when it starts: cheaper than a
        # 42-way byte multiplexer, and the frame cannot change under the transmitter
        def frame(s):
            payload = self.payload1 if s else self.payload0
            crc = self.crc1 if s else self.crc0
            b = [C(0xA5, 8), C(0x5A, 8), C(s, 8), C(OOTX_LENGTH >> 8, 8), C(OOTX_LENGTH & 0xFF, 8)]
            b += [payload[8 * i:8 * i + 8] for i in range(OOTX_LENGTH)]
            b += [crc[24:32], crc[16:24], crc[8:16], crc[0:8]]
            return Cat(*b)
        sr = Signal(8 * UART_FRAME_BYTES)
        m.d.comb += [tx.data.eq(sr[:8]), tx.valid.eq(sending)]

        new = Mux(self.enable, self.frame_stb, 0)
        with m.If(~sending):
            with m.If(pending[0]):
                m.d.sync += [sending.eq(1), sr.eq(frame(0)), k.eq(0),
                             pending.eq((pending & ~1) | new)]
            with m.Elif(pending[1]):
                m.d.sync += [sending.eq(1), sr.eq(frame(1)), k.eq(0),
                             pending.eq((pending & ~2) | new)]
            with m.Else():
                m.d.sync += pending.eq(pending | new)
        with m.Else():
            m.d.sync += pending.eq(pending | new)
            with m.If(tx.ready):
                m.d.sync += sr.eq(sr >> 8)
                with m.If(k == UART_FRAME_BYTES - 1):
                    m.d.sync += sending.eq(0)
                with m.Else():
                    m.d.sync += k.eq(k + 1)
        return m
