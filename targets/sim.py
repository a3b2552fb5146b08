"""Verilator target: the RoboySoC without board I/O, UART on a loopback TCP port.

Build (LiteX writes Verilog + C++ harness, Verilator compiles it) and run are separate steps:
LiteX's own run script needs sudo and its build script always wipes obj_dir, so this module
compiles only when the generated sources changed (hash stamp) and runs obj_dir/Vsim itself.
Memory contents (.init files: BIOS, firmware) are read by Vsim at start, so a firmware change
never needs a Verilator rebuild.
"""
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import time

from litex.build.generic_platform import Pins, Subsignal
from migen import Signal
from litex.build.sim import SimPlatform
from litex.gen import LiteXModule
from litex.soc.interconnect.csr import CSRStorage

from cores.myocontrol.model import THESIS_PLANT, MyoBoardBus
from litex.build.sim.config import SimConfig
from litex.build.io import CRG
from litex.soc.integration.builder import Builder
from liteeth.phy.model import LiteEthPHYModel

import soc  # noqa: F401  (PATH setup)
from soc.base import REPO
from soc.quiet import build_log
from sim.buildlock import locked_build
from sim.ccache import cached_compiles
from soc.base import ETH_RX_SLOTS, REPO, SYS_CLK_HZ, RoboySoC, add_firmware, finish_build

__all__ = ["SimRoboySoC", "build", "run", "gateware_dir"]

_io = [
    ("sys_clk", 0, Pins(1)),
    ("sys_rst", 0, Pins(1)),
    ("serial", 0,
        Subsignal("source_valid", Pins(1)), Subsignal("source_ready", Pins(1)),
        Subsignal("source_data", Pins(8)),
        Subsignal("sink_valid", Pins(1)), Subsignal("sink_ready", Pins(1)),
        Subsignal("sink_data", Pins(8))),
    # Ethernet as a byte stream to LiteX's "ethernet" sim module (a TAP device on the host).
    ("eth_clocks", 0, Subsignal("tx", Pins(1)), Subsignal("rx", Pins(1))),
    ("eth", 0,
        Subsignal("source_valid", Pins(1)), Subsignal("source_ready", Pins(1)),
        Subsignal("source_data", Pins(8)),
        Subsignal("sink_valid", Pins(1)), Subsignal("sink_ready", Pins(1)),
        Subsignal("sink_data", Pins(8))),
]

SIM_MODULES = os.path.join(REPO, "sim", "modules")


class SimRoboySoC(RoboySoC):
    """The sim SoC.

    ``spi_buses`` x ``boards_per_bus``: MyoControl wired to virtual MyoRobotics boards
    (gateware models: SPI slave + BLDC/gearbox/spring plant, cores/myocontrol/model.py).
    The CSR ``simboards_plugged`` (one bit per board, bus-major) unplugs boards, so absent-
    board handling can be exercised from the firmware.
    ``ethernet``: a LiteEth MAC on LiteEth's PHY model (frames to/from a host TAP device).
    """

    def __init__(self, out_dir, ethernet=False, spi_buses=1, boards_per_bus=2, sensors=0):
        io = list(_io)
        if sensors:
            # Driven by the lhplayer sim module from a pulse schedule (virtual lighthouses).
            io.append(("lighthouse", 0, Subsignal("sensors", Pins(sensors))))
            # The bridges' pins, read by the espudp (virtual ESP8266) and uartpin (OOTX UART
            # to TCP) sim modules when a run asks for them (run(esp_port=, ootx_port=)).
            io.append(("lh_esp", 0, Subsignal("sck", Pins(1)), Subsignal("mosi", Pins(1)),
                       Subsignal("cs_n", Pins(1))))
            io.append(("lh_uart", 0, Subsignal("tx", Pins(1))))
        platform = SimPlatform("SIM", io)
        self.crg = CRG(platform.request("sys_clk"))
        RoboySoC.__init__(self, platform, out_dir, ident="Roboy SoC (Verilator sim)",
                          uart_name="sim")
        # The full ROM (soc/base.py ROM_SIZE): a firmware change is then only a new .init file
        # (loaded at start, not hashed), not a Verilator rebuild (~5 min each before).
        self.rom_auto_size = False
        if spi_buses:
            add_virtual_myocontrol(self, spi_buses, boards_per_bus)
        if sensors:
            self.add_lighthouse(sensors, platform.request("lighthouse").sensors,
                                uart_tx=platform.request("lh_uart").tx,
                                esp=platform.request("lh_esp"))
        if ethernet:
            self.ethphy = LiteEthPHYModel(platform.request("eth"))
            self.add_ethernet(phy=self.ethphy, nrxslots=ETH_RX_SLOTS)


def add_virtual_myocontrol(soc, spi_buses, boards_per_bus, overrides=None):
    """MyoControl on ``spi_buses`` x ``boards_per_bus`` virtual MyoRobotics boards (gateware
    models: SPI slave + BLDC/gearbox/spring plant, cores/myocontrol/model.py), with the CSR
    ``simboards_plugged`` (one bit per board, bus-major) to unplug boards."""
    n = spi_buses * boards_per_bus
    soc.simboards = LiteXModule()
    soc.simboards.plugged = CSRStorage(n, reset=(1 << n) - 1, description=
                                       "virtual boards plugged in (bit b*N+i)")
    buses = []
    for b in range(spi_buses):
        sig = {k: Signal(w, name=f"myo{b}_{k}") for k, w in
               (("sck", 1), ("mosi", 1), ("miso", 1), ("ss_n", boards_per_bus))}
        buses.append(sig)
        soc.add_amaranth_core(f"myoboards{b}", MyoBoardBus(boards_per_bus, THESIS_PLANT,
                                                           first_id=b * boards_per_bus),
                              ios={"bus__sck": sig["sck"], "bus__mosi": sig["mosi"],
                                   "bus__miso": sig["miso"], "bus__ss_n": sig["ss_n"],
                                   "plugged": soc.simboards.plugged.storage[
                                       b * boards_per_bus:(b + 1) * boards_per_bus]})
    return soc.add_myocontrol(spi_buses, boards_per_bus, lambda b: buses[b], overrides)


def gateware_dir(out_dir):
    return os.path.join(out_dir, "gateware")


LH_SCHEDULE = "lighthouse.lhps"   # in the gateware folder, the sim's working directory
# Default TAP of an Ethernet build (LiteX's defaults); multi-node runs pass their own.
TAP, TAP_IP = "tap0", "192.168.1.100"


def _sim_config(uart_port, max_cycles, tap=None, tap_ip=None, sensors=0, lh_schedule=None,
                lh_loop=True, esp_port=None, ootx_port=None):
    cfg = SimConfig()
    cfg.add_clocker("sys_clk", freq_hz=SYS_CLK_HZ)
    cfg.add_module("uart_tcp", "serial", args={"port": str(uart_port)})
    cfg.add_module("simctl", [], args={"max_cycles": str(max_cycles)})
    if sensors:
        cfg.add_module("lhplayer", "lighthouse", args={"file": lh_schedule or LH_SCHEDULE,
                                                       "loop": "1" if lh_loop else "0"})
        if esp_port:     # ESP8266 bridge transfers -> UDP datagrams to 127.0.0.1:esp_port
            cfg.add_module("espudp", "lh_esp", args={"port": str(esp_port),
                                                     "clk_hz": str(int(SYS_CLK_HZ))})
        if ootx_port:    # OOTX UART bridge -> TCP server on 127.0.0.1:ootx_port
            cfg.add_module("uartpin", "lh_uart", args={"port": str(ootx_port), "baud": "115200",
                                                       "clk_hz": str(int(SYS_CLK_HZ))})
    if tap is not None:
        # LiteX's ethernet module opens (creating if needed) the TAP `tap` and gives it
        # `tap_ip`: needs root, so run it only inside a network namespace (see README).
        cfg.add_module("ethernet", "eth", args={"interface": tap, "ip": tap_ip})
    return cfg


def _features(out_dir):
    path = os.path.join(out_dir, "roboy_build.json")
    if not os.path.exists(path):
        return {}
    with open(path) as f:
        return json.load(f)


# LiteX stamps the generation time and the git commit of the working directory (this
# project's, not LiteX's) into comments: neither is a source change, and hashing the commit
# rebuilt every model after every commit.
_STAMP = re.compile(rb"^//.*(Date|Auto-Generated by LiteX on|LiteX sha1).*$", re.M)


def _source_hash(gw, sub_builds=(), extra=""):
    """Hash of everything the Verilator model is compiled from (not the runtime .init files):
    the gateware folder ``gw`` and its build's ``amaranth`` folder, the sim modules, and the
    same two folders of each build folder in ``sub_builds`` (plnet's CN SoC)."""
    h = hashlib.sha256(extra.encode())
    files, walked = [], [SIM_MODULES]
    for g in [gw] + [os.path.join(b, "gateware") for b in sub_builds]:
        files += [os.path.join(g, n) for n in os.listdir(g)
                  if n.endswith((".v", ".cpp", ".h", ".mak")) and not n.startswith("build_")]
        walked.append(os.path.join(os.path.dirname(g), "amaranth"))
    for d in walked:
        for root, _, names in os.walk(d):
            files += [os.path.join(root, n) for n in names]
    for path in sorted(files):
        with open(path, "rb") as f:
            # LiteX stamps the generation time into comments: not a source change.
            h.update(path.encode() + _STAMP.sub(b"", f.read()))
    return h.hexdigest()


# The project's own Verilator glue for LiteX's sim loop (tracing only when compiled in).
VERIL_CPP = os.path.join(REPO, "sim", "verilator", "veril.cpp")


# C++ optimisation of the model's fast path: Verilator's verilated.mk puts OPT_FAST (-Os) last
# on the compile line, so it overrides LiteX's -O3. -O2: 23 % more cycles/s than -Os for 6 %
# more compile time in the same `make bench` run (docs/simulation.md).
OPT_FAST = "-O2"
# The model's slow path (constructors, initial/settle evaluation: run once) at -O1 instead of
# the -O3 it inherits from LiteX's CFLAGS, and no debug info (LiteX adds -ggdb) for either:
# the generated code is the same, its C++ compile 19 % cheaper (docs/simulation.md). A build
# for gdb or `perf annotate` can drop the -g0 here.
OPT_SLOW = "-O1"
NO_DEBUG = "-g0"


def _make_overrides(trace, opt_fast=None):
    """Variables added to LiteX's sim Makefile call (build_sim.sh): our glue instead of LiteX's
    veril.cpp, and ``--no-trace`` after LiteX's hard-wired ``--trace`` (its INC_DIR comes after
    it on the verilator line) unless ``trace``. Measured in docs/simulation.md: tracing compiled
    in doubles the C++ compile time and costs ~25 % of the run time even with no VCD written.
    ``opt_fast``: the fast path's C++ optimisation flag (default OPT_FAST)."""
    over = [f'SRCS_SIM_CPP="sim_init.cpp {VERIL_CPP}"',
            f'OPT_FAST="{opt_fast or OPT_FAST} {NO_DEBUG}"', f'OPT_SLOW="{OPT_SLOW} {NO_DEBUG}"']
    if not trace:
        over.append("INC_DIR=--no-trace")
    return " ".join(over)


def compile_model(gw, log, tag, duration, sub_builds=(), trace=False, opt_fast=None):
    """Compiles the Verilator model in gateware folder ``gw`` unless obj_dir/Vsim was built
    from the same sources and options (hash stamp, see _source_hash); ``tag``/``duration`` are
    for the progress line; ``trace``: VCD tracing compiled in (dumped while sim_trace is high)."""
    stamp = os.path.join(gw, "obj_dir", ".roboy-src-hash")
    overrides = _make_overrides(trace, opt_fast)
    digest = _source_hash(gw, sub_builds, extra=overrides + open(VERIL_CPP).read())
    if os.path.exists(os.path.join(gw, "obj_dir", "Vsim")) and os.path.exists(stamp) \
            and open(stamp).read() == digest:
        log(f"{tag} Verilator model up to date, reusing obj_dir/Vsim")
        return
    log(f"{tag} compiling the Verilator model ({duration}{', tracing in' if trace else ''})")
    script = open(os.path.join(gw, "build_sim.sh")).read()
    script = re.sub(r"^(make .*)$", lambda m: f"{m.group(1)} {overrides}", script, flags=re.M)
    r = subprocess.run(["bash", "-c", script], cwd=gw, capture_output=True, text=True)
    if r.returncode != 0:
        sys.stderr.write(r.stdout[-4000:] + r.stderr[-4000:])
        raise RuntimeError(f"Verilator build failed (see {gw}/build_sim.sh)")
    with open(stamp, "w") as f:
        f.write(digest)


def lighthouse_scene(sensors, duration_s=0.5):
    """(schedule, truth): the virtual lighthouse pair's light for ``sensors`` sensors
    (sim/lighthouse/vlh.py demo scene: two stations, a slowly turning object); deterministic."""
    from sim.lighthouse.vlh import demo_scene, generate
    return generate(demo_scene(sensors), duration_s, clk_hz=SYS_CLK_HZ)


def write_lighthouse_scene(out_dir, sensors, duration_s=0.5):
    """lighthouse_scene() written into the build, where lhplayer plays it in a loop."""
    schedule, truth = lighthouse_scene(sensors, duration_s)
    os.makedirs(gateware_dir(out_dir), exist_ok=True)
    schedule.save(os.path.join(gateware_dir(out_dir), LH_SCHEDULE))
    return schedule, truth


@locked_build
@cached_compiles
def build(out_dir, uart_port=2345, max_cycles=0, log=print, opt_level="O3", verbose=False,
          ethernet=False, spi_buses=1, boards_per_bus=2, sensors=0, trace=False, opt_fast=None):
    """Generate the SoC, compile BIOS + firmware, and (if sources changed) the Verilator model
    (``trace``: VCD tracing compiled in, see compile_model)."""
    t0 = time.time()
    out_dir = os.path.abspath(out_dir)
    log(f"[sim] elaborating SoC, compiling BIOS libraries and firmware into {out_dir} "
        f"(picolibc takes ~20 s the first time; log: {out_dir}/build.log)")
    # Our C sim modules are copied into the build tree: LiteX writes variables.mak beside them.
    mods = os.path.join(out_dir, "sim_modules")
    shutil.rmtree(mods, ignore_errors=True)
    shutil.copytree(SIM_MODULES, mods)
    with build_log(os.path.join(out_dir, "build.log"), verbose):
        soc = SimRoboySoC(out_dir, ethernet=ethernet, spi_buses=spi_buses,
                          boards_per_bus=boards_per_bus, sensors=sensors)
        builder = Builder(soc, output_dir=out_dir, compile_gateware=False,
                          csr_json=os.path.join(out_dir, "csr.json"),
                          csr_csv=os.path.join(out_dir, "csr.csv"))
        add_firmware(builder)
        builder.build(sim_config=_sim_config(uart_port, max_cycles,
                                             tap=TAP if ethernet else None, tap_ip=TAP_IP,
                                             sensors=sensors),
                      run=False,
                      extra_mods=sorted(os.listdir(SIM_MODULES)), extra_mods_path=mods,
                      opt_level=opt_level, interactive=False,
                      jobs=os.cpu_count())   # LiteX's default `make -j` starts every file at once
    finish_build(soc, out_dir)
    if sensors:
        log(f"[sim] writing the virtual lighthouse scene for {sensors} sensors")
        write_lighthouse_scene(out_dir, sensors)
    with open(os.path.join(out_dir, "roboy_build.json"), "w") as f:
        json.dump({"target": "sim", "ethernet": ethernet, "spi_buses": spi_buses,
                   "boards_per_bus": boards_per_bus, "sensors": sensors}, f)
    gw = gateware_dir(out_dir)
    compile_model(gw, log, "[sim]", "~1 min", trace=trace, opt_fast=opt_fast)
    log(f"[sim] build done in {time.time() - t0:.1f} s")
    return soc


def run_folder(gw, workdir, config_json):
    """The folder a model runs in, with ``config_json`` as its sim_config.js: the gateware
    folder ``gw`` itself (``workdir`` None) or ``workdir``, a private view of it (a symlink per
    entry, its own sim_config.js). Why: Vsim reads sim_config.js and the memories' .init files
    from its working directory and writes its outputs (captures, VCDs) there, so two runs of one
    build at the same time (the two processes of `make test`, a bench beside it) each need
    their own."""
    if workdir is not None:
        os.makedirs(workdir, exist_ok=True)
        for n in os.listdir(gw):
            if n != "sim_config.js" and not os.path.lexists(os.path.join(workdir, n)):
                os.symlink(os.path.join(gw, n), os.path.join(workdir, n))
    folder = gw if workdir is None else workdir
    with open(os.path.join(folder, "sim_config.js"), "w") as f:
        f.write(config_json)
    return folder


def run(out_dir, uart_port=2345, max_cycles=0, tap=TAP, tap_ip=TAP_IP, lh=None, workdir=None,
        **popen):
    """Start obj_dir/Vsim of a previous build; returns the Popen (caller owns it). ``lh``:
    lighthouse options of _sim_config (lh_schedule path relative to the run's folder or
    absolute, lh_loop, esp_port, ootx_port); ``workdir``: run in that private folder (see
    run_folder) instead of the gateware folder.

    A build with Ethernet opens TAP ``tap`` with address ``tap_ip``: call this only inside a
    network namespace of the caller's own (e.g. ``ip netns exec NS``, or the process's
    namespace after ``unshare``), never in the machine's own."""
    gw = os.path.abspath(gateware_dir(out_dir))
    vsim = os.path.join(gw, "obj_dir", "Vsim")
    if not os.path.exists(vsim):
        raise FileNotFoundError(f"no Verilator model at {vsim}: run `python -m soc sim` first")
    feat = _features(out_dir)
    cfg = _sim_config(uart_port, max_cycles, tap=tap if feat.get("ethernet") else None,
                      tap_ip=tap_ip, sensors=feat.get("sensors", 0), **(lh or {}))
    return subprocess.Popen([vsim], cwd=run_folder(gw, workdir, cfg.get_json()), **popen)
