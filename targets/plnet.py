"""Cycle-accurate POWERLINK network: the MN SoC, N CN SoCs and a hub in ONE Verilator model.

Why one model: separate Vsim processes joined by TAP devices each run their own simulated
clock, so cycle time, jitter and PReq->PRes latency between them mean nothing.  Here every
node is clocked by the same sys_clk, so those figures are exact in 20 ns clock cycles.

Layout (all RMII at 50 MHz, as on the DE10-Nano's GPIO header)::

    MN SoC (VexRiscv, LiteEth on LiteEthPHYRMII)      console: uart_tcp on ``port``
      |                                               CN k console: uart_tcp on ``port + k``
    Hub (cores/powerlink/hub.py, class-2 repeater latency)
      |-- CN 1 .. CN N: Instance of the CN SoC (built once, Verilog module ``roboy_cn``, node
      |                 id from strap pins, the same firmware image)
      `-- tap port (never transmits) -> ``pcaptap`` sim module -> capture.pcap (ns timestamps)

    MN host port (soc/hostport.py: LiteEth UDP/IP, Etherbone, the motor service's mailbox):
    pads ``eth`` -> LiteX's ``ethernet`` sim module (a TAP) when run(host_tap=...) asks
    for it, inside a network namespace; without it the pads are idle (no frame ever comes).

The CN SoC is a separate LiteX build (its own CSR map and firmware); its Amaranth cores carry
a ``cn_`` module prefix so they cannot clash with the MN's.
"""
import json
import os
import shutil
import subprocess
import time

from litex.build.generic_platform import Pins, Subsignal
from litex.build.io import CRG
from litex.build.sim import SimPlatform
from litex.build.sim.config import SimConfig
from liteeth.phy.model import LiteEthPHYModel
from litex.soc.integration.builder import Builder
from migen import Instance, Record

import soc  # noqa: F401  (PATH setup)
from cores.myocontrol import regmap as myo_regmap
from cores.powerlink.hub import Hub
from soc.base import SYS_CLK_HZ, RoboySoC, add_firmware
from soc.hostport import SIM_PC_IP, add_host_port
from soc.powerlink import MN_SLOTS, RMII_LINK, add_cn, add_mn, add_node_strap
from soc.quiet import build_log
from sim.buildlock import locked_build
from sim.ccache import cached_compiles
from targets.sim import SIM_MODULES, add_virtual_myocontrol, compile_model, run_folder

__all__ = ["build", "run", "MAX_CNS", "HUB_DELAY"]

MAX_CNS = MN_SLOTS     # the MN engine's slots = the firmware MN's table
HUB_DELAY = 23         # clocks = 460 ns, a class-2 repeater
CN_MODULE = "roboy_cn"


def _serial(n):
    return ("serial", n,
            Subsignal("source_valid", Pins(1)), Subsignal("source_ready", Pins(1)),
            Subsignal("source_data", Pins(8)),
            Subsignal("sink_valid", Pins(1)), Subsignal("sink_ready", Pins(1)),
            Subsignal("sink_data", Pins(8)))


_RMII = [Subsignal("tx_en", Pins(1)), Subsignal("tx_data", Pins(2)),
         Subsignal("crs_dv", Pins(1)), Subsignal("rx_data", Pins(2))]


class _Platform(SimPlatform):
    # One clock for everything (RMII's 50 MHz is sys_clk): LiteEth's timing constraints have
    # no meaning for Verilator, and the sim toolchain does not implement them.
    def add_period_constraint(self, *args, **kwargs):
        pass

    def add_false_path_constraint(self, *args, **kwargs):
        pass


class CNSoC(RoboySoC):
    """One CN: VexRiscv + LiteEth on RMII pads + node-id strap pins (CSR ``plstrap_node``).

    ``assist``: the PRes auto-response (``pl_cn`` core) between LiteEth and the pads, with
    MyoControl on ``spi_buses`` x ``boards_per_bus`` virtual boards mapped to the 12 PDO
    motors in gateware (soc/powerlink.py); without it the firmware answers PReqs itself."""

    def __init__(self, out_dir, assist=True, spi_buses=2, boards_per_bus=6):
        io = [("sys_clk", 0, Pins(1)), ("sys_rst", 0, Pins(1)), _serial(0),
              ("rmii", 0, *_RMII), ("strap", 0, Pins(8))]
        platform = _Platform("SIM", io, name=CN_MODULE)
        self.crg = CRG(platform.request("sys_clk"))
        RoboySoC.__init__(self, platform, out_dir, ident="Roboy POWERLINK CN (plnet)",
                          uart_name="sim", module_prefix="cn_")
        self.rom_auto_size = False         # firmware changes need no Verilator rebuild
        add_node_strap(self, platform.request("strap"))
        pads = platform.request("rmii")
        motors = spi_buses * boards_per_bus
        if not assist:
            if motors:
                add_virtual_myocontrol(self, spi_buses, boards_per_bus)
            self.add_rmii_ethernet(pads)
            return
        myo = None
        if motors:
            myo = (myo_regmap(spi_buses, boards_per_bus), motors,   # field offsets only
                   lambda ov: add_virtual_myocontrol(self, spi_buses, boards_per_bus, ov))
        add_cn(self, pads, myo)


class NetSoC(RoboySoC):
    """The Verilator top: the MN SoC with the hub and ``n_cns`` CN instances inside."""

    def __init__(self, out_dir, n_cns, cn_sources, assist=True):
        io = [("sys_clk", 0, Pins(1)), ("sys_rst", 0, Pins(1))]
        io += [_serial(k) for k in range(n_cns + 1)]
        io += [("pltap", 0, Subsignal("crs_dv", Pins(1)), Subsignal("rxd", Pins(2)))]
        # the host port as a byte stream to LiteX's ethernet sim module (TAP); "eth" is the
        # pad name that module looks for
        io += [("eth", 0, *[Subsignal(f"{d}_{s}", Pins(8 if s == "data" else 1))
                                for d in ("source", "sink") for s in ("valid", "ready", "data")])]
        platform = _Platform("SIM", io)
        self.crg = CRG(platform.request("sys_clk"))
        RoboySoC.__init__(self, platform, out_dir, ident="Roboy POWERLINK MN (plnet)",
                          uart_name="sim")
        self.rom_auto_size = False
        ports = n_cns + 2                     # MN, CNs, tap
        links = [Record(RMII_LINK) for _ in range(ports)]
        hub_ios = {}
        for i, r in enumerate(links):
            hub_ios.update({f"port{i}__tx_en": r.tx_en, f"port{i}__txd": r.tx_data,
                            f"port{i}__crs_dv": r.crs_dv, f"port{i}__rxd": r.rx_data})
        self.add_amaranth_core("plhub", Hub(ports, delay=HUB_DELAY), ios=hub_ios)
        if assist:
            add_mn(self, links[0])    # the isochronous phase in gateware
        else:
            self.add_rmii_ethernet(links[0])
        for k in range(1, n_cns + 1):
            ser = platform.request("serial", k)
            lk = links[k]
            self.specials += Instance(
                CN_MODULE, name=f"cn{k}",
                i_sys_clk=self.crg.cd_sys.clk, i_sim_trace=0, i_strap=k,
                i_rmii_crs_dv=lk.crs_dv, i_rmii_rx_data=lk.rx_data,
                o_rmii_tx_en=lk.tx_en, o_rmii_tx_data=lk.tx_data,
                o_serial_source_valid=ser.source_valid, i_serial_source_ready=ser.source_ready,
                o_serial_source_data=ser.source_data,
                i_serial_sink_valid=ser.sink_valid, o_serial_sink_ready=ser.sink_ready,
                i_serial_sink_data=ser.sink_data)
        add_host_port(self, LiteEthPHYModel(platform.request("eth")), sim=True)
        tap = platform.request("pltap")
        self.comb += [links[-1].tx_en.eq(0), tap.crs_dv.eq(links[-1].crs_dv),
                      tap.rxd.eq(links[-1].rx_data)]
        for src in cn_sources:
            platform.add_source(src)


def _sim_config(n_cns, port, max_cycles, pcap, host_tap=None, host_ip=SIM_PC_IP):
    cfg = SimConfig()
    if host_tap:
        # LiteX's module creates (or opens) the TAP and gives it host_ip: root, so only in a
        # network namespace the caller made (NETWORK RULE, sim/powerlink/netns.py)
        cfg.add_module("ethernet", "eth", args={"interface": host_tap, "ip": host_ip})
    cfg.add_clocker("sys_clk", freq_hz=SYS_CLK_HZ)
    for k in range(n_cns + 1):
        cfg.add_module("uart_tcp", ("serial", k), args={"port": str(port + k)})
    cfg.add_module("simctl", [], args={"max_cycles": str(max_cycles)})
    cfg.add_module("pcaptap", "pltap", args={"file": pcap, "clk_hz": str(SYS_CLK_HZ)})
    return cfg


def _build_cn(out_dir, assist, log, verbose):
    """Builds the CN SoC (Verilog + firmware); returns its Verilog sources and .init files."""
    cn_dir = os.path.join(out_dir, "cn")
    with build_log(os.path.join(cn_dir, "build.log"), verbose):
        cn = CNSoC(cn_dir, assist=assist)
        builder = Builder(cn, output_dir=cn_dir, compile_gateware=False,
                          csr_json=os.path.join(cn_dir, "csr.json"))
        add_firmware(builder)
        builder.build(build_name=CN_MODULE, run=False)
    gw = os.path.join(cn_dir, "gateware")
    sources = [os.path.join(gw, f"{CN_MODULE}.v")]
    sources += [path for path, *_ in cn.platform.sources
                if os.path.basename(path) != "VexRiscv.v"]      # the MN adds the same CPU
    inits = [os.path.join(gw, n) for n in os.listdir(gw) if n.endswith(".init")]
    return sources, inits


@locked_build
@cached_compiles
def build(out_dir, n_cns=5, assist=True, port=2400, max_cycles=0, log=print, verbose=False,
          trace=False):
    """Generate the CN and MN SoCs, compile their firmware and the one Verilator model.
    ``assist``: CN PRes auto-response + MN SoC timer in gateware (else firmware only);
    ``trace``: VCD tracing compiled in (sim_trace is tied low, so nothing is dumped unless
    the harness is changed; off by default: it doubles the compile time)."""
    if not isinstance(n_cns, int) or not 1 <= n_cns <= MAX_CNS:
        raise ValueError(f"plnet n_cns must be an integer in 1..{MAX_CNS}, not {n_cns!r}")
    t0 = time.time()
    out_dir = os.path.abspath(out_dir)
    os.makedirs(out_dir, exist_ok=True)
    log(f"[plnet] CN SoC: elaborating and compiling its firmware ({out_dir}/cn)")
    cn_sources, cn_inits = _build_cn(out_dir, assist, log, verbose)
    log(f"[plnet] MN SoC with a hub and {n_cns} CN instances ({out_dir})")
    mods = os.path.join(out_dir, "sim_modules")
    shutil.rmtree(mods, ignore_errors=True)
    shutil.copytree(SIM_MODULES, mods)
    with build_log(os.path.join(out_dir, "build.log"), verbose):
        net = NetSoC(out_dir, n_cns, cn_sources, assist=assist)
        builder = Builder(net, output_dir=out_dir, compile_gateware=False,
                          csr_json=os.path.join(out_dir, "csr.json"))
        add_firmware(builder)
        builder.build(sim_config=_sim_config(n_cns, port, max_cycles, "capture.pcap"),
                      run=False, extra_mods=sorted(os.listdir(SIM_MODULES)),
                      extra_mods_path=mods, opt_level="O3", interactive=False,
                      jobs=os.cpu_count())   # LiteX's default `make -j` starts every file at once
    gw = os.path.join(out_dir, "gateware")
    for path in cn_inits:              # $readmemh paths are relative to Vsim's directory
        shutil.copy(path, gw)
    with open(os.path.join(out_dir, "roboy_build.json"), "w") as f:
        json.dump({"target": "plnet", "n_cns": n_cns, "assist": assist}, f)
    compile_model(gw, log, "[plnet]", f"{n_cns + 1} SoCs; a few minutes",
                  sub_builds=[os.path.join(out_dir, "cn")],   # the CN SoC's Verilog too
                  trace=trace)
    log(f"[plnet] build done in {time.time() - t0:.1f} s")
    return net


def run(out_dir, port=2400, max_cycles=0, pcap="capture.pcap", netns=None, host_tap=None,
        host_ip=SIM_PC_IP, workdir=None, **popen):
    """Start the model of a previous build (no network device is used: everything is inside
    the model; consoles on 127.0.0.1:port (MN) and port+k (CN k)). Returns the Popen.
    ``netns``: run it in that network namespace (ip netns exec); ``host_tap``: the MN's host
    port on that TAP (address ``host_ip``), which needs ``netns``; ``workdir``: run in that
    private folder (targets/sim.py run_folder; a relative ``pcap`` is written there)."""
    if host_tap and not netns:
        raise ValueError("plnet.run: host_tap needs netns (TAPs only inside a namespace)")
    out_dir = os.path.abspath(out_dir)
    gw = os.path.join(out_dir, "gateware")
    vsim = os.path.join(gw, "obj_dir", "Vsim")
    if not os.path.exists(vsim):
        raise FileNotFoundError(f"no plnet model at {vsim}: build it first")
    with open(os.path.join(out_dir, "roboy_build.json")) as f:
        n_cns = json.load(f)["n_cns"]
    cwd = run_folder(gw, workdir, _sim_config(n_cns, port, max_cycles, pcap, host_tap,
                                              host_ip).get_json())
    cmd = (["ip", "netns", "exec", netns] if netns else []) + [vsim]
    return subprocess.Popen(cmd, cwd=cwd, **popen)
