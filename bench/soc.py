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

SIM_CYCLES = 20_000_000


def bench(name, value, unit):
    print(f"BENCH {name} {value} {unit}", flush=True)


def quiet(*a, **k):
    pass


def main():
    cold = tempfile.mkdtemp(prefix="roboy-bench-sim-")
    try:
        t0 = time.time()
        sim.build(cold, log=quiet)                # includes picolibc, BIOS libs, Verilator
        bench("sim.build_s", f"{time.time() - t0:.1f}", "s")

        t0 = time.time()
        with SimConsole(cold, port=23456):
            bench("sim.boot_to_prompt_s", f"{time.time() - t0:.2f}", "s")

        # Free-running (firmware idling at its prompt) until simctl stops the model.
        p = sim.run(cold, uart_port=23457, max_cycles=SIM_CYCLES, stdout=subprocess.PIPE,
                    stderr=subprocess.STDOUT, text=True)
        out, _ = p.communicate(timeout=600)
        m = re.search(r"\[simctl\] cycles=(\d+) wall_s=([\d.]+)", out)
        if not m:
            sys.exit(f"simctl line missing from the sim output:\n{out[-2000:]}")
        bench("sim.cycles_per_s", f"{int(m.group(1)) / float(m.group(2)):.0f}", "cycles/s")
        bench("sim.realtime_ratio", f"{int(m.group(1)) / float(m.group(2)) / 50e6:.4f}",
              "ratio_to_50MHz")
    finally:
        shutil.rmtree(cold, ignore_errors=True)

    from soc.estimate import estimate
    from soc.pins import plan_pins
    from targets import de10nano
    out = os.path.join(REPO, "build", "bench-de10nano")
    de10nano.build(out, plan_pins(), run_quartus=False, log=quiet)
    c = estimate(os.path.join(out, "gateware"), de10nano.BUILD_NAME, log=quiet)
    bench("de10nano.luts", c["luts"], "LUT_cells")
    bench("de10nano.ffs", c["ffs"], "FFs")
    bench("de10nano.m10k", c["m10k"], "M10K")
    bench("de10nano.dsp", c["dsp"], "DSP")


if __name__ == "__main__":
    main()
