"""The MN's isochronous phase in gateware as a SoC component (openMAC style).

:class:`MNIso` sits between LiteEth's RMII PHY and the RMII pads like the assists of
:mod:`.assist`::

    pads.crs_dv/rxd ──┬────────────────────────────────────> mac.crs_dv/rxd  (LiteEth sees all)
                      └──> RMIIRx ──> MNTimer ──> RMIITx ──┐
    pads.tx_en/txd  <──── mux (ours while our tx_en)  <────┴── mac.tx_en/txd (LiteEth's TX)

The gateware (:class:`~.mn_timer.MNTimer`) runs the whole isochronous phase on the clock
grid: SoC every ``cycle_ticks`` clocks, a PReq per enabled slot (payload from the
``setpoints`` words, RD per slot), PRes wait with timeout, loss threshold counting, SoA (its
service id/target from ``ctrl``).  The firmware keeps NMT, SDO and the async phase: it sends
its async frame through LiteEth after ``soa_count`` moved and reads feedback/status then.

TX mux, deference and ``tx_conflicts`` as in :mod:`.assist`: our framer defers to
``pads.crs_dv`` and to a LiteEth frame on the pads; a LiteEth frame starting during our frame is suppressed.  The
async gate (``async_guard``, ``async_blocked``) also suppresses a LiteEth frame that would
start in the isochronous phase or so close to the next slot that it would delay the SoC: a
late firmware (console output) loses its frame, not the cycle its timing.  A frame longer
than the guard can still hold the SoC back (counted in ``cycle_overrun``).
"""
from amaranth.hdl import Const, Module, Signal, Cat
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from . import frames
from .assist import _phy_core, _count32, _soc_periods
from .mn_iso_regs import mn_iso_regs, SP_WORDS, FB_WORDS
from .mn_timer import MNTimer
from .rmii import RMIISignature

__all__ = ["MNIso"]


class MNIso(wiring.Component):
    """MN isochronous engine on the RMII pads beside LiteEth.

    Parameters: ``n_slots`` (1..32 CN slots, default 8), ``mac_prefix`` (5 bytes; the MN's
    MAC is prefix + 240, CN i's prefix + ``slot<i>.node_id``).

    Members: ``pads: Out(RMIISignature())`` (to the PHY), ``mac: In(RMIISignature())``
    (LiteEth's PHY pins), ``timestamp: In(64)`` (latched into ``soc_ts`` at each SoC's first
    di-bit), ``csr: In(mn_iso_regs(n_slots).signature())``.  ``self.regmap`` is the
    RegisterMap, ``self.core`` the :class:`~.mn_timer.MNTimer`.

    Timing (clock R = the first clock ``ctrl.run`` reads 1): slot k is clock R + k *
    ``cycle_ticks``; on a free wire the SoC's first di-bit is on the pads at slot + 2, so
    SoC-to-SoC is exactly ``cycle_ticks``.  ``soa_count`` moves 2 clocks after the SoA's last
    di-bit.  The SoC's NetTime/RelativeTime are the engine's clocks since reset at the slot
    (ns = 20 * clocks, us = clocks // 50).
    """

    def __init__(self, n_slots=8, mac_prefix=frames.MAC_PREFIX):
        if not isinstance(n_slots, int) or not 1 <= n_slots <= 32:
            self._MustUse__silence = True
            raise ValueError(f"MNIso n_slots must be an integer in 1..32, not {n_slots!r}")
        try:
            self.core = MNTimer(n_slots, mac_prefix)
        except ValueError:
            self._MustUse__silence = True
            raise
        self.n = n_slots
        self.regmap = mn_iso_regs(n_slots)
        super().__init__({
            "pads": Out(RMIISignature()), "mac": In(RMIISignature()),
            "timestamp": In(64),
            "csr": In(self.regmap.signature()),
        })

    def elaborate(self, platform):
        m = Module()
        csr, n = self.csr, self.n
        core = self.core
        own = int.from_bytes(self.core.mac_prefix + bytes([frames.NODE_MN]), "little")
        rx = _phy_core(m, self, core, csr.tx_conflicts, (core.async_open, csr.async_blocked),
                       csr.rx_filter, Const(own, 48))

        # --- configuration
        m.d.comb += [core.run.eq(csr.ctrl.run), core.soa_svid.eq(csr.ctrl.soa_svid),
                     core.soa_target.eq(csr.ctrl.soa_target),
                     core.mn_nmt_status.eq(csr.ctrl.mn_nmt),
                     core.cycle_ticks.eq(csr.cycle_ticks),
                     core.pres_timeout_ticks.eq(csr.pres_timeout_ticks),
                     core.threshold.eq(csr.threshold),
                     core.async_guard_ticks.eq(csr.async_guard),
                     core.preq_flags.eq(frames.FL_RD), core.pdo_version.eq(0)]
        for i in range(n):
            slot = getattr(csr, f"slot{i}")
            m.d.comb += [core.cn_node_id[i].eq(slot.node_id), core.cn_enable[i].eq(slot.enable),
                         core.cn_rd[i].eq(slot.rd)]
        with m.Switch(core.sp_slot):        # only the polled slot's words are put together
            for i in range(n):
                with m.Case(i):
                    m.d.comb += core.sp_data.eq(Cat(getattr(csr, f"setpoints{i}_w{k}")
                                                    for k in range(SP_WORDS)))

        # --- PRes header bytes 17..19, staged per frame, taken with the good PRes
        r = rx.rx
        nmt, flags, rs = Signal(8), Signal(8), Signal(8)
        with m.If(r.stb):
            with m.Switch(r.index):
                with m.Case(17):
                    m.d.sync += nmt.eq(r.data)
                with m.Case(18):
                    m.d.sync += flags.eq(r.data)
                with m.Case(19):
                    m.d.sync += rs.eq(r.data)
        for i in range(n):
            pres = getattr(csr, f"pres{i}")
            with m.If(core.pres_stb[i]):
                m.d.sync += [pres.nmt.eq(nmt), pres.flags.eq(flags), pres.rs.eq(rs)]
            m.d.comb += [pres.thr.eq(core.thr[i]), pres.lost.eq(core.lost[i])]
            fb = core.feedback[i].as_value()
            for k in range(FB_WORDS):
                m.d.comb += getattr(csr, f"feedback{i}_w{k}").eq(fb[32 * k:32 * k + 32])
            _count32(m, core.pres_ok[i], getattr(csr, f"pres_ok{i}"))
            _count32(m, core.pres_miss[i], getattr(csr, f"pres_miss{i}"))
            lat = getattr(csr, f"lat{i}")
            m.d.comb += [lat.last.eq(core.lat_last[i]), lat.max.eq(core.lat_max[i])]
        m.d.comb += [csr.lost.eq(core.lost), csr.cycles.eq(core.cycles),
                     csr.soa_count.eq(core.soa_count),
                     csr.soa_last.svid.eq(core.soa_sent_svid),
                     csr.soa_last.target.eq(core.soa_sent_target)]
        _count32(m, core.cycle_overrun, csr.cycle_overrun)

        # --- SoC time stamp and period statistics (core.soc_stb: the clock after the SoC's
        # first di-bit, so the values of that clock are taken from one clock back)
        ts_prev = Signal(64)
        m.d.sync += ts_prev.eq(self.timestamp)
        with m.If(core.soc_stb):
            m.d.sync += csr.soc_ts.eq(ts_prev)
        _soc_periods(m, csr, csr.ctrl.run, core.soc_stb)
        return m
