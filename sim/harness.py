"""One build step for the small Verilator models of single cores (sim/lighthouse/verilator.py,
sim/powerlink/vsim.py): Amaranth's Verilog + a C++ harness, compiled once per content.

Why a content hash: the models are rebuilt only when the gateware or the harness changes, so
tests and benches reuse a build from the ignored ``build/`` folder (also on CI's machine)."""
import hashlib
import subprocess
from pathlib import Path

from amaranth.hdl import Signal

from sim import ccache
from sim.buildlock import build_lock

__all__ = ["ROOT", "verilate", "power_on_reset"]

ROOT = Path(__file__).resolve().parents[1]


def verilate(kind, top, v, cpp, log=None):
    """Compile ``v`` (Verilog of module ``top``) with the harness ``cpp`` into
    ``build/<kind>/<hash>/obj_dir/V<top>`` unless that binary exists; returns its path."""
    key = hashlib.sha256((v + cpp).encode()).hexdigest()[:16]
    d = ROOT / "build" / kind / key
    exe = d / "obj_dir" / f"V{top}"
    if exe.exists():
        return exe
    with build_lock(d):
        return exe if exe.exists() else _compile(d, exe, top, v, cpp, log)


def _compile(d, exe, top, v, cpp, log):
    if log:
        log(f"verilator: building {d}")
    d.mkdir(parents=True, exist_ok=True)
    (d / f"{top}.v").write_text(v)
    (d / "harness.cpp").write_text(cpp)
    r = subprocess.run(["verilator", "--cc", "--exe", "--build", "-O3", "-j", "2",
                        "-Wno-WIDTH", "-Wno-CASEINCOMPLETE", "-Wno-fatal",
                        "--x-assign", "fast", "--x-initial", "fast",
                        "--top-module", top, f"{top}.v", "harness.cpp",
                        "-MAKEFLAGS", "OPT_FAST=-O2 OPT_SLOW=-O1", "-o", f"V{top}"],
                       cwd=d, capture_output=True, text=True, env=ccache.env(d))
    if r.returncode:
        raise RuntimeError(f"verilator failed building {d} (exit {r.returncode}):\n"
                           f"{r.stderr[-3000:]}")
    return exe


def power_on_reset(m, cd):
    """Reset domain ``cd`` for the first clock from inside the model: a reset *input* would
    make Verilator re-evaluate every flop's next-state logic in its input region on every
    eval."""
    por = Signal(init=1, reset_less=True)
    m.d.sync += por.eq(0)
    m.d.comb += cd.rst.eq(por)
