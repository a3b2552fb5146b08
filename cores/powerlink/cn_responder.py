"""CN auto-response (openMAC style): answers its PReq with a prepared PRes, no CPU in the loop.

Watches the RX deframer's bytes.  A PReq (EtherType 0x88AB, MessageType 0x03, destination
node = ``node_id``) with a good FCS is answered with the PRes as soon as the wire allows: the
TX framer keeps the 48-clock inter-frame gap after the PReq's last di-bit, so the turnaround
at the CN's pins is exactly one IFG (960 ns).  PReq setpoints are presented on ``setpoints``
with a one-clock ``setpoints_stb`` only when the PReq's RD flag is set and both its size field
and its length cover the 60-byte payload; anything else addressed to us is counted in
``preq_rejected`` (bad FCS, truncated, RD clear; the last two are still answered, as the
firmware CN does in PreOp2).

The PRes payload is double-buffered: the *fill* side is loaded from the ``feedback`` ports at
the end of each good SoC (one clock: a coherent sample of all 12 motors), the *send* side is
loaded from it in one clock when a PRes starts and shifted out from there, so a PRes never
mixes two samples and a SoC arriving during a PRes changes nothing already on the wire.
"""
from amaranth.hdl import Module, Signal, Cat, Mux
from amaranth.lib import stream, wiring
from amaranth.lib.wiring import In, Out

from . import frames
from .pdo import Setpoints, Feedback, byte_mux, rx_header
from .rmii import CLK_NS, OnRMII, RxBytesSignature, TxByte

__all__ = ["CNResponder", "CNNode", "CN_ASYNC_GUARD"]

_PRES_LEN = frames.HDR + frames.PRES_PAYLOAD        # 168 bytes, no padding needed
_PREQ_MIN = frames.HDR + frames.PREQ_PAYLOAD + 4     # 88 bytes on the wire incl. FCS
# Async guard of a CN (frames.CN_ASYNC_GUARD_NS): its largest async frame (AsyncMTU 300 + 14
# header bytes, what it reports in IdentResponse) with its IFG, plus 2 us for twice the way
# to the MN and back (hub, PHYs, cable): a reply started at the last open clock is off the
# MN's wire before the next SoC.
CN_ASYNC_GUARD = frames.CN_ASYNC_GUARD_NS // CLK_NS


class CNResponder(wiring.Component):
    """PRes auto-responder of one CN (core; the RMII PHY is :mod:`.rmii`).

    Parameters: ``mac_prefix`` (5 bytes; the CN's MAC is prefix + ``node_id``, as pl_cn.c).

    Ports set by firmware (CSRs in the SoC): ``node_id`` (1..239), ``enable`` (auto-response
    on; firmware sets it from PreOp2 on), ``nmt_status`` (PRes byte 17), ``pres_flags``
    (byte 18: RD/EN/MS), ``pres_prrs`` (byte 19), ``pdo_version`` (byte 20),
    ``async_guard_ticks`` (default :data:`CN_ASYNC_GUARD`).

    Async gate: ``async_open`` says whether a frame of the firmware (LiteEth) may start now.
    The gate measures the cycle itself, whatever the firmware's state (a rebooting CN in
    PreOp1 answers an IdentRequest while the others are in the cycle): ``cycle_clk`` is the
    smaller of the last two SoC-to-SoC periods (first di-bit to first di-bit; the smaller,
    so one missed SoC does not double it), 0 before three good SoCs.  While the last good SoC
    is less than 8.5 x ``cycle_clk`` ago, the gate is open only after this cycle's SoA (a good
    SoA since that SoC) and while the clocks since the SoC's first di-bit plus
    ``async_guard_ticks`` stay below ``cycle_clk``: a reply to a SoA that the firmware got
    to late is held off the next isochronous phase.  Otherwise (no cycle) it is open.
    ``soa_svid``/``soa_target``: RequestedServiceID/Target of the last good SoA, from the
    clock the gate sees it on: a firmware that reads a SoA from LiteEth a cycle late can tell
    that it is no longer the current one (its invitation may be another node's slot now).

    Data: ``feedback`` in (12 x position/velocity/displacement/current/status, from
    MyoControl's registers), ``setpoints`` out + ``setpoints_stb``; ``sample_stb`` pulses when
    ``feedback`` was sampled into the fill buffer.

    Counters (16 bit, wrapping): ``preq_ok``, ``preq_rejected``, ``pres_sent``,
    ``soc_seen``.  ``latency``/``latency_max``: PReq end -> PRes start at this node's pins,
    in clocks (idle clocks between the PReq's last and the PRes' first di-bit).

    PHY side: ``rx`` (from :class:`~.rmii.RMIIRx`), ``tx`` (to :class:`~.rmii.RMIITx`),
    ``tx_en`` (the framer's ``tx_en``, for the latency counter).
    """

    def __init__(self, mac_prefix=frames.MAC_PREFIX):
        mac_prefix = bytes(mac_prefix)
        if len(mac_prefix) != 5:
            self._MustUse__silence = True   # a rejected instance is not an unused design
            raise ValueError(f"mac_prefix must be 5 bytes, not {mac_prefix!r}")
        self.mac_prefix = mac_prefix
        super().__init__({
            "rx": In(RxBytesSignature()),
            "tx": Out(stream.Signature(TxByte)),
            "tx_en": In(1),
            "node_id": In(8, init=1), "enable": In(1),
            "nmt_status": In(8, init=frames.ST_OPERATIONAL), "pres_flags": In(8),
            "pres_prrs": In(8), "pdo_version": In(8),
            "async_guard_ticks": In(16, init=CN_ASYNC_GUARD),
            "async_open": Out(1), "cycle_clk": Out(32),
            "soa_svid": Out(8), "soa_target": Out(8),
            "feedback": In(Feedback),
            "setpoints": Out(Setpoints), "setpoints_stb": Out(1), "sample_stb": Out(1),
            "preq_ok": Out(16), "preq_rejected": Out(16), "pres_sent": Out(16),
            "soc_seen": Out(16),
            "latency": Out(16), "latency_max": Out(16),
        })

    def elaborate(self, platform):
        m = Module()
        rx = self.rx

        # --- receive: header fields by byte index, payload into a shift register ---
        eth_ok, hdr_rx, stage = rx_header(m, rx, {"mtyp": (14, 1), "dst": (15, 1),
                                                  "flags": (18, 1), "svid": (20, 1),
                                                  "target": (21, 1), "size": (22, 2)},
                                          frames.PREQ_PAYLOAD)
        mtyp, dst, flags, size = (hdr_rx[k] for k in ("mtyp", "dst", "flags", "size"))

        fill = Signal(Feedback)
        send = Signal(Feedback.size)
        sending = Signal()
        pending = Signal()
        m.d.sync += [self.setpoints_stb.eq(0), self.sample_stb.eq(0)]
        # disabled: the firmware handles PReqs itself, the responder neither answers nor
        # presents setpoints
        preq_us = eth_ok & (mtyp == frames.MT_PREQ) & (dst == self.node_id) & self.enable
        with m.If(rx.eof & preq_us):
            with m.If(rx.fcs_ok):
                with m.If(~sending):
                    m.d.sync += pending.eq(1)
                full = (flags & frames.FL_RD).bool() & (size >= frames.PREQ_PAYLOAD) & \
                    (rx.length >= _PREQ_MIN)
                with m.If(full):
                    m.d.sync += [self.setpoints.eq(stage), self.setpoints_stb.eq(1),
                                 self.preq_ok.eq(self.preq_ok + 1)]
                with m.Else():
                    m.d.sync += self.preq_rejected.eq(self.preq_rejected + 1)
            with m.Else():
                m.d.sync += self.preq_rejected.eq(self.preq_rejected + 1)
        with m.If(rx.eof & rx.fcs_ok & eth_ok & (mtyp == frames.MT_SOC)):
            m.d.sync += [fill.eq(self.feedback), self.sample_stb.eq(1),
                         self.soc_seen.eq(self.soc_seen + 1)]

        # --- async gate: clocks since the last good SoC's first di-bit, SoA seen since it,
        # the cycle measured from the SoCs (periods p0, p1: the last two)
        sat = 2**32 - 1
        age = Signal(32)            # clocks since the current/last frame's first di-bit
        since_soc = Signal(32, init=sat)
        p0, p1 = Signal(32), Signal(32)
        soa_seen = Signal()
        carrier_prev = Signal()
        m.d.sync += carrier_prev.eq(rx.carrier)
        with m.If(rx.carrier & ~carrier_prev):
            m.d.sync += age.eq(1)
        with m.Elif(age != sat):
            m.d.sync += age.eq(age + 1)
        good_soc = rx.eof & rx.fcs_ok & eth_ok & (mtyp == frames.MT_SOC)
        with m.If(good_soc):
            m.d.sync += [since_soc.eq(age + 1), soa_seen.eq(0), p0.eq(p1),
                         p1.eq(Mux(since_soc == sat, 0, since_soc - age))]
        with m.Elif(since_soc != sat):
            m.d.sync += since_soc.eq(since_soc + 1)
        with m.If(rx.eof & rx.fcs_ok & eth_ok & (mtyp == frames.MT_SOA)):
            m.d.sync += [soa_seen.eq(1), self.soa_svid.eq(hdr_rx["svid"]),
                         self.soa_target.eq(hdr_rx["target"])]
        cyc = self.cycle_clk
        m.d.comb += cyc.eq(Mux((p0 == 0) | (p1 == 0), 0, Mux(p0 < p1, p0, p1)))
        # out of the cycle 8.5 cycles after the last good SoC (the firmware's loss-of-SoC
        # default is 8; the half keeps the edge away from a SoC's arrival)
        in_cycle = (cyc != 0) & (since_soc < 8 * cyc + (cyc >> 1))
        m.d.comb += self.async_open.eq(~in_cycle | (soa_seen & (since_soc + self.async_guard_ticks
                                                                < cyc)))

        # --- latency: idle clocks at our pins from the PReq's end to the PRes' first di-bit.
        # eof comes 2 clocks after the last di-bit (crs_dv low is seen, then registered).
        measuring = Signal()
        lat = Signal(16)
        with m.If(rx.eof & preq_us & rx.fcs_ok & ~sending):
            m.d.sync += [measuring.eq(1), lat.eq(2)]
        with m.Elif(measuring):
            with m.If(self.tx_en):
                m.d.sync += [measuring.eq(0), self.latency.eq(lat),
                             self.latency_max.eq(Mux(lat > self.latency_max, lat,
                                                     self.latency_max))]
            with m.Else():
                m.d.sync += lat.eq(lat + 1)

        # --- transmit: header by index, payload shifted out of the send buffer ---
        idx = Signal(range(_PRES_LEN))
        hdr = {i: b for i, b in enumerate(frames.MAC_PRES)}
        hdr.update({6 + i: b for i, b in enumerate(self.mac_prefix)})
        node = Signal(8)
        nmt = Signal(8)
        pflags = Signal(8)
        prrs = Signal(8)
        pdov = Signal(8)
        hdr.update({11: node, 12: frames.ETHERTYPE >> 8, 13: frames.ETHERTYPE & 0xFF,
                    14: frames.MT_PRES, 15: frames.NODE_BCAST, 16: node, 17: nmt,
                    18: pflags, 19: prrs, 20: pdov, 21: 0,
                    22: frames.PRES_PAYLOAD & 0xFF, 23: frames.PRES_PAYLOAD >> 8})
        byte = byte_mux(m, idx, hdr, send[:8])
        m.d.comb += [self.tx.valid.eq(sending), self.tx.p.data.eq(byte),
                     self.tx.p.last.eq(idx == _PRES_LEN - 1)]
        with m.If(pending & ~sending):
            # the swap: one clock, and the header fields of this PRes are frozen with it
            m.d.sync += [sending.eq(1), pending.eq(0), idx.eq(0), send.eq(fill),
                         node.eq(self.node_id), nmt.eq(self.nmt_status),
                         pflags.eq(self.pres_flags), prrs.eq(self.pres_prrs),
                         pdov.eq(self.pdo_version)]
        with m.If(sending & self.tx.ready):
            m.d.sync += idx.eq(idx + 1)
            with m.If(idx >= frames.HDR):
                m.d.sync += send.eq(send >> 8)
            with m.If(idx == _PRES_LEN - 1):
                m.d.sync += [sending.eq(0), self.pres_sent.eq(self.pres_sent + 1)]
        return m


class CNNode(OnRMII):
    """A CN's POWERLINK gateware on RMII pins: :class:`~.rmii.RMIIRx` -> :class:`CNResponder`
    -> :class:`~.rmii.RMIITx`.  ``rmii`` is the MAC-side pin set; all responder ports are
    forwarded under the same names (``self.core`` is the responder)."""

    def __init__(self, mac_prefix=frames.MAC_PREFIX):
        super().__init__(CNResponder(mac_prefix))
