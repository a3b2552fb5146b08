"""MN hardware cycle timer: SoC on an exact clock grid, PReq/PRes per CN, SoA, loss detection.

Sequence of one cycle (all in gateware; firmware only configures and reads the ports)::

    t=0        SoC            PReq(cn0) .. PRes(cn0)  PReq(cn1) .. PRes(cn1) ...  SoA
    |<- cycle_ticks ->|       each PRes awaited up to pres_timeout_ticks after the PReq

``t`` counts clocks modulo ``cycle_ticks``; the SoC is requested at ``t == 0`` and its first
di-bit goes out 2 clocks later, every cycle, so its period is exactly ``cycle_ticks`` unless
the previous cycle did not fit.  A cycle that did not fit (the sequence not back in IDLE at
``t == 0``, or the wire not free for the SoC in time) is counted in ``cycle_overrun`` and
flagged in ``late``; the CNs not yet polled are skipped and the SoC goes out as soon as the
frame on the wire allows.

The SoA's header bytes (``mn_nmt_status``, ``soa_svid``, ``soa_target``) are sampled in
the clock the sequence moves to the SoA (before its first di-bit); ``soa_stb`` pulses and
``soa_count`` moves 2 clocks after the SoA's last di-bit (1 clock after ``tx_en`` fell), the
earliest the async phase may start.

Per CN (DS 301 style): ``thr`` +8 on each missing or bad PRes, -1 on each good one; ``lost``
set when ``thr`` reaches ``threshold`` (15: two consecutive misses), cleared (``thr`` = 0) by
the next good PRes; ``loss_events`` counts the transitions to lost.  ``lat_last``/``lat_max``:
idle clocks at the MN's pins between the PReq's last and the PRes' first di-bit.
"""
from amaranth.hdl import Module, Signal, Cat, Mux, unsigned
from amaranth.lib import data, stream, wiring
from amaranth.lib.wiring import In, Out

from . import frames
from .pdo import Setpoints, Feedback, byte_mux, rx_header
from .rmii import CLK_NS, OnRMII, RxBytesSignature, TxByte

__all__ = ["MNTimer", "MNNode", "MN_ASYNC_GUARD"]

_SOC_LEN, _PREQ_LEN, _SOA_LEN = 36, frames.HDR + frames.PREQ_PAYLOAD, 23
_PRES_MIN = frames.HDR + frames.PRES_PAYLOAD + 4
# Async guard of the MN's own frames (NMT commands, expedited SDO: minimum-size frames): the
# wire time of one such frame with its IFG, so one started at the last open clock ends in
# time for the SoC on its slot.
MN_ASYNC_GUARD = frames.wire_time_ns(frames.MIN_FRAME) // CLK_NS


class MNTimer(wiring.Component):
    """MN cycle timer for up to ``n_cns`` CNs (1..32).

    Parameters: ``n_cns``; ``mac_prefix`` (5 bytes, CN MAC = prefix + node id, MN MAC =
    prefix + 240).

    Configuration ports (CSRs in the SoC): ``cycle_ticks`` (clocks per cycle, 20 ns each;
    20000 = 400 us), ``pres_timeout_ticks`` (default 1250 = 25 us, counted from the PReq's
    end), ``threshold`` (default 15), ``cn_node_id[i]``, ``cn_enable`` (bit i: poll CN slot
    i), ``preq_flags`` (default RD), ``cn_rd`` (bit i: RD flag for slot i, ANDed with
    ``preq_flags``' RD; default all set), ``pdo_version``, ``mn_nmt_status`` (SoA byte 17),
    ``soa_svid``/``soa_target`` (SoA RequestedServiceID/Target, default 0 = none),
    ``run`` (cycles on), ``async_guard_ticks`` (default :data:`MN_ASYNC_GUARD`).

    Async gate: ``async_open`` is high while a LiteEth frame may start: always while ``run``
    is low; while it is high only between the SoA (the sequence back in IDLE) and the last
    ``async_guard_ticks`` clocks before the next slot, so a frame of at most that many
    clocks of wire time plus IFG never holds the SoC back.

    Data: ``sp_slot`` out / ``sp_data`` in: the PReq payload of slot ``sp_slot``, sampled when
    its PReq starts (a fetch port, not all slots' setpoints as one port: an 8-slot array is a
    3840-bit value, which the SoC would build from its CSR words on every clock - 10 % of the
    6-SoC plnet model's time in Verilator; :class:`MNNode` offers the array for tests),
    ``feedback[i]`` out (payload of slot i's last good PRes), ``pres_stb`` (bit i pulses on
    a good PRes of slot i).

    Status: ``cycles``, ``soa_count`` (SoAs sent), ``soa_stb`` (pulse 2 clocks after each
    SoA's last di-bit), ``soa_sent_svid``/``soa_sent_target`` (what the last SoA carried,
    from the clock it was started), ``cycle_overrun`` (16 bit), ``late`` (last SoC off its slot),
    ``soc_start`` (clock count of the last SoC's first di-bit, 32 bit), ``soc_period``,
    ``soc_period_min``, ``soc_period_max`` (clocks; jitter = max - min), ``soc_stb`` (pulse
    at each SoC start); per slot ``lat_last``, ``lat_max``, ``thr``, ``lost``, ``pres_ok``,
    ``pres_miss``, ``loss_events``.
    """

    def __init__(self, n_cns, mac_prefix=frames.MAC_PREFIX):
        mac_prefix = bytes(mac_prefix)
        if not isinstance(n_cns, int) or not 1 <= n_cns <= 32:
            self._MustUse__silence = True
            raise ValueError(f"MNTimer n_cns must be an integer in 1..32, not {n_cns!r}")
        if len(mac_prefix) != 5:
            self._MustUse__silence = True
            raise ValueError(f"mac_prefix must be 5 bytes, not {mac_prefix!r}")
        self.n, self.mac_prefix = n_cns, mac_prefix
        u16n = data.ArrayLayout(unsigned(16), n_cns)
        super().__init__({
            "rx": In(RxBytesSignature()),
            "tx": Out(stream.Signature(TxByte)),
            "tx_en": In(1),
            "run": In(1, init=1),
            "async_guard_ticks": In(16, init=MN_ASYNC_GUARD), "async_open": Out(1),
            "cycle_ticks": In(32, init=20000), "pres_timeout_ticks": In(16, init=1250),
            "threshold": In(8, init=15),
            "cn_node_id": In(data.ArrayLayout(unsigned(8), n_cns),
                             init=list(range(1, n_cns + 1))),
            "cn_enable": In(n_cns, init=(1 << n_cns) - 1),
            "cn_rd": In(n_cns, init=(1 << n_cns) - 1),
            "preq_flags": In(8, init=frames.FL_RD), "pdo_version": In(8),
            "mn_nmt_status": In(8, init=frames.ST_OPERATIONAL),
            "soa_svid": In(8, init=frames.SV_NONE), "soa_target": In(8),
            "sp_slot": Out(range(n_cns)), "sp_data": In(Setpoints),
            "feedback": Out(data.ArrayLayout(Feedback, n_cns)),
            "pres_stb": Out(n_cns),
            "cycles": Out(32), "cycle_overrun": Out(16), "late": Out(1),
            "soa_stb": Out(1), "soa_count": Out(32),
            "soa_sent_svid": Out(8), "soa_sent_target": Out(8),
            "soc_stb": Out(1), "soc_start": Out(32), "soc_period": Out(32),
            "soc_period_min": Out(32, init=2**32 - 1), "soc_period_max": Out(32),
            "lat_last": Out(u16n), "lat_max": Out(u16n),
            "thr": Out(data.ArrayLayout(unsigned(8), n_cns)), "lost": Out(n_cns),
            "pres_ok": Out(u16n), "pres_miss": Out(u16n), "loss_events": Out(u16n),
        })

    def elaborate(self, platform):
        m = Module()
        n = self.n
        mn_mac = self.mac_prefix + bytes([frames.NODE_MN])

        # --- time: cycle grid, free-running clock count, NetTime and RelativeTime ---
        t = Signal(32)
        now = Signal(32)
        sec, ns = Signal(32), Signal(32)
        sub_us, rel_us = Signal(range(1000 // CLK_NS)), Signal(64)
        m.d.sync += now.eq(now + 1)
        with m.If(ns >= 10**9 - CLK_NS):
            m.d.sync += [ns.eq(0), sec.eq(sec + 1)]
        with m.Else():
            m.d.sync += ns.eq(ns + CLK_NS)
        with m.If(sub_us == 1000 // CLK_NS - 1):
            m.d.sync += [sub_us.eq(0), rel_us.eq(rel_us + 1)]
        with m.Else():
            m.d.sync += sub_us.eq(sub_us + 1)
        grid = Signal()
        with m.If(~self.run):
            m.d.sync += t.eq(0)
        with m.Elif(t + 1 >= self.cycle_ticks):
            m.d.sync += t.eq(0)
        with m.Else():
            m.d.sync += t.eq(t + 1)
        m.d.comb += grid.eq(self.run & (t == 0))

        # --- receive: PRes header fields and payload ---
        rx = self.rx
        eth_ok, hdr_rx, stage = rx_header(m, rx, {"mtyp": (14, 1), "src": (16, 1)},
                                          frames.PRES_PAYLOAD)
        mtyp, src = hdr_rx["mtyp"], hdr_rx["src"]

        # --- transmit: three frame kinds, header by index, body shifted out ---
        k = Signal(range(n + 1))        # CN slot being polled
        node = Signal(8)
        pflags = Signal(8)          # PReq byte 18 of the slot being polled
        soa_nmt, soa_svid, soa_target = Signal(8), Signal(8), Signal(8)    # this SoA's
        m.d.comb += [self.soa_sent_svid.eq(soa_svid), self.soa_sent_target.eq(soa_target)]
        idx = Signal(7)
        body = Signal(Setpoints.size)
        m.d.comb += self.sp_slot.eq(k)
        hdr = lambda dst_mac: {i: b for i, b in enumerate(dst_mac)} | \
            {6 + i: b for i, b in enumerate(mn_mac)} | \
            {12: frames.ETHERTYPE >> 8, 13: frames.ETHERTYPE & 0xFF, 16: frames.NODE_MN}
        soc_b = byte_mux(m, idx, hdr(frames.MAC_SOC) | {14: frames.MT_SOC,
                                                        15: frames.NODE_BCAST}, body[:8])
        preq_tab = hdr(self.mac_prefix) | {5: node, 14: frames.MT_PREQ, 15: node,
                                           18: pflags, 20: self.pdo_version,
                                           22: frames.PREQ_PAYLOAD & 0xFF,
                                           23: frames.PREQ_PAYLOAD >> 8}
        for i in (17, 19, 21):
            preq_tab[i] = 0
        preq_b = byte_mux(m, idx, preq_tab, body[:8])
        soa_b = byte_mux(m, idx, hdr(frames.MAC_SOA) | {
            14: frames.MT_SOA, 15: frames.NODE_BCAST, 17: soa_nmt,
            20: soa_svid, 21: soa_target, 22: frames.EPL_VERSION}, 0)

        cnt = Signal(16)            # latency / timeout counter
        late_pending = Signal()
        soc_wait = Signal(24)
        soc_started = Signal()
        have_period = Signal()
        take = self.tx.valid & self.tx.ready
        m.d.sync += [self.soc_stb.eq(0), self.pres_stb.eq(0), self.soa_stb.eq(0)]
        this_late = Signal()
        tx_en_prev = Signal()
        m.d.sync += tx_en_prev.eq(self.tx_en)
        soa_tail = Signal()         # SoA bytes all taken, its padding/FCS still going out
        with m.If(soa_tail & tx_en_prev & ~self.tx_en):
            m.d.sync += [soa_tail.eq(0), self.soa_stb.eq(1),
                         self.soa_count.eq(self.soa_count + 1)]

        def miss_or_good(good):
            for i in range(n):
                with m.If(k == i):
                    thr, lost = self.thr[i], self.lost[i]
                    if good:
                        m.d.sync += [self.feedback[i].eq(stage), self.pres_stb[i].eq(1),
                                     self.pres_ok[i].eq(self.pres_ok[i] + 1)]
                        with m.If(lost):
                            m.d.sync += [lost.eq(0), thr.eq(0)]
                        with m.Elif(thr != 0):
                            m.d.sync += thr.eq(thr - 1)
                    else:
                        nxt = Mux(thr > 255 - 8, 255, thr + 8)
                        m.d.sync += [thr.eq(nxt), self.pres_miss[i].eq(self.pres_miss[i] + 1)]
                        with m.If((nxt >= self.threshold) & ~lost):
                            m.d.sync += [lost.eq(1),
                                         self.loss_events[i].eq(self.loss_events[i] + 1)]

        with m.FSM() as fsm:
            with m.State("IDLE"):
                with m.If(grid | late_pending):
                    m.d.sync += [idx.eq(0), body.eq(Cat(sec, ns, rel_us)), soc_wait.eq(0),
                                 soc_started.eq(0), late_pending.eq(0),
                                 this_late.eq(late_pending)]
                    m.next = "SOC"
            with m.State("SOC"):
                m.d.comb += self.tx.p.data.eq(soc_b)
                m.d.comb += [self.tx.valid.eq(1), self.tx.p.last.eq(idx == _SOC_LEN - 1)]
                m.d.sync += soc_wait.eq(soc_wait + 1)
                with m.If(self.tx_en & ~tx_en_prev & ~soc_started):
                    # first di-bit of the SoC (a rising edge: the SoA of an overrun cycle
                    # may still be on the wire when we get here): the cycle's time stamp
                    late = this_late | (soc_wait != 1)
                    period = now - self.soc_start
                    m.d.sync += [soc_started.eq(1), self.soc_start.eq(now), self.soc_stb.eq(1),
                                 self.cycles.eq(self.cycles + 1), self.late.eq(late),
                                 have_period.eq(1)]
                    with m.If(late):
                        m.d.sync += self.cycle_overrun.eq(self.cycle_overrun + 1)
                    with m.If(have_period):
                        m.d.sync += self.soc_period.eq(period)
                        with m.If(period < self.soc_period_min):
                            m.d.sync += self.soc_period_min.eq(period)
                        with m.If(period > self.soc_period_max):
                            m.d.sync += self.soc_period_max.eq(period)
                with m.If(take):
                    m.d.sync += idx.eq(idx + 1)
                    with m.If(idx >= 20):
                        m.d.sync += body.eq(body >> 8)
                    with m.If(idx == _SOC_LEN - 1):
                        m.d.sync += k.eq(0)
                        m.next = "NEXT"
            with m.State("NEXT"):
                m.d.sync += idx.eq(0)       # PREQ and SOA start at byte 0
                with m.If(late_pending):
                    m.next = "IDLE"     # out of time: skip the remaining CNs and the SoA
                with m.Elif(k == n):
                    m.d.sync += [soa_nmt.eq(self.mn_nmt_status), soa_svid.eq(self.soa_svid),
                                 soa_target.eq(self.soa_target)]
                    m.next = "SOA"
                with m.Elif(self.cn_enable.bit_select(k, 1)):
                    m.d.sync += body.eq(self.sp_data)     # slot k's: sp_slot is k
                    for i in range(n):
                        with m.If(k == i):
                            rd = self.cn_rd[i]
                            m.d.sync += [node.eq(self.cn_node_id[i]),
                                         pflags.eq(Mux(rd, self.preq_flags,
                                                       self.preq_flags & (0xFF ^ frames.FL_RD)))]
                    m.d.sync += idx.eq(0)
                    m.next = "PREQ"
                with m.Else():
                    m.d.sync += k.eq(k + 1)
            with m.State("PREQ"):
                m.d.comb += [self.tx.valid.eq(1), self.tx.p.data.eq(preq_b),
                             self.tx.p.last.eq(idx == _PREQ_LEN - 1)]
                with m.If(take):
                    m.d.sync += idx.eq(idx + 1)
                    with m.If(idx >= frames.HDR):
                        m.d.sync += body.eq(body >> 8)
                    with m.If(idx == _PREQ_LEN - 1):
                        m.next = "PREQ_END"
            with m.State("PREQ_END"):
                with m.If(~self.tx_en):
                    m.d.sync += cnt.eq(1)       # this clock is the first idle one
                    m.next = "WAIT_PRES"
            with m.State("WAIT_PRES"):
                m.d.sync += cnt.eq(cnt + 1)
                with m.If(rx.carrier):
                    for i in range(n):
                        with m.If(k == i):
                            m.d.sync += [self.lat_last[i].eq(cnt),
                                         self.lat_max[i].eq(Mux(cnt > self.lat_max[i], cnt,
                                                                self.lat_max[i]))]
                    m.next = "RECV"
                with m.Elif(cnt >= self.pres_timeout_ticks):
                    miss_or_good(False)
                    m.d.sync += k.eq(k + 1)
                    m.next = "NEXT"
            with m.State("RECV"):
                with m.If(rx.eof):
                    good = rx.fcs_ok & eth_ok & (mtyp == frames.MT_PRES) & (src == node) & \
                        (rx.length >= _PRES_MIN)
                    with m.If(good):
                        miss_or_good(True)
                    with m.Else():
                        miss_or_good(False)
                    m.d.sync += k.eq(k + 1)
                    m.next = "NEXT"
            with m.State("SOA"):
                m.d.comb += [self.tx.valid.eq(1), self.tx.p.data.eq(soa_b),
                             self.tx.p.last.eq(idx == _SOA_LEN - 1)]
                with m.If(take):
                    m.d.sync += idx.eq(idx + 1)
                    with m.If(idx == _SOA_LEN - 1):
                        m.d.sync += soa_tail.eq(1)
                        m.next = "IDLE"
        with m.If(grid & ~fsm.ongoing("IDLE")):
            m.d.sync += late_pending.eq(1)
        # a frame started at t ends (with its IFG) at t + wire; the SoC of the next slot
        # leaves at cycle_ticks + 2: open while t + guard < cycle_ticks
        m.d.comb += self.async_open.eq(~self.run | (fsm.ongoing("IDLE") & ~late_pending & ~grid &
                                                    (t + self.async_guard_ticks <
                                                     self.cycle_ticks)))
        return m


class MNNode(OnRMII):
    """The MN's gateware on RMII pins: :class:`~.rmii.RMIIRx` -> :class:`MNTimer` ->
    :class:`~.rmii.RMIITx`; timer ports forwarded under the same names, the setpoints fetch
    port as one array ``setpoints[i]`` (slot i's PReq payload)."""

    def __init__(self, n_cns, mac_prefix=frames.MAC_PREFIX):
        super().__init__(MNTimer(n_cns, mac_prefix), hidden=("sp_slot", "sp_data"),
                         extra={"setpoints": In(data.ArrayLayout(Setpoints, n_cns))})

    def elaborate(self, platform):
        m = super().elaborate(platform)
        m.d.comb += self.core.sp_data.eq(self.setpoints[self.core.sp_slot])
        return m
