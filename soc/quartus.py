"""Quartus project settings and timing constraints of the DE10-Nano build.

LiteX writes the device, sources and pin locations (.qsf) and a bare .sdc (the board clock,
``derive_pll_clocks`` and the constraints its cores register).  This module adds what the
board needs on top, from the build's pin plan:

* ``FAMILY`` (Quartus refuses a DEVICE without it on some versions and guesses on others);
* a weak pull-up on every MISO pin: MyoControl takes a frame of all-ones (0xFFFF words) as
  "no board", which an unplugged MISO only reads if something pulls it high;
* a real .sdc: ``derive_clock_uncertainty``, the clock groups, RMII input/output delays
  relative to the PHY's reference clock, and false paths for the pins that the fabric
  resynchronises (see :func:`sdc_commands` for why each is what it is).

Clock structure of the SoC (targets/de10nano.py): clk50 (board oscillator) -> PLL -> sys
(50 MHz) and, with an RMII PHY, ``rmii_rx``: sys phase-shifted to the centre of the RX data's
valid window, which clocks only the RX capture registers (soc/rmii_capture.py, rx_capture).
LiteEth's ``eth``, ``eth_rx`` and ``eth_tx`` domains are sys by assignment
(``assign eth_clk = sys_clk``), so MAC <-> SoC paths are synchronous and stay timed; LiteX's
own constraints declared them as separate clocks with a false path in one direction only,
which timed eth -> sys against a clock that does not exist.  Those are removed
(:func:`drop_litex_eth_clocks`).  The MN's host port (second RMII PHY, soc/hostport.py) is
the same: its ``hosteth_rx``/``hosteth_tx`` domains are sys, its LiteX constraints are
removed the same way, and its PHY gets its own forwarded-clock constraints.  The only crossing designed as asynchronous is the PLL's
reset retiming chain (sys -> clk50 registers -> PLL areset): clk50 and sys are in separate
asynchronous clock groups.
"""
import math
import re
from dataclasses import dataclass

__all__ = ["RmiiTiming", "DP83848", "RMII_CLOCKS", "RX_CAPTURE", "RX_CAPTURE_CLOCK", "qsf_commands",
           "sdc_commands", "rmii_budget", "rx_capture",
           "drop_litex_eth_clocks", "top_ports", "FAMILY", "PULL_UP"]

FAMILY = "Cyclone V"
# On the pin plan's MISO subsignals (platform resource Misc, so LiteX names the port).
PULL_UP = "WEAK_PULL_UP_RESISTOR ON"
SYS_PERIOD_NS = 20.0


@dataclass(frozen=True)
class RmiiTiming:
    """RMII interface figures in ns (positive numbers; min <= max).

    ``phy_tco_*``: RXD/CRS_DV output delay after the PHY's reference clock rises;
    ``phy_tsu`` / ``phy_th``: TXD/TX_EN setup/hold at the PHY before/after that edge;
    ``trace_*``: data trace delay on the breakout wiring; ``clk_fwd_*``: delay of the
    reference clock from the FPGA's clock edge to the PHY's X1 pin (FPGA output buffer plus
    trace).  The FPGA drives X1 with sys inverted (LiteEth's DDIO output, datain_h=0,
    datain_l=1), so the PHY's edge is a half period after sys rises."""
    phy_tco_min: float
    phy_tco_max: float
    phy_tsu: float
    phy_th: float
    trace_min: float
    trace_max: float
    clk_fwd_min: float
    clk_fwd_max: float

    def __post_init__(self):
        for name, v in vars(self).items():
            if not isinstance(v, (int, float)) or not 0 <= v <= SYS_PERIOD_NS:
                raise ValueError(f"RmiiTiming.{name} = {v!r}: must be in 0..{SYS_PERIOD_NS} ns")
        for lo, hi in (("phy_tco_min", "phy_tco_max"), ("trace_min", "trace_max"),
                       ("clk_fwd_min", "clk_fwd_max")):
            if getattr(self, lo) > getattr(self, hi):
                raise ValueError(f"RmiiTiming: {lo} {getattr(self, lo)} > {hi} {getattr(self, hi)}")

    @property
    def input_delay_max(self):
        return self.phy_tco_max + self.trace_max

    @property
    def input_delay_min(self):
        return self.phy_tco_min + self.trace_min

    @property
    def output_delay_max(self):
        return self.phy_tsu + self.trace_max

    @property
    def output_delay_min(self):
        return self.trace_min - self.phy_th


# DP83848C datasheet: T2.27.2 RXD[1:0]/CRS_DV output delay from X1 rising 2..14 ns (the RMII
# specification's figures); RMII transmit: TXD/TX_EN setup 4 ns, hold 2 ns to X1 rising.
# Breakout wiring: 0.1..1 ns of data trace (2..15 cm); reference clock from the FPGA's edge
# to X1: 2..5 ns (Cyclone V 3.3-V LVTTL output buffer, same trace).
DP83848 = RmiiTiming(phy_tco_min=2.0, phy_tco_max=14.0, phy_tsu=4.0, phy_th=2.0,
                     trace_min=0.1, trace_max=1.0, clk_fwd_min=2.0, clk_fwd_max=5.0)

# Each RMII PHY of the pin plan (soc/pins.py RMII_PHYS): top-level port prefix -> the virtual
# clock at its PHY's X1 pin.  Two PHYs, two forwarded clocks: each breakout has its own
# DDIO output and trace, so each PHY's data is timed against its own clock.
RMII_CLOCKS = {"rmii_eth": "rmii_ref_clk", "rmii_hosteth": "rmii_host_ref_clk"}


def rmii_in(prefix):
    return (f"{prefix}_crs_dv", f"{prefix}_rx_data[*]")


def rmii_out(prefix):
    return (f"{prefix}_tx_en", f"{prefix}_tx_data[*]")


def rmii_budget(t=DP83848, period=SYS_PERIOD_NS):
    """Board-level margins in ns, FPGA delays excluded (the fitter's report adds those):
    ``rx_window`` is how long RXD is stable around the sys edge that captures it (negative:
    no sys edge sees stable data), ``tx_setup`` / ``tx_hold`` the PHY's margins for data
    the FPGA launches at sys rising."""
    ref = period / 2                                  # X1 rises at sys falling (+ forwarding)
    # RX: launched at ref + fwd, valid from +tco_max+trace until the next launch +tco_min.
    valid_from = ref + t.clk_fwd_max + t.input_delay_max
    valid_to = ref + period + t.clk_fwd_min + t.input_delay_min
    edge = period * math.ceil(valid_from / period)    # first sys rising edge in the window
    rx = min(edge - valid_from, valid_to - edge)
    tx_setup = ref + t.clk_fwd_min - t.trace_max - t.phy_tsu
    tx_hold = period - (ref + t.clk_fwd_max) + t.trace_min - t.phy_th
    return {"rx_window": round(rx, 3), "tx_setup": round(tx_setup, 3),
            "tx_hold": round(tx_hold, 3)}


def rx_capture(t=DP83848, capture_ns=None, period=SYS_PERIOD_NS):
    """Where the RX capture clock samples RXD/CRS_DV: ``capture_ns`` after sys rising (None:
    the centre of the data's valid window, see rmii_budget; no sys edge is near it). Returns
    ``capture_ns``, ``phase_deg`` (the PLL output's phase), ``multicycle`` (the setup
    multicycle from the virtual PHY clock to the capture clock: which capture edge after the
    PHY's launch is the one inside the window) and the margins ``setup`` / ``hold`` at that
    edge (FPGA delays excluded: the fitter's report adds those). Raises ValueError if the data
    is never stable or no capture edge is inside the window."""
    ref = period / 2
    valid_from = ref + t.clk_fwd_max + t.input_delay_max
    valid_to = ref + period + t.clk_fwd_min + t.input_delay_min
    if valid_to <= valid_from:
        raise ValueError(f"RMII RX data is never stable with {t}: the window is "
                         f"{valid_to - valid_from:.3f} ns")
    if capture_ns is None:
        capture_ns = ((valid_from + valid_to) / 2) % period
    edge = capture_ns + period * math.ceil((valid_from - capture_ns) / period)  # first in window
    if edge > valid_to:
        raise ValueError(f"RMII RX: no capture edge at {capture_ns} ns (+k x {period}) inside "
                         f"the valid window {valid_from:.3f}..{valid_to:.3f} ns of {t}")
    first = capture_ns + period * math.floor((ref - capture_ns) / period + 1)  # after launch
    return {"capture_ns": round(capture_ns, 3), "phase_deg": round(capture_ns / period * 360, 1),
            "multicycle": round((edge - first) / period) + 1,
            "setup": round(edge - valid_from, 3), "hold": round(valid_to - edge, 3)}


# The board's RX capture point (targets/de10nano.py's PLL output ``rmii_rx``), from the figures.
RX_CAPTURE = rx_capture(DP83848)
RX_CAPTURE_CLOCK = "rmii_rx_clk"      # its net name, as derive_pll_clocks -use_net_name names it


def qsf_commands(rmii=()):
    """Extra .qsf lines (the MISO pull-ups come with the pin resources): the family, and for
    each RMII PHY (port prefix) its RX capture registers in the I/O cells, so that the pin ->
    register delay is the I/O cell's and the same on every build."""
    lines = [f'set_global_assignment -name FAMILY "{FAMILY}"']
    for prefix in rmii:
        lines += [f"set_instance_assignment -name FAST_INPUT_REGISTER ON -to {p}"
                  for p in rmii_in(prefix)]
    return lines


def top_ports(verilog):
    """``{"in": [...], "out": [...]}`` of a top module's text; buses as ``name[*]``, inouts
    in both lists."""
    ports = {"in": [], "out": []}
    for d, width, name in re.findall(r"^\s*(input|output|inout)\s+(?:wire|reg)?\s*(\[[^]]+\])?"
                                     r"\s*(\w+)\s*,?\s*$", verilog, re.M):
        name = name + ("[*]" if width else "")
        if d in ("input", "inout"):
            ports["in"].append(name)
        if d in ("output", "inout"):
            ports["out"].append(name)
    return ports


def _ports(names):
    return "[get_ports {" + " ".join(names) + "}]"


def sdc_commands(rmii, inputs, outputs, timing=DP83848):
    """Extra .sdc lines after LiteX's ``create_clock clk50`` and ``derive_pll_clocks``.

    ``rmii``: the top-level port prefixes of the build's RMII PHYs (keys of
    :data:`RMII_CLOCKS`, e.g. ``["rmii_eth", "rmii_hosteth"]``; empty: none).  ``inputs`` / ``outputs``: the top-level port names
    (:func:`top_ports`); every one that is not an RMII data pin or the board clock is
    false-pathed, because the fabric treats it as asynchronous: switches, UART RX, MISO and
    lighthouse sensors go through 2-flop synchronisers; the SPI, UART and LED outputs change
    at most once per several sys cycles and their timing is defined in clock cycles by the
    cores (MyoControl's SCK divider and select hold), not by a path delay.  MDC/MDIO are a
    2.5 MHz software-timed bus and rst_n is static."""
    t = timing
    cap = rx_capture(t, RX_CAPTURE["capture_ns"]) if rmii else None   # the board's PLL phase
    for prefix in rmii:
        if prefix not in RMII_CLOCKS:
            raise ValueError(f"sdc_commands: unknown RMII PHY {prefix!r} "
                             f"(have {', '.join(RMII_CLOCKS)})")
    sdc = ["", "# --- soc/quartus.py ---"]
    timed = set()
    half = SYS_PERIOD_NS / 2
    for prefix in rmii:
        clk = RMII_CLOCKS[prefix]
        sdc += [
            f"# RMII {prefix}: the PHY's X1 is sys inverted, forwarded by a DDIO output (virtual "
            f"clock at the PHY's pin, forwarding delay as source latency).",
            f"create_clock -name {clk} -period {SYS_PERIOD_NS:.3f} "
            f"-waveform {{{half:.3f} {SYS_PERIOD_NS:.3f}}}",
            f"set_clock_latency -source -early {t.clk_fwd_min:.3f} [get_clocks {{{clk}}}]",
            f"set_clock_latency -source -late {t.clk_fwd_max:.3f} [get_clocks {{{clk}}}]",
        ]
        timed |= set(rmii_in(prefix) + rmii_out(prefix) + (f"{prefix}_ref_clk",))
    # sys_clk: the PLL output as derive_pll_clocks -use_net_name names it (LiteX's convention,
    # its own false paths use the name; not checked against Quartus here).  The forwarded
    # clocks are sys (inverted, delayed) and the RX capture clock is sys phase-shifted: one
    # group with it.
    sync = " ".join(["sys_clk"] + ([RX_CAPTURE_CLOCK] if rmii else [])
                    + [RMII_CLOCKS[p] for p in rmii])
    sdc += ["derive_clock_uncertainty",
            "# The PLL's reset retiming chain (sys -> clk50 registers -> PLL areset) is the only "
            "crossing, designed as asynchronous.",
            "set_clock_groups -asynchronous -group [get_clocks {clk50}] "
            "-group [get_clocks {" + sync + "}]"]
    for prefix in rmii:
        clk, din, dout = RMII_CLOCKS[prefix], _ports(rmii_in(prefix)), _ports(rmii_out(prefix))
        sdc += [
            f"set_input_delay -clock {clk} -max {t.input_delay_max:.3f} {din}",
            f"set_input_delay -clock {clk} -min {t.input_delay_min:.3f} {din}",
            f"set_output_delay -clock {clk} -max {t.output_delay_max:.3f} {dout}",
            f"set_output_delay -clock {clk} -min {t.output_delay_min:.3f} {dout}",
            # RX is captured by the PLL's phase-shifted clock at the window's centre
            # (rx_capture): the intended edge is the multicycle-th after the PHY's launch; the
            # hold check then lands on the edge before it, which must not see the new data.
            f"set_multicycle_path -setup -end {cap['multicycle']} -from [get_clocks {{{clk}}}] "
            f"-to [get_clocks {{{RX_CAPTURE_CLOCK}}}]",
        ]
    async_in = [p for p in inputs if p not in timed and p != "clk50"]
    async_out = [p for p in outputs if p not in timed]
    sdc.append("# Pins the fabric resynchronises or times in clock cycles (see soc/quartus.py).")
    if async_in:
        sdc.append(f"set_false_path -from {_ports(async_in)}")
    if async_out:
        sdc.append(f"set_false_path -to {_ports(async_out)}")
    # The forwarded clock pin itself carries the clock, not data timed against it.
    for prefix in rmii:
        sdc.append(f"set_false_path -to [get_ports {{{prefix}_ref_clk}}]")
    return sdc


def drop_litex_eth_clocks(platform, phy):
    """Remove the period constraints and one-way false paths LiteX's ``add_ethernet`` put on
    LiteEth's RX/TX clocks: here they are sys (see the module docstring)."""
    tc = platform.toolchain
    eth = [phy.crg.cd_eth_rx.clk, phy.crg.cd_eth_tx.clk]
    for clk in eth:
        tc.clocks.pop(clk, None)
    tc.false_paths = {(a, b) for a, b in tc.false_paths
                      if not any(a is c or b is c for c in eth)}
