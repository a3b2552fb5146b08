"""POWERLINK assists for the SoC: gateware between LiteEth's RMII PHY and the RMII pads.

Both components sit in the RMII data path (one 50 MHz clock for PHY, MAC and cores)::

    pads.crs_dv/rxd ──┬─────────────────────> RxFilter ──> mac.crs_dv/rxd  (delayed 64 clocks)
                      └──> RMIIRx ──> core ──> RMIITx ──┐
    pads.tx_en/txd  <──── mux (ours while our tx_en) <──┴── mac.tx_en/txd (LiteEth's TX)

* RX: the assist gets the wire as it is.  LiteEth gets it through :class:`~.rxfilter.RxFilter`
  (CNAssist, MNIso; register ``rx_filter``): delayed by 64 clocks, without the frames the
  firmware would only throw away (the PRes the engine collects, the other CNs' PReqs), so
  they cannot fill LiteEth's RX slots while the firmware is held up.  MNAssist: unchanged.
* TX: while the assist's framer sends, the pads carry its frame, otherwise LiteEth's.  The
  framer defers to ``pads.crs_dv`` and to a LiteEth frame that reaches the pads, and keeps
  the 48-clock IFG after either, so it never cuts into a LiteEth frame.  LiteEth cannot be held back (RMII has no backpressure):
  a LiteEth frame that starts while the assist's frame is on the pads, or in the clock right
  after it (the frames would merge on the wire), is counted in ``tx_conflicts`` and suppressed
  until LiteEth's ``tx_en`` falls.  The assist's frame wins; LiteEth's is lost.
* Async gate (both assists of the isochronous engines): a LiteEth frame that would start
  outside the async phase (in the isochronous phase, or too close to the next SoC for its
  wire time) is suppressed the same way and counted in ``async_blocked``: a firmware held up
  by console output loses one async frame instead of breaking the next cycle's timing.

:class:`CNAssist`: the CN's PRes auto-response (:class:`~.cn_responder.CNResponder`) with the
feedback from MyoControl and the PReq setpoints to it.  :class:`MNAssist`: the MN's SoC on an
exact clock grid; the firmware MN sends PReq/SoA/async frames through LiteEth after each SoC.

Ports other than ``csr`` are plain signals (``feedback``/``setpoints`` are the PDO layouts of
:mod:`.pdo`, one port each after flattening), as :mod:`soc.amaranth_core` needs them.
"""
from amaranth.hdl import C, Const, Module, Signal, Cat, Mux
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from . import frames
from .assist_regs import cn_assist_regs, mn_assist_regs
from .cn_responder import CNResponder
from .pdo import Setpoints, Feedback, byte_mux
from .rmii import CLK_NS, RMIIRx, RMIITx, RMIISignature, RxBytesSignature
from .rxfilter import RxFilter

__all__ = ["CNAssist", "MNAssist", "NetTime", "SOC_LEN"]

SOC_LEN = 36        # SoC bytes before padding (frames.soc)


def _tx_mux(m, pads, mac, tx, conflicts, gate=None, rx_through=True):
    """Pads TX = our framer while its tx_en, else LiteEth; RX pass-through (unless
    ``rx_through`` is False: the caller drives ``mac.crs_dv``/``rxd``); deference.

    ``gate``: optional ``(open, count)``; a LiteEth frame that starts while ``open`` is low
    (outside the async phase) is suppressed like a conflict and counted in ``count``."""
    mac_prev, ours_prev, blocked = Signal(), Signal(), Signal()
    m.d.sync += [mac_prev.eq(mac.tx_en), ours_prev.eq(tx.tx_en)]
    mac_start = mac.tx_en & ~mac_prev
    hit = Signal()
    m.d.comb += hit.eq(mac_start & (tx.tx_en | ours_prev))
    shut = C(0, 1)
    if gate is not None:
        shut = Signal()
        m.d.comb += shut.eq(mac_start & ~gate[0] & ~hit)
        with m.If(shut):
            m.d.sync += gate[1].eq(gate[1] + 1)
    with m.If(hit):
        m.d.sync += conflicts.eq(conflicts + 1)
    with m.If(hit | shut):
        m.d.sync += blocked.eq(1)
    with m.Elif(~mac.tx_en):
        m.d.sync += blocked.eq(0)
    mac_pass = Signal()
    m.d.comb += [
        mac_pass.eq(mac.tx_en & ~blocked & ~hit & ~shut),
        pads.tx_en.eq(tx.tx_en | mac_pass),
        pads.txd.eq(Mux(tx.tx_en, tx.txd, Mux(mac_pass, mac.txd, 0))),
        tx.crs.eq(pads.crs_dv | mac_pass),     # a suppressed MAC frame holds nothing up
    ]
    if rx_through:
        m.d.comb += [mac.crs_dv.eq(pads.crs_dv), mac.rxd.eq(pads.rxd)]


def _phy_core(m, comp, core, conflicts, gate, rx_filter, own_mac):
    """RMII RX/TX around ``core`` (rx in, tx out, tx_en back) on ``comp``'s pads, with the
    TX mux toward LiteEth's ``mac`` (``gate`` as :func:`_tx_mux`) and LiteEth's RX through
    an :class:`~.rxfilter.RxFilter` controlled by the ``rx_filter`` register (fields
    ``pres``, ``unicast``; ``own_mac`` 48 bit) counting into ``comp.csr.rx_filtered``;
    returns the RX deframer (its counters, bytes)."""
    m.submodules.rx = rx = RMIIRx()
    m.submodules.tx = tx = RMIITx()
    m.submodules.filt = filt = RxFilter()
    m.submodules.core = core
    pads = comp.pads
    m.d.comb += [rx.crs_dv.eq(pads.crs_dv), rx.rxd.eq(pads.rxd),
                 core.tx_en.eq(tx.tx_en),
                 filt.crs_dv.eq(pads.crs_dv), filt.rxd.eq(pads.rxd),
                 filt.drop_pres.eq(rx_filter.pres), filt.drop_unicast.eq(rx_filter.unicast),
                 filt.own_mac.eq(own_mac),
                 comp.mac.crs_dv.eq(filt.mac_crs_dv), comp.mac.rxd.eq(filt.mac_rxd)]
    m.d.comb += [getattr(filt.rx, n).eq(getattr(rx.rx, n)) for n in RxBytesSignature().members]
    wiring.connect(m, rx.rx, core.rx)
    wiring.connect(m, core.tx, tx.i)
    _tx_mux(m, pads, comp.mac, tx, conflicts, gate, rx_through=False)
    _count32(m, filt.filtered, comp.csr.rx_filtered)
    return rx


def _count32(m, src16, dst32):
    """A 32-bit copy of a 16-bit wrapping event counter (+1 each clock the source changed;
    one clock behind the source)."""
    prev = Signal(16)
    m.d.sync += prev.eq(src16)
    with m.If(src16 != prev):
        m.d.sync += dst32.eq(dst32 + 1)


def _soc_periods(m, csr, run, start):
    """SoC period statistics in ``csr`` (period, period_min, period_max; clocks from one
    ``start`` to the next), reset when ``run`` rises; the first start after that only sets the
    reference.  Shared by the MN's SoC timer and its isochronous engine."""
    now, last_start = Signal(32), Signal(32)
    have, run_prev = Signal(), Signal()
    m.d.sync += [now.eq(now + 1), run_prev.eq(run)]
    period = Signal(32)
    m.d.comb += period.eq(now - last_start)
    run_rise = run & ~run_prev
    with m.If(run_rise):
        m.d.sync += [have.eq(0), csr.period_min.eq(2**32 - 1), csr.period_max.eq(0)]
    with m.If(start):
        m.d.sync += [last_start.eq(now), have.eq(1)]
        with m.If(have & ~run_rise):
            m.d.sync += csr.period.eq(period)
            with m.If(period < csr.period_min):
                m.d.sync += csr.period_min.eq(period)
            with m.If(period > csr.period_max):
                m.d.sync += csr.period_max.eq(period)


class CNAssist(wiring.Component):
    """CN PRes auto-response on the RMII pads beside LiteEth.

    Parameters: ``mac_prefix`` (5 bytes; the CN's MAC is prefix + ``node_id``).

    Members: ``pads: Out(RMIISignature())`` (to the PHY), ``mac: In(RMIISignature())``
    (LiteEth's PHY pins), ``feedback: In(Feedback)`` (from MyoControl, sampled at each good
    SoC), ``setpoints: Out(Setpoints)`` + ``setpoints_stb`` (one clock per PReq with RD and a
    full payload), ``setpoints_valid`` (high from the first ``setpoints_stb`` after
    ``ctrl.enable`` was set, in that clock already, until ``enable`` is cleared; the SoC
    selects PReq setpoints over the CPU's with it), ``csr: In(cn_assist_regs().signature())``.
    ``self.regmap`` is the RegisterMap, ``self.core`` the responder.
    """

    def __init__(self, mac_prefix=frames.MAC_PREFIX):
        try:
            self.core = CNResponder(mac_prefix)
        except ValueError:
            self._MustUse__silence = True
            raise
        self.regmap = cn_assist_regs()
        super().__init__({
            "pads": Out(RMIISignature()), "mac": In(RMIISignature()),
            "feedback": In(Feedback),
            "setpoints": Out(Setpoints), "setpoints_stb": Out(1), "setpoints_valid": Out(1),
            "csr": In(self.regmap.signature()),
        })

    def elaborate(self, platform):
        m = Module()
        csr = self.csr
        core = self.core
        own = Cat(Const(int.from_bytes(self.core.mac_prefix, "little"), 40), csr.ctrl.node_id)
        rx = _phy_core(m, self, core, csr.tx_conflicts, (core.async_open, csr.async_blocked),
                       csr.rx_filter, own)

        m.d.comb += [core.enable.eq(csr.ctrl.enable), core.node_id.eq(csr.ctrl.node_id),
                     csr.cycle_clk.eq(core.cycle_clk),
                     core.async_guard_ticks.eq(csr.async_guard),
                     csr.status.async_open.eq(core.async_open),
                     csr.soa_last.svid.eq(core.soa_svid),
                     csr.soa_last.target.eq(core.soa_target),
                     core.nmt_status.eq(csr.pres.nmt_status),
                     core.pres_flags.eq(csr.pres.flags), core.pres_prrs.eq(csr.pres.prrs),
                     core.pdo_version.eq(csr.pres.pdo_version),
                     core.feedback.eq(self.feedback),
                     self.setpoints.eq(core.setpoints),
                     self.setpoints_stb.eq(core.setpoints_stb)]

        valid = Signal()
        with m.If(~csr.ctrl.enable):
            m.d.sync += valid.eq(0)
        with m.Elif(core.setpoints_stb):
            m.d.sync += valid.eq(1)
        m.d.comb += [self.setpoints_valid.eq(csr.ctrl.enable & (valid | core.setpoints_stb)),
                     csr.status.setpoints_valid.eq(self.setpoints_valid)]

        for name in ("preq_ok", "preq_rejected", "pres_sent", "soc_seen"):
            _count32(m, getattr(core, name), getattr(csr, name))
        _count32(m, rx.frames_bad, csr.rx_frames_bad)
        m.d.comb += [csr.latency.last.eq(core.latency), csr.latency.max.eq(core.latency_max)]
        return m


class NetTime(wiring.Component):
    """POWERLINK time since ``clear`` was last high, without dividers.

    ``sec``/``ns``: NetTime (``ns`` += ``clk_ns`` per clock, wrapping at ``second_ns`` into
    ``sec``); ``us``: RelativeTime, microseconds (a ``1000 // clk_ns``-clock prescaler).  While
    ``clear`` is high all are 0; in the k-th clock after it fell they read ``k * clk_ns`` ns
    and ``k // (1000 // clk_ns)`` us.  ``second_ns`` is a parameter only so tests can see the
    wrap (default 10**9).
    """

    def __init__(self, clk_ns=CLK_NS, second_ns=10**9):
        if not isinstance(clk_ns, int) or clk_ns < 1 or 1000 % clk_ns:
            self._MustUse__silence = True   # a rejected instance is not an unused design
            raise ValueError(f"clk_ns must be a positive divisor of 1000, not {clk_ns!r}")
        if not isinstance(second_ns, int) or second_ns < clk_ns or second_ns % clk_ns or \
                second_ns > 2**32 - 1:
            self._MustUse__silence = True
            raise ValueError(f"second_ns must be a multiple of clk_ns below 2**32, "
                             f"not {second_ns!r}")
        self.clk_ns, self.second_ns = clk_ns, second_ns
        super().__init__({"clear": In(1), "sec": Out(32), "ns": Out(32), "us": Out(64)})

    def elaborate(self, platform):
        m = Module()
        pre_n = 1000 // self.clk_ns
        pre = Signal(range(max(2, pre_n)))
        with m.If(self.clear):
            m.d.sync += [self.sec.eq(0), self.ns.eq(0), self.us.eq(0), pre.eq(0)]
        with m.Else():
            with m.If(self.ns == self.second_ns - self.clk_ns):
                m.d.sync += [self.ns.eq(0), self.sec.eq(self.sec + 1)]
            with m.Else():
                m.d.sync += self.ns.eq(self.ns + self.clk_ns)
            with m.If(pre == pre_n - 1):
                m.d.sync += [pre.eq(0), self.us.eq(self.us + 1)]
            with m.Else():
                m.d.sync += pre.eq(pre + 1)
        return m


class MNAssist(wiring.Component):
    """MN hardware SoC timer on the RMII pads beside LiteEth.

    Parameters: ``mac_prefix`` (5 bytes; the MN's MAC is prefix + 240).

    Grid: the first clock ``ctrl.run`` reads 1 is slot 0, slot k is ``k * cycle_ticks`` clocks
    later (``cycle_ticks`` is taken at each slot for the next one).  At a slot the SoC is
    requested; on a free wire its first di-bit is on the pads the next clock.  If LiteEth, an
    incoming frame or the IFG after either holds the wire, the SoC goes out as soon as the
    wire allows and counts ``soc_deferred``; the grid is not shifted.  A slot that comes while
    the previous SoC still waits or is being sent counts ``soc_skipped`` (no extra SoC).

    The SoC is ``frames.soc(prefix + 240, sec, ns, us)`` padded to 60 bytes: NetTime and
    RelativeTime (:class:`NetTime`, cleared while ``run`` is 0 and no SoC is pending) as they
    are in the clock of the SoC's first di-bit: slot 0's SoC on a free wire says 20 ns, 0 us.

    Members: ``pads``, ``mac`` (as :class:`CNAssist`), ``timestamp: In(64)`` (the SoC's
    cycle counter, latched into ``soc_ts``), ``soc_stb: Out(1)`` (high in the clock of each
    SoC's first di-bit on the pads), ``csr: In(mn_assist_regs().signature())``.
    """

    def __init__(self, mac_prefix=frames.MAC_PREFIX):
        mac_prefix = bytes(mac_prefix)
        if len(mac_prefix) != 5:
            self._MustUse__silence = True
            raise ValueError(f"mac_prefix must be 5 bytes, not {mac_prefix!r}")
        self.mac_prefix = mac_prefix
        self.regmap = mn_assist_regs()
        super().__init__({
            "pads": Out(RMIISignature()), "mac": In(RMIISignature()),
            "timestamp": In(64), "soc_stb": Out(1),
            "csr": In(self.regmap.signature()),
        })

    def elaborate(self, platform):
        m = Module()
        csr = self.csr
        m.submodules.tx = tx = RMIITx()
        m.submodules.time = nt = NetTime()
        _tx_mux(m, self.pads, self.mac, tx, csr.tx_conflicts)
        run = csr.ctrl.run

        # --- grid: a down counter reloaded at each slot, so a new cycle_ticks applies from
        # the next slot on
        left = Signal(32)
        slot = Signal()
        m.d.comb += slot.eq(run & (left == 0))
        with m.If(~run):
            m.d.sync += left.eq(0)
        with m.Elif(slot):
            m.d.sync += left.eq(Mux(csr.cycle_ticks == 0, 0, csr.cycle_ticks - 1))
        with m.Else():
            m.d.sync += left.eq(left - 1)

        # --- the SoC request and its bytes
        active = Signal()           # requested, not all bytes handed to the framer yet
        req = Signal()
        m.d.comb += req.eq(slot & ~active)
        with m.If(slot & active):
            m.d.sync += csr.soc_skipped.eq(csr.soc_skipped + 1)
        m.d.comb += nt.clear.eq(~run & ~active)

        tx_prev = Signal()
        m.d.sync += tx_prev.eq(tx.tx_en)
        start = Signal()
        m.d.comb += [start.eq(tx.tx_en & ~tx_prev), self.soc_stb.eq(start)]
        check = Signal()            # the clock after a request: did the framer start?
        m.d.sync += check.eq(req)
        with m.If(check & ~start):
            m.d.sync += csr.soc_deferred.eq(csr.soc_deferred + 1)

        idx = Signal(range(SOC_LEN))
        body = Signal(32 + 32 + 64)
        mn_mac = self.mac_prefix + bytes([frames.NODE_MN])
        hdr = {i: b for i, b in enumerate(frames.MAC_SOC)}
        hdr.update({6 + i: b for i, b in enumerate(mn_mac)})
        hdr.update({12: frames.ETHERTYPE >> 8, 13: frames.ETHERTYPE & 0xFF, 14: frames.MT_SOC,
                    15: frames.NODE_BCAST, 16: frames.NODE_MN, 17: 0, 18: 0, 19: 0})
        byte = byte_mux(m, idx, hdr, body[:8])
        m.d.comb += [tx.i.valid.eq(active | req), tx.i.p.data.eq(byte),
                     tx.i.p.last.eq(idx == SOC_LEN - 1)]
        with m.If(req):
            m.d.sync += [active.eq(1), idx.eq(0)]
        with m.If(tx.i.valid & tx.i.ready):
            m.d.sync += idx.eq(idx + 1)
            with m.If(idx >= 20):
                m.d.sync += body.eq(body >> 8)
            with m.If(idx == SOC_LEN - 1):
                m.d.sync += [active.eq(0), idx.eq(0)]

        # --- at the first di-bit: time fields, timestamp, cycle statistics
        with m.If(start):
            m.d.sync += [body.eq(Cat(nt.sec, nt.ns, nt.us)), csr.soc_ts.eq(self.timestamp),
                         csr.cycles.eq(csr.cycles + 1)]
        _soc_periods(m, csr, run, start)
        return m
