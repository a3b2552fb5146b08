"""RMII PHY-side bit streams at 50 MHz (100 Mbit/s): one di-bit per clock, LSB di-bit first.

:class:`RMIIRx` turns ``crs_dv``/``rxd`` into bytes after the preamble (0x55 x 7) and SFD
(0xD5) and checks the Ethernet FCS in gateware; :class:`RMIITx` sends a byte stream as
preamble + SFD + data (zero-padded to 60 bytes) + FCS and keeps the 96-bit inter-frame gap
(48 clocks) after every frame on the wire, its own and received ones (carrier deference).

Clock budget of one frame of L bytes (L >= 60, without FCS): 32 clocks preamble+SFD,
4*L data, 16 FCS, then >= 48 idle clocks: ``4*L + 96`` clocks per frame slot.

The model assumes a clean ``crs_dv`` envelope (high from the first preamble di-bit to the last
FCS di-bit): the 100 Mbit/s CRS/DV toggling of a real PHY at the end of a frame and RX_ER are
not modelled.  Both sides share the 50 MHz reference clock, as RMII does.
"""
from amaranth.hdl import Module, Signal, Cat, Const, Mux
from amaranth.lib import data, stream, wiring
from amaranth.lib.wiring import In, Out

__all__ = ["RMIISignature", "RxBytesSignature", "TxByte", "RMIIRx", "RMIITx", "OnRMII",
           "crc32_dibit", "IFG_CLOCKS", "CRC_RESIDUE", "CLK_NS"]

IFG_CLOCKS = 48             # 96 bit times at 2 bits per clock
CLK_NS = 20                 # one clock of the 50 MHz RMII reference
CRC_POLY = 0xEDB88320       # IEEE 802.3 CRC-32, reflected (LSB first, as the bits go out)
CRC_RESIDUE = 0xDEBB20E3    # register after data+FCS of a good frame (no final inversion)
MAX_LEN = 2047              # byte counters are 11 bit; longer frames are counted as bad

TxByte = data.StructLayout({"data": 8, "last": 1})


class RMIISignature(wiring.Signature):
    """The RMII data pins of one node, seen from the node (MAC side): ``tx_en``/``txd`` out,
    ``crs_dv``/``rxd`` in."""

    def __init__(self):
        super().__init__({"tx_en": Out(1), "txd": Out(2), "crs_dv": In(1), "rxd": In(2)})


class RxBytesSignature(wiring.Signature):
    """Received bytes (source view).

    * ``sof``: one-clock pulse after the SFD; the next byte has ``index`` 0.
    * ``stb``: one-clock pulse with byte ``data`` at position ``index`` (0 = first dst MAC
      byte; the FCS bytes come through too).
    * ``eof``: one-clock pulse the clock after ``crs_dv`` fell; ``length`` (bytes incl. FCS)
      and ``fcs_ok`` (CRC good, whole bytes, 64..2047 bytes) hold from then to the next eof.
    * ``carrier``: ``crs_dv`` itself (no delay), for deference and latency counters.
    """

    def __init__(self):
        super().__init__({
            "sof": Out(1), "stb": Out(1), "data": Out(8), "index": Out(11),
            "eof": Out(1), "fcs_ok": Out(1), "length": Out(11), "carrier": Out(1),
        })


def crc32_dibit(crc, dibit):
    """Next CRC register after one di-bit (bit 0 first), as an Amaranth expression."""
    for i in range(2):
        fb = crc[0] ^ dibit[i]
        crc = Cat(crc[1:], Const(0, 1)) ^ Mux(fb, Const(CRC_POLY, 32), Const(0, 32))
    return crc


class RMIIRx(wiring.Component):
    """RX deframer: ``crs_dv``/``rxd`` in, :class:`RxBytesSignature` out.

    Counters (16 bit, wrapping): ``frames_ok`` and ``frames_bad`` (bad FCS, a partial byte at
    the end, shorter than 64 or longer than 2047 bytes).
    """

    def __init__(self):
        super().__init__({
            "crs_dv": In(1), "rxd": In(2),
            "rx": Out(RxBytesSignature()),
            "frames_ok": Out(16), "frames_bad": Out(16),
        })

    def elaborate(self, platform):
        m = Module()
        rx = self.rx
        hunt = Signal(8)        # last 4 di-bits, newest at the top: finds the SFD
        sh = Signal(8)
        phase = Signal(2)
        count = Signal(12)
        crc = Signal(32)
        m.d.comb += rx.carrier.eq(self.crs_dv)
        m.d.sync += [rx.sof.eq(0), rx.stb.eq(0), rx.eof.eq(0)]

        with m.FSM():
            with m.State("HUNT"):
                with m.If(self.crs_dv):
                    hunt_next = Cat(hunt[2:], self.rxd)
                    m.d.sync += hunt.eq(hunt_next)
                    with m.If(hunt_next == 0xD5):
                        m.d.sync += [rx.sof.eq(1), phase.eq(0), count.eq(0),
                                     crc.eq(0xFFFFFFFF), hunt.eq(0)]
                        m.next = "DATA"
                with m.Else():
                    m.d.sync += hunt.eq(0)
            with m.State("DATA"):
                with m.If(self.crs_dv):
                    m.d.sync += [sh.eq(Cat(sh[2:], self.rxd)), phase.eq(phase + 1),
                                 crc.eq(crc32_dibit(crc, self.rxd))]
                    with m.If(phase == 3):
                        m.d.sync += [rx.stb.eq(1), rx.data.eq(Cat(sh[2:], self.rxd)),
                                     rx.index.eq(count[:11]),
                                     count.eq(Mux(count == 4095, count, count + 1))]
                with m.Else():
                    good = (crc == CRC_RESIDUE) & (phase == 0) & (count >= 64) & \
                           (count <= MAX_LEN)
                    m.d.sync += [rx.eof.eq(1), rx.fcs_ok.eq(good),
                                 rx.length.eq(Mux(count > MAX_LEN, MAX_LEN, count))]
                    with m.If(good):
                        m.d.sync += self.frames_ok.eq(self.frames_ok + 1)
                    with m.Else():
                        m.d.sync += self.frames_bad.eq(self.frames_bad + 1)
                    m.next = "HUNT"
        return m


class RMIITx(wiring.Component):
    """TX framer: a stream of :data:`TxByte` in (``last`` on the final byte), RMII out.

    A frame starts when ``i.valid`` is high and the wire has been idle (``tx_en`` and ``crs``
    low) for the last 48 clocks; ``tx_en`` rises the next clock.  Bytes are taken one every
    4 clocks (``i.ready``), the first one at the end of the SFD, so a producer must hold
    the next byte ready: a missing byte (``valid`` low when ``ready`` is high) aborts the
    frame without FCS and counts an ``underruns``.  ``frames`` counts complete frames.

    ``crs`` is the carrier of the node's RX side (hub/half-duplex deference): the inter-frame
    gap is kept after received frames too, so a responder may request its answer as soon
    as the request has ended.
    """

    def __init__(self):
        super().__init__({
            "i": In(stream.Signature(TxByte)),
            "crs": In(1),
            "tx_en": Out(1), "txd": Out(2),
            "busy": Out(1),
            "frames": Out(16), "underruns": Out(16),
        })

    def elaborate(self, platform):
        m = Module()
        idle = Signal(range(IFG_CLOCKS + 1), init=IFG_CLOCKS)
        cnt = Signal(5)
        sh = Signal(8)
        last = Signal()
        count = Signal(11)      # bytes loaded into sh so far (padding included)
        crc = Signal(32)
        fcs = Signal(32)
        active = self.tx_en | self.crs
        m.d.sync += idle.eq(Mux(active, 0, Mux(idle == IFG_CLOCKS, idle, idle + 1)))
        can_start = ~active & (idle >= IFG_CLOCKS - 1)
        dibit = sh[:2]
        crc_next = crc32_dibit(crc, dibit)

        with m.FSM() as fsm:
            with m.State("IDLE"):
                with m.If(self.i.valid & can_start):
                    m.d.sync += [self.tx_en.eq(1), self.txd.eq(1), cnt.eq(1)]
                    m.next = "PRE"
            with m.State("PRE"):
                m.d.sync += [self.txd.eq(Mux(cnt == 31, 3, 1)), cnt.eq(cnt + 1)]
                with m.If(cnt == 31):
                    # the last SFD di-bit goes out now: byte 0 must be in sh next clock
                    m.d.comb += self.i.ready.eq(1)
                    m.d.sync += [sh.eq(self.i.p.data), last.eq(self.i.p.last), count.eq(1),
                                 crc.eq(0xFFFFFFFF), cnt.eq(0)]
                    with m.If(~self.i.valid):
                        m.next = "ABORT"
                    with m.Else():
                        m.next = "DATA"
            with m.State("DATA"):
                m.d.sync += [self.txd.eq(dibit), sh.eq(sh >> 2), crc.eq(crc_next),
                             cnt.eq(cnt + 1)]
                with m.If(cnt[:2] == 3):
                    with m.If(last & (count >= 60)):
                        m.d.sync += [fcs.eq(~crc_next), cnt.eq(0)]
                        m.next = "FCS"
                    with m.Elif(last):
                        m.d.sync += [sh.eq(0), count.eq(count + 1)]     # pad to 60 bytes
                    with m.Else():
                        m.d.comb += self.i.ready.eq(1)
                        m.d.sync += [sh.eq(self.i.p.data), last.eq(self.i.p.last),
                                     count.eq(count + 1)]
                        with m.If(~self.i.valid | (count == 2047)):
                            m.next = "ABORT"
            with m.State("FCS"):
                m.d.sync += [self.txd.eq(fcs[:2]), fcs.eq(fcs >> 2), cnt.eq(cnt + 1)]
                with m.If(cnt == 15):
                    m.d.sync += self.frames.eq(self.frames + 1)
                    m.next = "END"
            with m.State("END"):
                m.d.sync += [self.tx_en.eq(0), self.txd.eq(0)]
                m.next = "IDLE"
            with m.State("ABORT"):
                # the frame is cut where the byte was missing; the peer sees a bad FCS
                m.d.sync += [self.tx_en.eq(0), self.txd.eq(0),
                             self.underruns.eq(self.underruns + 1)]
                m.next = "IDLE"
        m.d.comb += self.busy.eq(~fsm.ongoing("IDLE"))
        return m


class OnRMII(wiring.Component):
    """A frame core (members ``rx``: RX bytes in, ``tx``: TX byte stream out, ``tx_en`` in)
    on RMII pins: :class:`RMIIRx` -> core -> :class:`RMIITx`.  ``rmii`` is the MAC-side pin
    set; every other core member is forwarded under its own name (``self.core``), plus
    ``rx_frames_bad`` (the deframer's bad-FCS count)."""

    _PHY_SIDE = ("rx", "tx", "tx_en")

    def __init__(self, core, hidden=(), extra=None):
        """``hidden``: core members a subclass connects itself (not forwarded); ``extra``:
        members it adds for them."""
        self.core = core
        self.phy_rx, self.phy_tx = RMIIRx(), RMIITx()
        self._hidden = tuple(self._PHY_SIDE) + tuple(hidden)
        members = {"rmii": Out(RMIISignature())}
        for name, member in core.signature.members.items():
            if name not in self._hidden:
                members[name] = member
        members["rx_frames_bad"] = Out(16)
        members.update(extra or {})
        super().__init__(members)

    def elaborate(self, platform):
        m = Module()
        m.submodules.rx, m.submodules.tx = rx, tx = self.phy_rx, self.phy_tx
        m.submodules.core = core = self.core
        m.d.comb += [rx.crs_dv.eq(self.rmii.crs_dv), rx.rxd.eq(self.rmii.rxd),
                     self.rmii.tx_en.eq(tx.tx_en), self.rmii.txd.eq(tx.txd),
                     tx.crs.eq(self.rmii.crs_dv), core.tx_en.eq(tx.tx_en),
                     self.rx_frames_bad.eq(rx.frames_bad)]
        wiring.connect(m, rx.rx, core.rx)
        wiring.connect(m, core.tx, tx.i)
        for name, member in core.signature.members.items():
            if name in self._hidden:
                continue
            if member.flow == In:
                m.d.comb += getattr(core, name).eq(getattr(self, name))
            else:
                m.d.comb += getattr(self, name).eq(getattr(core, name))
        return m
