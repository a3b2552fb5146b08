"""The SoC common to every target: VexRiscv running the project firmware from ROM, and the
project's Amaranth cores.  Targets add their platform, CRG and I/O.

Why the firmware sits in ROM instead of LiteX's BIOS: the BIOS' serial-boot attempt waits a
quarter of a simulated second (12.5 M cycles, ~10 s of Verilator time) on every boot, and its
memory test overwrites a preloaded main RAM.  The firmware in ROM boots to its prompt at once
on both targets; LiteX's builder still compiles the BIOS libraries it links against.
"""
import os

from liteeth.phy.rmii import LiteEthPHYRMII
from migen import ClockDomain, ClockSignal
from litex.soc.integration.common import get_mem_data
from litex.soc.integration.soc_core import SoCCore

from cores.lighthouse import Lighthouse
from cores.myocontrol import MyoControl
from cores.timestamp import Timestamp
from soc.amaranth_core import AmaranthCore
from soc.docs import write_c_headers, write_register_docs

__all__ = ["RoboySoC", "REPO", "FIRMWARE_DIR", "SYS_CLK_HZ", "ROM_SIZE", "BOARD_ROM_SIZE",
           "add_firmware", "finish_build"]

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FIRMWARE_DIR = os.path.join(REPO, "software", "firmware")
SYS_CLK_HZ = 50_000_000          # every target: the cores' timing is defined at 50 MHz
ROM_SIZE = 0x10000               # firmware code; shrunk to the image size when initialised
# The DE10-Nano's: the board's MN with every core and the host port outgrew 64 KiB (65 536 +
# 804 bytes with the SDO gateway); its ROM is shrunk to the image anyway, so this is only the
# linker's limit (a 64 KiB image is 52 of the Cyclone V's 553 M10K blocks). The sims keep the
# full ROM_SIZE as memory (a firmware change is a new .init file, not a Verilator rebuild).
BOARD_ROM_SIZE = 0x20000
SRAM_SIZE = 0x8000               # firmware data, bss and stack
# CSR space: 32 banks (one per core) of CSR_PAGE_WORDS 32-bit words.  LiteX's default page is
# 512 words; MyoControl with 6 buses x 9 boards needs 617.
CSR_PAGE_WORDS = 1024
# LiteEth RX slots (2 KiB each): POWERLINK sends bursts of small frames (SoC, PReq, PRes of the
# other CNs, SoA) faster than a polling firmware drains two slots.
ETH_RX_SLOTS = 4


class RoboySoC(SoCCore):
    """SoCCore + firmware + cores.  ``out_dir`` is the build folder (Verilog of the cores).
    ``module_prefix`` goes before the Verilog module names of the Amaranth cores, so SoCs built
    separately can be instantiated side by side in one model (targets/plnet.py)."""

    def __init__(self, platform, out_dir, ident, module_prefix="", rom_size=ROM_SIZE, **kwargs):
        self.out_dir = out_dir
        self.module_prefix = module_prefix
        SoCCore.__init__(self, platform, SYS_CLK_HZ, ident=ident, cpu_type="vexriscv",
                         integrated_rom_size=rom_size, integrated_sram_size=SRAM_SIZE,
                         csr_paging=4 * CSR_PAGE_WORDS, csr_address_width=15, **kwargs)
        self.amaranth_cores = {}
        self.add_amaranth_core("timestamp", Timestamp(SYS_CLK_HZ))

    def add_amaranth_core(self, name, component, ios=None, regmap=None, overrides=None):
        regmap = regmap if regmap is not None else getattr(component, "regmap", None)
        if regmap is not None and regmap.csr_words > CSR_PAGE_WORDS:
            raise ValueError(f"{name}: {regmap.csr_words} CSR words exceed one CSR page "
                             f"({CSR_PAGE_WORDS} words): use fewer buses/boards/sensors")
        core = AmaranthCore(self.platform, component, name, os.path.join(self.out_dir, "amaranth"),
                            ios, regmap, module=self.module_prefix + name, overrides=overrides)
        setattr(self, name, core)
        self.amaranth_cores[name] = (component, core)
        return core

    def add_rmii_ethernet(self, pads, clock_pads=None):
        """LiteEth MAC on an RMII PHY whose 50 MHz reference is sys_clk (driven out on
        ``clock_pads.ref_clk`` if given), so PHY, MAC and the cores share one clock.

        Why a separate ``eth`` domain: with ``refclk_cd="sys"`` LiteEth's PHY renames its TX/RX
        parts' ``sys`` into ``eth_tx``/``eth_rx``, which also rewrites the shared sys clock
        signal its CRG drives those domains from: the result is ``eth_tx_clk = eth_tx_clk``, a
        MAC without a clock."""
        self.cd_eth = ClockDomain(reset_less=True)
        self.comb += self.cd_eth.clk.eq(ClockSignal("sys"))
        self.ethphy = LiteEthPHYRMII(clock_pads=clock_pads, pads=pads, refclk_cd="eth")
        self.add_ethernet(phy=self.ethphy, nrxslots=ETH_RX_SLOTS)

    def add_myocontrol(self, buses, boards_per_bus, bus_ios, overrides=None):
        """MyoControl with ``bus_ios(b)`` -> ``{"sck": sig, "mosi": sig, "miso": sig,
        "ss_n": sig}`` for each bus (board pads or the sim's virtual boards); ``overrides``
        as in :class:`AmaranthCore` (POWERLINK setpoints)."""
        comp = MyoControl(buses, boards_per_bus, clk_freq=SYS_CLK_HZ)
        ios = {}
        for b in range(buses):
            for k, sig in bus_ios(b).items():
                ios[f"spi{b}__{k}"] = sig
        return self.add_amaranth_core("myocontrol", comp, ios, overrides=overrides)

    def add_lighthouse(self, sensors, sensor_pins, uart_tx=None, esp=None):
        """Lighthouse decoders on ``sensor_pins`` (N bits), stamped with the timestamp core's
        counter; ``uart_tx`` / ``esp`` (pads with sck, mosi, cs_n) are the bridges' pins."""
        comp = Lighthouse(sensors, clk_hz=SYS_CLK_HZ)
        ios = {"sensors": sensor_pins, "timestamp": self.timestamp.ports["count"]}
        if uart_tx is not None:
            ios["uart_tx"] = uart_tx
        if esp is not None:
            ios.update({"esp_sck": esp.sck, "esp_mosi": esp.mosi, "esp_cs_n": esp.cs_n})
        return self.add_amaranth_core("lighthouse", comp, ios, regmap=comp.regs)

    @property
    def regmaps(self):
        return {name: core.regmap for name, (_, core) in self.amaranth_cores.items()
                if core.regmap is not None}

    def do_finalize(self):
        super().do_finalize()
        # After LiteX's builder may have wiped software/ and before the firmware compiles.
        write_c_headers(self.regmaps, os.path.join(self.out_dir, "software", "include"))

    # Called by LiteX's Builder after the software (BIOS + firmware package) is compiled.
    def init_mems(self, **kwargs):
        fw = os.path.join(self.out_dir, "software", "firmware", "firmware.bin")
        if not os.path.isfile(fw):
            raise FileNotFoundError(f"firmware image {fw} was not built")
        data = get_mem_data(fw, data_width=32, endianness=self.cpu.endianness)
        # auto_size shrinks the ROM to the image, so every firmware change is a gateware
        # change; a target can keep the full ROM to reuse its Verilator model instead
        self.init_rom("rom", contents=data, auto_size=getattr(self, "rom_auto_size", True))


def finish_build(soc, out_dir):
    """Steps after LiteX's builder: register docs (need csr.json addresses)."""
    return write_register_docs(soc.regmaps, out_dir)


def add_firmware(builder):
    """Register the firmware as a software package of the builder (compiled with the BIOS)."""
    builder.add_software_package("firmware", FIRMWARE_DIR)
