"""THE register map (CPU view) of :class:`~.mn_iso.MNIso`, the MN's isochronous engine.

Counters are 32 bit, free-running and wrapping; firmware takes differences.  Times are in
clocks of the 50 MHz RMII reference (= sys clock, 20 ns).

Process data: a :class:`~cores.regmap.Reg` is at most 64 bits wide, so the 480-bit PReq
payload and the 1152-bit PRes payload of slot ``i`` are arrays of 32-bit words,
``setpoints<i>_w<k>`` (k = 0..14) and ``feedback<i>_w<k>`` (k = 0..35): word k holds payload
bytes 4k..4k+3, byte 4k in bits 7:0 (little-endian, as the payload itself: on the
little-endian CPU the words can be copied to/from the payload struct as they are).  All
words of all slots are consecutive: word k of slot i is at ``setpoints0_w0`` +
4 * (15 * i + k) (``feedback0_w0`` + 4 * (36 * i + k)).
"""
from ..regmap import Field, Reg, RegisterMap
from . import frames
from .assist_regs import rx_filter_regs, soc_period_regs
from .mn_timer import MN_ASYNC_GUARD

__all__ = ["mn_iso_regs", "SP_WORDS", "FB_WORDS"]

SP_WORDS = frames.PREQ_PAYLOAD // 4        # 15
FB_WORDS = frames.PRES_PAYLOAD // 4        # 36

_CONFLICTS = ("LiteEth frames that started while (or one clock after) the engine's own frame "
              "was on the pads: the engine's frame wins, the rest of the MAC's frame is "
              "suppressed until its tx_en falls (the MAC's frame is lost)")


def _counter(name, desc):
    return Reg.simple(name, "ro", 32, desc)


def mn_iso_regs(n_slots):
    """Registers of :class:`~.mn_iso.MNIso` with ``n_slots`` CN slots (map name ``pl_iso``)."""
    regs = [
        Reg("ctrl", "rw", (
            Field("run", 1, "1: isochronous cycles on; the clock it is set is slot 0 of the "
                            "SoC grid (first SoC di-bit 2 clocks later on a free wire); 0: no "
                            "new cycle (the one in progress is finished, up to its SoA)"),
            Field("soa_svid", 8, "RequestedServiceID of the next SoA (SoA byte 20; 0 = none, "
                                 "1 = IdentRequest, 2 = StatusRequest, 0xFF = unspecified "
                                 "invite); sampled when that SoA is started",
                  values={"none": frames.SV_NONE, "unspec": frames.SV_UNSPEC}),
            Field("soa_target", 8, "RequestedServiceTarget of the next SoA (SoA byte 21: the "
                                   "node invited to send in the async phase, 240 = the MN); "
                                   "sampled when that SoA is started"),
            Field("mn_nmt", 8, "SoA byte 17: the MN's NMT status, sampled when the SoA is "
                               "started", reset=frames.ST_OPERATIONAL,
                  values={"operational": frames.ST_OPERATIONAL}),
        ), "isochronous engine control"),
        Reg.simple("cycle_ticks", "rw", 32, "POWERLINK cycle, 20 ns clocks (20000 = 400 us); "
                   "the grid position is compared with it every clock, so a change applies to "
                   "the cycle in progress", reset=20000),
        Reg.simple("pres_timeout_ticks", "rw", 16, "PRes timeout, 20 ns clocks counted from "
                   "the PReq's last di-bit to the PRes' first (1250 = 25 us); no carrier by "
                   "then = a missing PRes", reset=1250),
        Reg.simple("threshold", "rw", 8, "loss threshold: a slot is lost when its thr counter "
                   "(+8 per missing/bad PRes, -1 per good one) reaches it (15: the 2nd "
                   "consecutive miss)", reset=15),
        (Reg("slot", "rw", (
            Field("node_id", 8, "node id of the CN polled in this slot (1..239; PReq dst MAC "
                                "= prefix + node_id, byte 15 = node_id)"),
            Field("enable", 1, "1: send this slot's PReq every cycle; 0: slot skipped (no "
                               "PReq, no counting)"),
            Field("rd", 1, "PReq byte 18 RD (ReadyFlag): set only for CNs that are "
                           "operational (the CN applies the setpoints only with RD)"),
        ), "CN slot configuration; slots are polled in index order"), n_slots),
    ]
    for i in range(n_slots):
        regs.append((Reg.simple(f"setpoints{i}_w", "rw", 32,
                                f"slot {i} PReq payload word k = payload bytes 4k..4k+3 "
                                "(little-endian); all 15 words are taken when the slot's "
                                "PReq is started (write them between soa_count moving and "
                                "the next SoC)"), SP_WORDS))
    regs += [
        (Reg("pres", "ro", (
            Field("nmt", 8, "PRes byte 17 (the CN's NMT status) of the slot's last good PRes"),
            Field("flags", 8, "PRes byte 18 (MS 0x20, EN 0x10, RD 0x01) of the last good PRes"),
            Field("rs", 8, "PRes byte 19 (PR bits 5:3, RS bits 2:0) of the last good PRes"),
            Field("thr", 8, "loss threshold counter (+8 per missing/bad PRes, -1 per good)"),
            Field("lost", 1, "1: thr reached threshold; cleared (thr = 0) by the next good "
                             "PRes"),
        ), "PRes status of the slot (updated 1 clock after each good PRes' end)"), n_slots),
    ]
    for i in range(n_slots):
        regs.append((Reg.simple(f"feedback{i}_w", "ro", 32,
                                f"slot {i} payload of the last good PRes, word k = payload "
                                "bytes 4k..4k+3 (little-endian); all words change in one "
                                "clock, 1 clock after the PRes' end (read them after "
                                "soa_count moved)"), FB_WORDS))
    regs += [
        (_counter("pres_ok", "good PRes of the slot (FCS, EtherType, type PRes, source = "
                             "node_id, >= 172 bytes)"), n_slots),
        (_counter("pres_miss", "missing (timeout) or bad PRes of the slot"), n_slots),
        (Reg("lat", "ro", (
            Field("last", 16, "idle clocks at the MN's pins from the PReq's last di-bit to "
                              "the PRes' first di-bit (20 ns clocks; 48 = one IFG on a direct "
                              "link, plus 2x the hub/PHY delay)"),
            Field("max", 16, "maximum of last since reset, 20 ns clocks"),
        ), "PReq -> PRes turnaround of the slot"), n_slots),
        _counter("cycles", "SoCs sent (counted at their first di-bit)"),
        _counter("soa_count", "SoAs sent; moves 2 clocks after the SoA's last di-bit: the "
                              "firmware may send its async frame through LiteEth from then"),
        Reg.simple("soc_ts", "ro", 64, "timestamp input at the last SoC's first di-bit on the "
                                       "pads, sys clocks"),
        *soc_period_regs(),
        _counter("cycle_overrun", "SoCs not on their slot: the previous cycle did not end in "
                                  "time (the slots not yet polled were skipped) or the wire "
                                  "was busy (LiteEth, an incoming frame or the IFG after one) "
                                  "when the SoC was due; the SoC goes out as soon as the wire "
                                  "allows, the grid is kept"),
        _counter("tx_conflicts", _CONFLICTS),
        Reg.simple("lost", "ro", n_slots, "bit i: slot i is lost (= pres<i>.lost)"),
        Reg.simple("async_guard", "rw", 16, "async gate: no LiteEth frame may start in the "
                   "last async_guard clocks before a slot (nor from the slot to the SoA's "
                   "end); default: one minimum-size frame with its IFG (the MN's own async "
                   "frames), so a frame let through never delays the SoC",
                   reset=MN_ASYNC_GUARD),
        _counter("async_blocked", "LiteEth frames suppressed by the async gate (they would "
                                  "have started in the isochronous phase or the guard time "
                                  "before the next SoC): the frame is lost, the grid kept"),
        Reg("soa_last", "ro", (
            Field("svid", 8, "RequestedServiceID the last SoA carried"),
            Field("target", 8, "RequestedServiceTarget the last SoA carried"),
        ), "the last SoA's invitation, taken when it started: a firmware that wrote ctrl "
           "too late for that SoA sees here that the async slot is not the one it planned"),
        *rx_filter_regs("the MN's (prefix + 240)"),
    ]
    return RegisterMap("pl_iso", regs, desc="POWERLINK MN isochronous engine: SoC on an exact "
                       "clock grid, one PReq per enabled slot, PRes collection with timeout "
                       "and loss counting, SoA, on the RMII pins beside LiteEth.")
