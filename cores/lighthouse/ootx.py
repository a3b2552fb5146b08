"""OOTX frame decoder for one base station (one data bit per sync pulse, ~120 bit/s).

Frame (reference sheet): 17 zeros and a 1 (preamble), then data bits with a stuffing bit of
value 1 after every 16 data bits; data = u16 payload length (little-endian), payload, one zero
pad byte if the length is odd, CRC32 (zlib/IEEE) of the payload, little-endian.  Bits are
MSB-first within each byte.

Only protocol-6 frames (length 33) are accepted; another length, a stuffing bit of 0, a lost
bit (``lost``: a sync of this station was missed) or a CRC mismatch end the frame as *bad*.
On a good CRC the 33 payload bytes are latched into ``payload`` (byte k at bits 8k..8k+7, so a
little-endian field at byte offset o is simply ``payload[8*o : 8*(o+size)]``), ``valid`` goes
high and ``frame_stb`` pulses once.  The counters wrap at 2^16.
"""
from amaranth import *
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

__all__ = ["OOTXDecoder", "OOTX_LENGTH", "OOTX_FIELDS", "crc32_byte"]

OOTX_LENGTH = 33
CRC32_POLY = 0xEDB88320          # reflected IEEE polynomial (zlib.crc32)

# (name, byte offset, size in bytes) of the protocol-6 payload; float16 fields stay raw bits
OOTX_FIELDS = [
    ("fw_version", 0x00, 2), ("id", 0x02, 4),
    ("phase0", 0x06, 2), ("phase1", 0x08, 2), ("tilt0", 0x0A, 2), ("tilt1", 0x0C, 2),
    ("unlock_count", 0x0E, 1), ("hw_version", 0x0F, 1),
    ("curve0", 0x10, 2), ("curve1", 0x12, 2),
    ("accel_x", 0x14, 1), ("accel_y", 0x15, 1), ("accel_z", 0x16, 1),
    ("gibphase0", 0x17, 2), ("gibphase1", 0x19, 2), ("gibmag0", 0x1B, 2), ("gibmag1", 0x1D, 2),
    ("mode", 0x1F, 1), ("faults", 0x20, 1),
]


def crc32_byte(crc, byte):
    """Amaranth expression: the reflected CRC32 register after one byte (LSB first)."""
    for i in range(8):
        fb = crc[0] ^ byte[i]
        crc = crc[1:] ^ Mux(fb, CRC32_POLY, 0)
    return crc


class OOTXDecoder(wiring.Component):
    """``bit``/``stb``: one OOTX data bit; ``lost``: a bit of this station is missing."""

    def __init__(self):
        super().__init__({
            "bit": In(1), "stb": In(1), "lost": In(1),
            "payload": Out(8 * OOTX_LENGTH), "crc": Out(32), "valid": Out(1),
            "frame_stb": Out(1), "good": Out(16), "bad": Out(16),
        })

    def elaborate(self, platform):
        m = Module()
        total = 2 + OOTX_LENGTH + (OOTX_LENGTH & 1) + 4     # bytes after the preamble
        zeros = Signal(range(18))
        in_frame = Signal()
        wcnt = Signal(range(17))       # data bits of the current 16-bit word; 16: stuffing next
        bcnt = Signal(3)
        byte_sr = Signal(7)
        j = Signal(range(total))
        len_lo = Signal(8)
        buf = Signal(8 * OOTX_LENGTH)
        crc = Signal(32)
        crc_rx = Signal(24)
        m.d.sync += self.frame_stb.eq(0)

        bad = Signal()
        with m.If(bad):
            m.d.sync += [self.bad.eq(self.bad + 1), in_frame.eq(0)]

        with m.If(self.lost):
            m.d.sync += zeros.eq(0)
            m.d.comb += bad.eq(in_frame)
        with m.Elif(self.stb):
            m.d.sync += zeros.eq(Mux(self.bit, 0, Mux(zeros == 17, 17, zeros + 1)))
            with m.If(~in_frame):
                with m.If(self.bit & (zeros == 17)):
                    m.d.sync += [in_frame.eq(1), wcnt.eq(0), bcnt.eq(0), j.eq(0),
                                 crc.eq(0xFFFFFFFF)]
            with m.Elif(wcnt == 16):
                m.d.sync += wcnt.eq(0)
                m.d.comb += bad.eq(~self.bit)            # framing lost
            with m.Else():
                m.d.sync += [wcnt.eq(wcnt + 1), bcnt.eq(bcnt + 1),
                             byte_sr.eq(Cat(self.bit, byte_sr[:6]))]
                nb = Cat(self.bit, byte_sr)              # MSB first: first bit ends in bit 7
                with m.If(bcnt == 7):
                    m.d.sync += j.eq(j + 1)
                    with m.If(j == 0):
                        m.d.sync += len_lo.eq(nb)
                    with m.Elif(j == 1):
                        m.d.comb += bad.eq(Cat(len_lo, nb) != OOTX_LENGTH)
                    with m.Elif(j < 2 + OOTX_LENGTH):
                        m.d.sync += [buf.eq(Cat(buf[8:], nb)), crc.eq(crc32_byte(crc, nb))]
                    with m.Elif(j < total - 4):
                        pass                             # pad byte, not in the CRC
                    with m.Elif(j < total - 1):
                        m.d.sync += crc_rx.eq(Cat(crc_rx[8:], nb))
                    with m.Else():
                        rx = Cat(crc_rx, nb)
                        m.d.sync += in_frame.eq(0)
                        with m.If(rx == (crc ^ 0xFFFFFFFF)):
                            m.d.sync += [self.payload.eq(buf), self.crc.eq(rx),
                                         self.valid.eq(1), self.frame_stb.eq(1),
                                         self.good.eq(self.good + 1)]
                        with m.Else():
                            m.d.comb += bad.eq(1)
        return m
