"""SoC benchmarks: sim build time (cold), boot to prompt, simulated cycles per second,
DE10-Nano resources.  Prints `BENCH <name> <value> <unit>` lines."""
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from soc.base import REPO  # noqa: E402
from soc.console import SimConsole  # noqa: E402
from targets import sim  # noqa: E402

SIM_CYCLES = 10_000_000


def bench(name, value, unit):
    print(f"BENCH {name} {value} {unit}", flush=True)


def quiet(*a, **k):
    pass


# The `make sim` SoC (MyoControl 1 x 2 virtual boards, 4 lighthouse sensors) and the bare SoC.
CONFIGS = {"demo": dict(spi_buses=1, boards_per_bus=2, sensors=4),
           "bare": dict(spi_buses=0, sensors=0)}


def _sfx(tag):
    return "" if tag == "demo" else f"[{tag}]"


def sim_figures(tag, cfg, port):
    cold = tempfile.mkdtemp(prefix=f"roboy-bench-sim-{tag}-")
    try:
        t0 = time.time()
        sim.build(cold, log=quiet, **cfg)         # includes picolibc, BIOS libs, Verilator
        bench(f"sim.build_s{_sfx(tag)}", f"{time.time() - t0:.1f}", "s")

        t0 = time.time()
        with SimConsole(cold, port=port):
            bench(f"sim.boot_to_prompt_s{_sfx(tag)}", f"{time.time() - t0:.2f}", "s")

        # Free-running (firmware idling at its prompt) until simctl stops the model.
        p = sim.run(cold, uart_port=port + 1, max_cycles=SIM_CYCLES, stdout=subprocess.PIPE,
                    stderr=subprocess.STDOUT, text=True)
        out, _ = p.communicate(timeout=1200)
        m = re.search(r"\[simctl\] cycles=(\d+) wall_s=([\d.]+)", out)
        if not m:
            sys.exit(f"simctl line missing from the sim output:\n{out[-2000:]}")
        rate = int(m.group(1)) / float(m.group(2))
        bench(f"sim.cycles_per_s{_sfx(tag)}", f"{rate:.0f}", "cycles/s")
        bench(f"sim.realtime_ratio{_sfx(tag)}", f"{rate / 50e6:.4f}", "ratio_to_50MHz")
    finally:
        shutil.rmtree(cold, ignore_errors=True)


def main():
    for i, (tag, cfg) in enumerate(CONFIGS.items()):
        sim_figures(tag, cfg, 23456 + 2 * i)

    from soc.estimate import estimate
    from soc.pins import plan_pins
    from targets import de10nano
    out = os.path.join(REPO, "build", "bench-de10nano")
    # The default DE10-Nano build: MyoControl 1 x 6, 16 lighthouse sensors.
    de10nano.build(out, plan_pins(spi_buses=1, boards_per_bus=6, sensors=16), run_quartus=False,
                   log=quiet)
    c = estimate(os.path.join(out, "gateware"), de10nano.BUILD_NAME, log=quiet)
    bench("de10nano.luts", c["luts"], "LUT_cells")
    bench("de10nano.ffs", c["ffs"], "FFs")
    bench("de10nano.m10k", c["m10k"], "M10K")
    bench("de10nano.dsp", c["dsp"], "DSP")


if __name__ == "__main__":
    main()
