"""SoC benchmarks: sim build time (cold), boot to prompt, simulated cycles per second,
DE10-Nano resources.  Prints `BENCH <name> <value> <unit>` lines; a case that fails prints
`BENCH-FAIL <case>: <reason>` on stderr and the next case runs (exit status 1 at the end).

--smoke: boot and cycles/s of the sim model the test suite builds anyway (build/test-sim,
built here with the same options if missing) with a short cycle limit, no cold builds and no
DE10-Nano estimate; lines are tagged [smoke] (their figures are not the full bench's)."""
import argparse
import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from soc.base import REPO  # noqa: E402
from soc.console import SimConsole  # noqa: E402
from sim import ccache  # noqa: E402
from targets import sim  # noqa: E402

SIM_CYCLES = 10_000_000
SMOKE_CYCLES = 1_000_000           # 20 ms of SoC time, ~1 s of Verilator time
SMOKE_OUT = os.path.join(REPO, "build", "test-sim")    # tests/soc/conftest.py SIM_OUT


def bench(name, value, unit):
    print(f"BENCH {name} {value} {unit}", flush=True)


def quiet(*a, **k):
    pass


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# The `make sim` SoC (MyoControl 1 x 2 virtual boards, 8 lighthouse sensors) and the bare SoC;
# the full one also with the fast path at Verilator's own -Os instead of the project's -O2 (the
# flag choice of issue 14, kept measured in the same run: docs/simulation.md).
FULL = dict(spi_buses=1, boards_per_bus=2, sensors=8)
CONFIGS = {"config=full": FULL, "config=full,opt_fast=-Os": dict(FULL, opt_fast="-Os"),
           "config=bare": dict(spi_buses=0, sensors=0)}


def _sfx(tag):
    return f"[{tag}]"


class CaseFailed(Exception):
    """A bench case that did not produce its figure (the message says why)."""


def boot_and_rate(out, tag, cycles):
    """Boot to the firmware prompt, then free-run ``cycles`` cycles until simctl stops it."""
    t0 = time.time()
    with SimConsole(out, port=free_port()):
        bench(f"sim.boot_to_prompt_s{tag}", f"{time.time() - t0:.2f}", "s")
    runs = tempfile.TemporaryDirectory(prefix="bench-soc-")   # the build may be running elsewhere
    p = sim.run(out, uart_port=free_port(), max_cycles=cycles, workdir=runs.name,
                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        out_text, _ = p.communicate(timeout=1200)
    except subprocess.TimeoutExpired:
        p.kill()
        p.communicate()
        raise CaseFailed(f"{cycles} cycles did not finish in 1200 s")
    finally:
        runs.cleanup()
    m = re.search(r"\[simctl\] cycles=(\d+) wall_s=([\d.]+)", out_text)
    if not m:
        raise CaseFailed(f"no simctl line in the sim output: {out_text[-300:]!r}")
    rate = int(m.group(1)) / max(float(m.group(2)), 1e-6)
    bench(f"sim.cycles_per_s{tag}", f"{rate:.0f}", "cycles/s")
    bench(f"sim.realtime_ratio{tag}", f"{rate / 50e6:.4f}", "ratio_to_50MHz")


def sim_figures(tag, cfg, repeat=False):
    """Cold build (an empty ccache: what a clean clone's first build costs), boot, cycles/s;
    ``repeat``: then the same build into a second folder with that cache filled (what each
    further build of a `make test` costs: sim.build_s[...,ccache=warm])."""
    cold = tempfile.mkdtemp(prefix=f"roboy-bench-sim-{tag}-")
    try:
        with ccache.empty_cache():
            t0 = time.time()
            sim.build(cold, log=quiet, **cfg)         # includes picolibc, BIOS libs, Verilator
            bench(f"sim.build_s{_sfx(tag)}", f"{time.time() - t0:.1f}", "s")
            if repeat and ccache.enabled():
                again = os.path.join(cold, "again")
                t0 = time.time()
                sim.build(again, log=quiet, **cfg)
                bench(f"sim.build_s{_sfx(tag + ',ccache=warm')}", f"{time.time() - t0:.1f}", "s")
            boot_and_rate(cold, _sfx(tag), SIM_CYCLES)
    finally:
        shutil.rmtree(cold, ignore_errors=True)


def smoke_figures():
    if not os.path.exists(os.path.join(SMOKE_OUT, "gateware", "obj_dir", "Vsim")):
        sim.build(SMOKE_OUT, log=quiet, **FULL)
    boot_and_rate(SMOKE_OUT, "[smoke]", SMOKE_CYCLES)


def de10nano_figures():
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


def run_cases(cases):
    """Run ``(name, fn)`` cases; a failure is one BENCH-FAIL line and the next case runs.
    Returns the number of failed cases."""
    failed = 0
    for name, fn in cases:
        try:
            fn()
        except Exception as e:        # any failure of a case is reported, never a traceback
            failed += 1
            reason = " ".join(str(e).split()) or type(e).__name__
            print(f"BENCH-FAIL {name}: {type(e).__name__}: {reason[:300]}", file=sys.stderr,
                  flush=True)
    return failed


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--smoke", action="store_true",
                   help=f"boot + {SMOKE_CYCLES} cycles of the test suite's sim model only "
                        f"(well under a minute once it is built)")
    args = p.parse_args(argv)
    if args.smoke:
        cases = [("sim[smoke]", smoke_figures)]
    else:
        cases = [(f"sim[{tag}]",
                  lambda tag=tag, cfg=cfg: sim_figures(tag, cfg, repeat=tag == "config=full"))
                 for tag, cfg in CONFIGS.items()] + [("de10nano", de10nano_figures)]
    try:
        failed = run_cases(cases)
    except KeyboardInterrupt:
        sys.exit("BENCH-FAIL interrupted")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
