"""DE10-Nano target: RoboySoC on the Cyclone V 5CSEBA6, console UART on the board's pins,
project I/O on the GPIO headers (see soc/pins.py).

Quartus is not part of the project's toolchain (not installable from Debian or PyPI): the
build writes everything Quartus needs (.qsf, .sdc, top Verilog, core Verilog, memory
initialisation files, build script) and stops before synthesis unless ``quartus_sh`` is on
PATH.  soc/quartus.py adds the family, the MISO pull-ups and the timing constraints;
``pinout.md`` lists the header, connector and board pins the build uses.
"""
import os
import re
import shutil
import subprocess

from migen import Cat, ClockDomain, Signal
from migen.genlib.resetsync import AsyncResetSynchronizer
from litex.gen import LiteXModule
from litex.soc.cores.clock import CycloneVPLL
from litex.soc.cores.led import LedChaser
from litex.build.generic_platform import Pins, Subsignal
from litex.soc.integration.builder import Builder
from liteeth.phy.rmii import LiteEthPHYRMII

import soc  # noqa: F401  (PATH setup)
from cores.myocontrol import regmap as myo_regmap
from soc.hostport import add_host_port
from soc.powerlink import add_cn, add_mn, add_node_strap
from soc.quiet import build_log
from soc.quartus import RX_CAPTURE, drop_litex_eth_clocks, qsf_commands, sdc_commands, top_ports
from soc.rmii_capture import CAPTURE_DOMAIN, capture_rx
from soc.base import BOARD_ROM_SIZE, SYS_CLK_HZ, RoboySoC, add_firmware, finish_build
from sim.ccache import cached_compiles
from targets.de10nano_platform import Platform

__all__ = ["DE10NanoRoboySoC", "build", "POWERLINK_ROLES"]

BUILD_NAME = "terasic_de10nano"


class _CRG(LiteXModule):
    """50 MHz board clock -> PLL -> sys (50 MHz) and, with an RMII PHY, sys phase-shifted to
    the RX capture point (soc/rmii_capture.py).  The PLL's lock holds sys in reset, so the
    cores start from a clean reset after configuration."""

    def __init__(self, platform, rmii=False):
        self.rst = Signal()
        self.cd_sys = ClockDomain()
        self.pll = pll = CycloneVPLL(speedgrade="-I7")
        self.comb += pll.reset.eq(self.rst)
        pll.register_clkin(platform.request("clk50"), 50e6)
        pll.create_clkout(self.cd_sys, SYS_CLK_HZ)
        if rmii:
            self.cd_rmii_rx = ClockDomain(CAPTURE_DOMAIN)
            pll.create_clkout(self.cd_rmii_rx, SYS_CLK_HZ, phase=RX_CAPTURE["phase_deg"],
                              with_reset=False)


POWERLINK_ROLES = ("cn", "mn")


class DE10NanoRoboySoC(RoboySoC):
    """``powerlink``: None (LiteEth only, firmware POWERLINK), "cn" (PRes auto-response +
    PDO mapping to MyoControl in gateware, node id from switches SW3..SW0) or "mn" (the
    isochronous engine); both need the RMII PHY of the pin plan.

    A plan with the host port's PHY (``plan_pins(host_ethernet=True)``) adds the MN's host
    port (soc/hostport.py: LiteEth UDP/IP, Etherbone, the motor service's mailbox) on it;
    only with ``powerlink="mn"``."""

    def __init__(self, out_dir, plan, uart_baudrate=115200, powerlink=None):
        if powerlink not in (None,) + POWERLINK_ROLES:
            raise ValueError(f"powerlink role must be one of {', '.join(POWERLINK_ROLES)} "
                             f"or None, not {powerlink!r}")
        if powerlink and "eth_ref_clk" not in plan.assign:
            raise ValueError(f"powerlink role {powerlink!r} needs the RMII PHY pins "
                             f"(a pin plan with ethernet=True)")
        if plan.has_host_ethernet and powerlink != "mn":
            raise ValueError(f"the host port (a pin plan with host_ethernet=True) is the MN's: "
                             f"it needs powerlink='mn', not {powerlink!r}")
        platform = Platform()
        platform.add_pin_plan(plan)
        self.pin_plan = plan
        self.crg = _CRG(platform, rmii="eth_ref_clk" in plan.assign)
        RoboySoC.__init__(self, platform, out_dir, ident="Roboy SoC on DE10-Nano",
                          uart_name="serial", uart_baudrate=uart_baudrate,
                          rom_size=BOARD_ROM_SIZE)
        self.leds = LedChaser(pads=platform.request_all("user_led"), sys_clk_freq=SYS_CLK_HZ)
        myo = None
        if plan.spi_buses:
            def bus_pads(b):
                pads = platform.request("myo_spi", b)
                return {"sck": pads.sck, "mosi": pads.mosi, "miso": pads.miso, "ss_n": pads.ss_n}

            def add_myo(overrides=None):
                return self.add_myocontrol(plan.spi_buses, plan.boards_per_bus, bus_pads,
                                           overrides)
            myo = (myo_regmap(plan.spi_buses, plan.boards_per_bus),   # field offsets only
                   plan.spi_buses * plan.boards_per_bus, add_myo)
            if powerlink != "cn":      # a CN adds it with the PDO overrides
                add_myo()
        if plan.sensors:
            lh = platform.request("lighthouse")
            esp = platform.request("esp_spi") if "esp_sck" in plan.assign else None
            self.add_lighthouse(plan.sensors, lh.sensors, uart_tx=lh.uart_tx, esp=esp)
        if "eth_ref_clk" in plan.assign:
            # External RMII PHY (e.g. DP83848) on GPIO_1: the FPGA drives its 50 MHz reference
            # clock from sys, so PHY and MAC share one clock.
            pads = capture_rx(self, platform.request("rmii_eth"))
            if powerlink == "cn":
                add_node_strap(self, Cat(*[platform.request("user_sw", i) for i in range(4)]))
                add_cn(self, pads, myo, clock_pads=pads)
            elif powerlink == "mn":
                add_mn(self, pads, clock_pads=pads)
            else:
                self.add_rmii_ethernet(pads, clock_pads=pads)
            drop_litex_eth_clocks(platform, self.ethphy)
        if plan.has_host_ethernet:
            # The second PHY on GPIO_1[10..19]: its reference clock is sys as well (the "eth"
            # domain, forwarded by its own DDIO output), so the host port's MAC and UDP/IP
            # stack are synchronous to the SoC like the POWERLINK one.
            pads = capture_rx(self, platform.request("rmii_hosteth"))
            phy = LiteEthPHYRMII(clock_pads=pads, pads=pads, refclk_cd="eth")
            add_host_port(self, phy)
            drop_litex_eth_clocks(platform, phy)


def _make_portable(gw):
    """Copy every source the .qsf names by absolute path (VexRiscv.v in the venv, the cores'
    Verilog) into gateware/src/ and point the .qsf there, so the gateware folder alone can be
    moved to a machine with Quartus."""
    qsf = os.path.join(gw, f"{BUILD_NAME}.qsf")
    src = os.path.join(gw, "src")
    os.makedirs(src, exist_ok=True)
    lines = []
    with open(qsf) as f:
        for line in f:
            m = re.match(r"(set_global_assignment -name \w+_FILE )(/\S+)(.*)", line)
            if m and os.path.dirname(m.group(2)) != gw:
                shutil.copy(m.group(2), src)
                line = f"{m.group(1)}src/{os.path.basename(m.group(2))}{m.group(3)}\n"
            elif m:
                line = f"{m.group(1)}{os.path.basename(m.group(2))}{m.group(3)}\n"
            lines.append(line)
    with open(qsf, "w") as f:
        f.writelines(lines)


def _add_constraints(gw, plan):
    """Append soc/quartus.py's .qsf and .sdc lines (they need the top module's ports)."""
    with open(os.path.join(gw, f"{BUILD_NAME}.v")) as f:
        ports = top_ports(f.read())
    with open(os.path.join(gw, f"{BUILD_NAME}.qsf"), "a") as f:
        f.write("\n" + "\n".join(qsf_commands(_rmii_ports(plan))) + "\n")
    with open(os.path.join(gw, f"{BUILD_NAME}.sdc"), "a") as f:
        f.write("\n" + "\n".join(sdc_commands(_rmii_ports(plan), ports["in"], ports["out"]))
                + "\n")


def _rmii_ports(plan):
    """The top-level port prefixes of the plan's RMII PHYs (soc/quartus.py's ``rmii``)."""
    return [name for name, _, _ in plan.groups if name.startswith("rmii_")]


# Where the board's own I/O the SoC uses sits (Terasic DE10-Nano user manual; the console
# UART is on the Arduino header's I2C positions, as litex-boards and MiSTer's User I/O use it).
BOARD_IO = {
    ("clk50", 0, None): ("FPGA_CLK1_50 (50 MHz oscillator)", "board clock"),
    ("serial", 0, "tx"): ("Arduino header ARDUINO_IO[14] (SDA position)", "console UART TX, 3.3 V"),
    ("serial", 0, "rx"): ("Arduino header ARDUINO_IO[15] (SCL position)", "console UART RX, 3.3 V"),
    **{("user_led", i, None): (f"LED{i}", "LED chaser") for i in range(8)},
    **{("user_sw", i, None): (f"SW{i}", "POWERLINK node id bit %d" % i) for i in range(4)},
}


def _board_rows(platform):
    """``(signal, connector, FPGA pin, note)`` of every board resource the build requested."""
    rows = []
    for resource, obj in platform.constraint_manager.matched:
        name, number = resource[0], resource[1]
        for item in resource[2:]:
            sub, pins = ((item.name, item.constraints) if isinstance(item, Subsignal)
                         else (None, [item]))
            where = BOARD_IO.get((name, number, sub))
            pin = next((c for c in pins if isinstance(c, Pins)), None)
            if where is None or pin is None:
                continue
            # The port name LiteX gives the requested signal or record field.
            sig = f"{obj.name}_{sub}" if sub else obj.name_override
            rows.append((sig, where[0], " ".join(pin.identifiers), where[1]))
    return rows


@cached_compiles
def build(out_dir, plan, uart_baudrate=115200, run_quartus=None, log=print, verbose=False,
          powerlink=None):
    """Generate the Quartus project and firmware; run Quartus only if it is installed.

    Returns ``(soc, quartus_ran)``."""
    out_dir = os.path.abspath(out_dir)
    quartus = shutil.which("quartus_sh")
    if run_quartus and quartus is None:    # before minutes of generation, not after
        raise RuntimeError("--quartus given but quartus_sh is not on PATH")
    log(f"[de10nano] elaborating SoC, compiling firmware, writing the Quartus project into "
        f"{out_dir} (picolibc takes ~20 s the first time; log: {out_dir}/build.log)")
    with build_log(os.path.join(out_dir, "build.log"), verbose):
        soc_ = DE10NanoRoboySoC(out_dir, plan, uart_baudrate, powerlink=powerlink)
        builder = Builder(soc_, output_dir=out_dir, compile_gateware=False,
                          csr_json=os.path.join(out_dir, "csr.json"),
                          csr_csv=os.path.join(out_dir, "csr.csv"))
        add_firmware(builder)
        builder.build(build_name=BUILD_NAME, run=False)
    finish_build(soc_, out_dir)
    _make_portable(os.path.join(out_dir, "gateware"))
    _add_constraints(os.path.join(out_dir, "gateware"), plan)
    with open(os.path.join(out_dir, "pinout.md"), "w") as f:
        f.write("# DE10-Nano pin plan of this build\n\n" + plan.markdown(_board_rows(soc_.platform)))
    if run_quartus is None:
        run_quartus = quartus is not None
    gw = os.path.join(out_dir, "gateware")
    if run_quartus:
        log("[de10nano] running Quartus (synthesis, fit, assembler)")
        subprocess.run(["bash", f"build_{BUILD_NAME}.sh"], cwd=gw, check=True)
    else:
        log(f"[de10nano] Quartus not found: stopped before synthesis. The project is complete in "
            f"{gw}; on a machine with Quartus run: cd {gw} && bash build_{BUILD_NAME}.sh")
    return soc_, run_quartus
