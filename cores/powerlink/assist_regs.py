"""THE register maps (CPU view) of the two POWERLINK SoC assists (:mod:`.assist`).

Counters are 32 bit, free-running and wrapping; firmware takes differences.  Times are in
clocks of the 50 MHz RMII reference (= sys clock, 20 ns).
"""
from ..regmap import Field, Reg, RegisterMap
from . import frames
from .cn_responder import CN_ASYNC_GUARD

__all__ = ["cn_assist_regs", "mn_assist_regs", "soc_period_regs", "rx_filter_regs"]


def _counter(name, desc):
    return Reg.simple(name, "ro", 32, desc)


_CONFLICTS = ("LiteEth frames that started while (or one clock after) the assist's own frame "
              "was on the pads: the assist's frame wins, the rest of the MAC's frame is "
              "suppressed until its tx_en falls (the MAC's frame is lost)")


def rx_filter_regs(own):
    """The LiteEth RX filter's registers (:class:`~.rxfilter.RxFilter`), common to the CN
    assist and the MN engine; ``own``: what this node's own MAC is."""
    return [
        Reg("rx_filter", "rw", (
            Field("pres", 1, "1: PRes frames (multicast 01:11:1E:00:00:02) do not reach LiteEth"),
            Field("unicast", 1, f"1: unicast frames to another MAC than {own} do not reach "
                                "LiteEth (the other CNs' PReqs on a hub)"),
        ), "LiteEth RX filter, taken per frame at its destination MAC; LiteEth gets every "
           "frame 64 clocks (1.28 us) after the pads, filtered or not"),
        _counter("rx_filtered", "frames the RX filter kept from LiteEth"),
    ]


def cn_assist_regs():
    """Registers of :class:`~.assist.CNAssist` (CN PRes auto-response)."""
    return RegisterMap("pl_cn", [
        Reg("ctrl", "rw", (
            Field("enable", 1, "1: answer PReqs to node_id in gateware and present their "
                               "setpoints; 0: PReqs are left to the firmware (LiteEth)"),
            Field("node_id", 8, "this CN's POWERLINK node id, 1..239 (PRes source MAC = "
                                "prefix + node_id)", reset=1),
        ), "auto-response control"),
        Reg("pres", "rw", (
            Field("nmt_status", 8, "PRes byte 17: NMT state of the CN",
                  reset=frames.ST_OPERATIONAL,
                  values={"operational": frames.ST_OPERATIONAL}),
            Field("flags", 8, "PRes byte 18: flags (MS 0x20, EN 0x10, RD 0x01)"),
            Field("prrs", 8, "PRes byte 19: PR (priority) / RS (request to send)"),
            Field("pdo_version", 8, "PRes byte 20: PDO mapping version"),
        ), "PRes header bytes 17..20, frozen per PRes when it starts"),
        Reg("status", "ro", (
            Field("setpoints_valid", 1, "a PReq with setpoints arrived since enable was set "
                                        "(the SoC then takes the setpoints from PReqs)"),
            Field("async_open", 1, "the async gate lets a LiteEth frame start now (see "
                                   "cycle_clk)"),
        ), "status"),
        _counter("preq_ok", "PReqs to node_id with good FCS, RD set and the full 60-byte "
                            "payload (setpoints presented)"),
        _counter("preq_rejected", "PReqs to node_id with bad FCS (not answered), RD clear or "
                                  "short payload (answered, setpoints not presented)"),
        _counter("pres_sent", "PRes frames sent by the gateware"),
        _counter("soc_seen", "good SoCs received (each samples the feedback for the next PRes)"),
        _counter("rx_frames_bad", "frames on the pads' RX with bad FCS, a partial byte, "
                                  "< 64 or > 2047 bytes"),
        _counter("tx_conflicts", _CONFLICTS),
        Reg("latency", "ro", (
            Field("last", 16, "idle clocks at the pins between the last PReq's last di-bit "
                              "and its PRes' first di-bit (48 = one IFG = 0.96 us unless the "
                              "wire or the MAC held the PRes back), 20 ns clocks"),
            Field("max", 16, "maximum of last since reset, 20 ns clocks"),
        ), "PReq -> PRes turnaround at the CN's pins"),
        Reg.simple("cycle_clk", "ro", 32, "the cycle the async gate measured: the smaller of "
                   "the last two SoC-to-SoC periods, 20 ns clocks (0: fewer than 3 good SoCs). "
                   "While the last good SoC is less than 8.5 x cycle_clk ago a LiteEth frame may "
                   "start only after this cycle's SoA and while the clocks since the SoC's "
                   "first di-bit plus async_guard are below cycle_clk"),
        Reg.simple("async_guard", "rw", 16, "async gate guard, 20 ns clocks: the wire time "
                   "of the CN's largest async frame (14 + AsyncMTU 300 bytes) with its IFG "
                   "plus 2 us for the way to the MN and back", reset=CN_ASYNC_GUARD),
        _counter("async_blocked", "LiteEth frames suppressed by the async gate (a reply that "
                                  "would have started before this cycle's SoA or too close to "
                                  "the next SoC): the frame is lost, the MN asks again"),
        Reg("soa_last", "ro", (
            Field("svid", 8, "RequestedServiceID of the last good SoA"),
            Field("target", 8, "RequestedServiceTarget of the last good SoA"),
        ), "the last SoA's invitation, from the clock the async gate sees that SoA: the "
           "firmware answers a SoA it read from LiteEth only if it is still this one"),
        *rx_filter_regs("prefix + ctrl.node_id"),
    ], desc="POWERLINK CN assist: PRes auto-response on the RMII pins beside LiteEth.")


def soc_period_regs():
    """The SoC-to-SoC period registers, common to both MN engines."""
    return [
        Reg.simple("period", "ro", 32, "last SoC-to-SoC period (first di-bit to first di-bit), "
                                       "20 ns clocks"),
        Reg.simple("period_min", "ro", 32, "minimum period since run was set, 20 ns clocks "
                                           "(0xFFFFFFFF before the second SoC)"),
        Reg.simple("period_max", "ro", 32, "maximum period since run was set, 20 ns clocks "
                                           "(jitter = period_max - period_min)"),
    ]


def mn_assist_regs():
    """Registers of :class:`~.assist.MNAssist` (MN hardware SoC timer)."""
    return RegisterMap("pl_mn", [
        Reg("ctrl", "rw", (
            Field("run", 1, "1: send a SoC now and then every cycle_ticks clocks; setting it "
                            "restarts the grid and NetTime/RelativeTime at 0"),
        ), "SoC timer control"),
        Reg.simple("cycle_ticks", "rw", 32, "POWERLINK cycle, 20 ns clocks (20000 = 400 us); "
                   "a change takes effect at the next SoC; >= 336 for a SoC every cycle",
                   reset=20000),
        _counter("cycles", "SoCs sent (counted at their first di-bit)"),
        Reg.simple("soc_ts", "ro", 64, "timestamp input (SoC cycle counter) at the last SoC's "
                                       "first di-bit on the pads, sys clocks"),
        *soc_period_regs(),
        _counter("soc_deferred", "SoCs that could not start at their slot because LiteEth's "
                                 "frame, an incoming frame or the IFG after one held the wire; "
                                 "they go out as soon as the wire allows, the grid is kept"),
        _counter("soc_skipped", "slots without a SoC because the previous SoC was still "
                                "waiting for or on the wire (cycle_ticks too short or a MAC "
                                "frame longer than a cycle)"),
        _counter("tx_conflicts", _CONFLICTS),
    ], desc="POWERLINK MN assist: SoC on an exact clock grid on the RMII pins beside LiteEth.")
