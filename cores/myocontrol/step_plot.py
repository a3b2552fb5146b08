"""Closed-loop position step 0 -> 9000 ticks on the virtual board, with and without D (thesis
Fig 4.1), simulated in Verilator (15 M cycles per run: too long for the Amaranth simulator).

    python -m cores.myocontrol.step_plot --out build/step.png

builds ``build/myocontrol_step/`` (generated Verilog + a small C++ harness), runs MyoControl
(1 bus, 1 board, 5 MHz SPI, fixed 100 Hz cycle) against ``MyoBoard(THESIS_PLANT)`` and prints
rise time, overshoot, secondary undershoot and 2 % settling time per gain set.
"""
import argparse
import os
import shutil
import subprocess

from amaranth.back import verilog
from amaranth.hdl import Module, Elaboratable, Signal, Value, signed
from amaranth.lib import wiring

from .core import MyoControl
from .model import MyoBoardBus, THESIS_PLANT

__all__ = ["StepBench", "build", "run", "metrics", "GAINS"]

CLK = 50_000_000
CONTROL_HZ = 100
SETPOINT = 9000
#: (label, kp, kd) in 1/256 units: P only shows the secondary oscillation, D removes it
GAINS = [("P (kp=0.75)", 192, 0), ("PD (kp=0.75, kd=0.375)", 192, 96)]

HARNESS = r"""
#include "Vstepbench.h"
#include "verilated.h"
#include <cstdio>
#include <cstdlib>
int main(int argc, char **argv) {
    if (argc != 6) { fprintf(stderr, "usage: kp kd sp cycles every\n"); return 2; }
    Vstepbench top;
    top.kp = atoi(argv[1]); top.kd = atoi(argv[2]); top.sp = atoi(argv[3]);
    long cycles = atol(argv[4]), every = atol(argv[5]);
    top.rst = 1;
    for (int i = 0; i < 4; i++) { top.clk = 0; top.eval(); top.clk = 1; top.eval(); }
    top.rst = 0;
    for (long c = 0; c < cycles; c++) {
        top.clk = 0; top.eval(); top.clk = 1; top.eval();
        if (c % every == 0) printf("%ld %d %d\n", c, (int)top.position, (int)(short)top.pwm);
    }
    return 0;
}
"""


class StepBench(Elaboratable):
    """MyoControl(1, 1) + one virtual board; CSRs at reset except the step experiment's."""

    def __init__(self, plant=THESIS_PLANT):
        self.mc = MyoControl(1, 1)
        self.bb = MyoBoardBus(1, plant)
        self.kp = Signal(16)
        self.kd = Signal(16)
        self.sp = Signal(32)
        self.position = Signal(signed(32))
        self.pwm = Signal(signed(16))

    def elaborate(self, platform):
        m = Module()
        m.submodules.mc, m.submodules.bb = self.mc, self.bb
        wiring.connect(m, self.mc.spi0, self.bb.bus)
        for r in self.mc.regmap:
            if r.access == "rw":
                m.d.comb += Value.cast(getattr(self.mc.csr, r.name)).eq(r.reset)
        csr = self.mc.csr
        m.d.comb += [
            csr.ctrl0.mode.eq(0), csr.ctrl0.enable.eq(1),
            csr.gain_pi0.kp.eq(self.kp), csr.gain_dff0.kd.eq(self.kd),
            Value.cast(csr.setpoint0).eq(self.sp),
            Value.cast(csr.cycle_period).eq(CLK // CONTROL_HZ),
            self.position.eq(self.bb.position0), self.pwm.eq(self.bb.pwm0),
        ]
        return m

    def ports(self):
        return [self.kp, self.kd, self.sp, self.position, self.pwm]


def build(build_dir="build/myocontrol_step"):
    """Generate Verilog + harness and compile with Verilator; returns the binary's path."""
    os.makedirs(build_dir, exist_ok=True)
    bench = StepBench()
    with open(os.path.join(build_dir, "stepbench.v"), "w") as f:
        f.write(verilog.convert(bench, name="stepbench", ports=bench.ports()))
    with open(os.path.join(build_dir, "main.cpp"), "w") as f:
        f.write(HARNESS)
    subprocess.run(["verilator", "--cc", "--exe", "--build", "-O2", "-Wno-fatal", "-Wno-WIDTH",
                    "-Wno-CASEINCOMPLETE", "--top-module", "stepbench", "stepbench.v", "main.cpp",
                    "-j", "2", "-MAKEFLAGS", "-s"],
                   cwd=build_dir, check=True, capture_output=True)
    return os.path.join(build_dir, "obj_dir", "Vstepbench")


def run(binary, kp, kd, seconds=0.3, sample_us=100):
    """[(t_s, position, pwm)] sampled every sample_us."""
    every = CLK * sample_us // 1_000_000
    out = subprocess.run([binary, str(kp), str(kd), str(SETPOINT), str(int(seconds * CLK)),
                          str(every)], check=True, capture_output=True, text=True).stdout
    return [(int(c) / CLK, int(p), int(w)) for c, p, w in (l.split() for l in out.splitlines())]


def metrics(trace, sp=SETPOINT, band=0.02):
    """rise (first time >= sp, s), overshoot (fraction), undershoot after the first peak
    (fraction of sp below target), settling time into +/- band (s)."""
    t = [x[0] for x in trace]
    p = [x[1] for x in trace]
    i_rise = next((i for i, v in enumerate(p) if v >= sp), None)
    i_peak = max(range(len(p)), key=lambda i: p[i])
    under = max(0, sp - min(p[i_peak:])) / sp
    last_out = max((i for i, v in enumerate(p) if abs(v - sp) > band * sp), default=-1)
    return {"rise_s": t[i_rise] if i_rise is not None else None,
            "overshoot": max(0, p[i_peak] - sp) / sp, "undershoot": under,
            "settle_s": t[last_out + 1] if last_out + 1 < len(t) else None}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="build/step.png", help="plot file (PNG)")
    ap.add_argument("--build-dir", default="build/myocontrol_step")
    ap.add_argument("--seconds", type=float, default=0.3)
    args = ap.parse_args(argv)
    if shutil.which("verilator") is None:
        raise SystemExit("verilator not found")
    binary = build(args.build_dir)
    runs = []
    for label, kp, kd in GAINS:
        tr = run(binary, kp, kd, args.seconds)
        mt = metrics(tr)
        runs.append((label, tr, mt))
        print(f"{label}: rise {mt['rise_s'] * 1e3:.1f} ms, overshoot {mt['overshoot'] * 100:.1f} %, "
              f"undershoot after peak {mt['undershoot'] * 100:.2f} %, "
              f"settled (2 %) {mt['settle_s'] * 1e3:.1f} ms" if mt["rise_s"] and mt["settle_s"]
              else f"{label}: {mt}")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for label, tr, _ in runs:
        ax.plot([x[0] * 1e3 for x in tr], [x[1] for x in tr], label=label)
    ax.axhline(SETPOINT, color="gray", lw=0.8, ls="--")
    ax.set_xlabel("time [ms]")
    ax.set_ylabel("position [encoder ticks]")
    ax.set_title("MyoControl position step 0 -> 9000 ticks, 100 Hz control, virtual board")
    ax.legend()
    ax.grid(alpha=0.3)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    fig.savefig(args.out, dpi=120, bbox_inches="tight")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
