"""Verilator model of :class:`cores.powerlink.network.PLNetwork` with a small C++ harness.

Why Verilator: the Amaranth simulator runs the 5-CN network at ~4,600 clocks/s on this
machine (measured: ``python -m sim.powerlink.vsim --speed``), i.e. ~4.3 s per simulated
400 us cycle; the bench searches the shortest cycle over dozens of runs, and the network
tests want 10-20 cycles per scenario.  The same gateware (``amaranth.back.verilog``) runs in
Verilator at ~1,000x that rate.  Unit tests of the single cores stay in the Amaranth simulator.

The harness reads a schedule of input changes (``<clock> <port> <lo> <width> <value>``:
bits ``lo..lo+width-1`` of input ``port`` from clock ``<clock>`` on), runs the clock and writes::

    F <start> <port> <hex>        every frame at the hub's inputs (bytes after the SFD, FCS
                                  included; ``start`` = clock of the first preamble di-bit)
    S <clock> <name>=<hex> ...    all outputs at every SoC start (``soc_stb``) and at the end
    C <clock> <stb> <hex>         ``cn_setpoints`` whenever a ``cn_stb`` bit is high

Inputs pass one flop (as through a LiteX CSR), so a change at clock c is seen by the gateware
from c+1.  Builds are cached under ``build/powerlink_rt/<hash of Verilog + harness>/``.
"""
import os
import subprocess
import tempfile

from amaranth.hdl import ClockDomain, Elaboratable, Module, Signal, Value
from amaranth.back import verilog
from amaranth.lib import wiring

from cores.powerlink.network import PLNetwork
from cores.powerlink.tap import Frame
from sim.harness import power_on_reset, verilate

__all__ = ["build", "run", "Model"]


_HARNESS = r"""
#include "Vplnet.h"
#include "verilated.h"
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <cstdint>
#include <vector>
#include <string>

struct Cmd { uint64_t c; std::string port; unsigned lo, w; uint64_t v; };

template <class T> static void setw(T &x, unsigned lo, unsigned w, uint64_t v) {
    for (unsigned i = 0; i < w; i++) {
        unsigned b = lo + i;
        uint32_t m = 1u << (b % 32);
        if ((v >> i) & 1) x[b / 32] |= m; else x[b / 32] &= ~m;
    }
}
template <class T> static void setn(T &x, unsigned lo, unsigned w, uint64_t v) {
    uint64_t m = (w >= 64 ? ~0ULL : ((1ULL << w) - 1)) << lo;
    x = (T)(((uint64_t)x & ~m) | ((v << lo) & m));
}
template <class T> static void hexw(FILE *f, const T &x, int words) {
    for (int i = words - 1; i >= 0; i--) fprintf(f, "%08x", (unsigned)x[i]);
}

static Vplnet *top;

static void apply(const Cmd &k) {
    const char *p = k.port.c_str();
SETTERS
    else { fprintf(stderr, "unknown input %s\n", p); exit(2); }
}

static void snapshot(FILE *fo, uint64_t c) {
    fprintf(fo, "S %llu", (unsigned long long)c);
SNAP
    fprintf(fo, "\n");
}

int main(int argc, char **argv) {
    if (argc < 4) { fprintf(stderr, "usage: schedule cycles out\n"); return 2; }
    Verilated::commandArgs(argc, argv);
    std::vector<Cmd> cmds;
    FILE *fs = fopen(argv[1], "r");
    if (!fs) { perror(argv[1]); return 2; }
    char port[128]; unsigned long long c, v; unsigned lo, w;
    while (fscanf(fs, "%llu %127s %u %u %llu", &c, port, &lo, &w, &v) == 5)
        cmds.push_back({c, port, lo, w, v});
    fclose(fs);
    uint64_t cycles = strtoull(argv[2], 0, 10);
    FILE *fo = fopen(argv[3], "w");
    top = new Vplnet;
INITS
    top->clk = 0; top->eval();
    const int NP = NPORTS;
    std::vector<uint8_t> bits[NPORTS];
    uint64_t start[NPORTS];
    int on[NPORTS] = {0};
    size_t k = 0;
    for (uint64_t t = 0; t < cycles; t++) {
        while (k < cmds.size() && cmds[k].c <= t) apply(cmds[k++]);
        top->clk = 1; top->eval();
        uint64_t en = top->tap_en, txd = top->tap_txd;
        for (int p = 0; p < NP; p++) {
            int e = (en >> p) & 1;
            if (e) {
                if (!on[p]) { on[p] = 1; start[p] = t; bits[p].clear(); }
                bits[p].push_back((txd >> (2 * p)) & 3);
            } else if (on[p]) {
                on[p] = 0;
                unsigned hunt = 0; size_t i = 0;
                while (i < bits[p].size()) {
                    hunt = (hunt >> 2) | (bits[p][i++] << 6);
                    if (hunt == 0xD5) break;
                }
                fprintf(fo, "F %llu %d %zu ", (unsigned long long)start[p], p, bits[p].size());
                for (; i + 3 < bits[p].size(); i += 4)
                    fprintf(fo, "%02x", bits[p][i] | bits[p][i+1] << 2 | bits[p][i+2] << 4 |
                            bits[p][i+3] << 6);
                fprintf(fo, "\n");
            }
        }
        if (top->soc_stb) snapshot(fo, t);
        if (top->cn_stb) {
            fprintf(fo, "C %llu %u ", (unsigned long long)t, (unsigned)top->cn_stb);
            CNSP
            fprintf(fo, "\n");
        }
        top->clk = 0; top->eval();
    }
    snapshot(fo, cycles);
    fclose(fo);
    delete top;
    return 0;
}
"""


class _SimTop(Elaboratable):
    """The harness' view of a PLNetwork: flat ports, inputs through one flop, power-on reset
    from inside (a reset input would make Verilator re-evaluate every flop on every eval)."""

    def __init__(self, dut):
        self.dut = dut
        self.cd = ClockDomain("sync")
        self.ports = {"clk": self.cd.clk}
        self.inputs, self.outputs = {}, {}
        for path, member, value in dut.signature.flatten(dut):
            name = "__".join(str(x) for x in path)
            v = Value.cast(value)
            sig = Signal(len(v), name=name, init=v.init if isinstance(v, Signal) else 0)
            self.ports[name] = sig
            (self.inputs if member.flow == wiring.In else self.outputs)[name] = (sig, value)

    def elaborate(self, platform):
        m = Module()
        m.domains.sync = cd = self.cd
        power_on_reset(m, cd)
        m.submodules.dut = self.dut
        for name, (sig, value) in self.inputs.items():
            flop = Signal(len(sig), init=sig.init, name=f"{name}_q")
            m.d.sync += flop.eq(sig)
            m.d.comb += Value.cast(value).eq(flop)
        for name, (sig, value) in self.outputs.items():
            m.d.comb += sig.eq(value)
        return m


def _ctype_wide(width):
    return width > 64


def _harness(top):
    setters, snap, inits = [], [], []
    first = True
    for name, (sig, _) in top.inputs.items():
        fn = "setw" if _ctype_wide(len(sig)) else "setn"
        setters.append(f'    {"if" if first else "else if"} (!strcmp(p, "{name}")) '
                       f'{fn}(top->{name}, k.lo, k.w, k.v);')
        first = False
        init = sig.init
        for lo in range(0, len(sig), 32):
            w = min(32, len(sig) - lo)
            inits.append(f"    {fn}(top->{name}, {lo}, {w}, {(init >> lo) & (2**w - 1)}ULL);")
    for name, (sig, _) in top.outputs.items():
        if name.startswith("tap_"):
            continue
        if _ctype_wide(len(sig)):
            snap.append(f'    fprintf(fo, " {name}="); hexw(fo, top->{name}, '
                        f'{(len(sig) + 31) // 32});')
        else:
            snap.append(f'    fprintf(fo, " {name}=%llx", (unsigned long long)top->{name});')
    cnsp = f"hexw(fo, top->cn_setpoints, {(len(top.outputs['cn_setpoints'][0]) + 31) // 32});"
    return (_HARNESS.replace("SETTERS", "\n".join(setters)).replace("SNAP", "\n".join(snap))
            .replace("INITS", "\n".join(inits)).replace("NPORTS", str(top.dut.n + 1))
            .replace("CNSP", cnsp))


class Model:
    """A built model: ``exe`` and the network's port widths (``inputs``/``outputs``)."""

    def __init__(self, exe, top):
        self.exe = exe
        self.n = top.dut.n
        self.inputs = {k: len(s) for k, (s, _) in top.inputs.items()}
        self.outputs = {k: len(s) for k, (s, _) in top.outputs.items()}


def build(n_cns=5, hub_delay=23, log=None):
    """Build (or reuse) the model of ``PLNetwork(n_cns, hub_delay)``; returns a Model."""
    dut = PLNetwork(n_cns, hub_delay)
    top = _SimTop(dut)
    v = verilog.convert(top, name="plnet", ports=list(top.ports.values()), emit_src=False)
    cpp = _harness(top)
    exe = verilate("powerlink_rt", "plnet", v, cpp, log)
    return Model(exe, top)


class Result:
    """Parsed harness output: ``frames`` (list of :class:`~.tap.Frame`), ``snaps`` (list of
    (clock, {output: int})), ``cn_stb`` (list of (clock, stb bits, cn_setpoints int)),
    ``final`` (the last snapshot's dict)."""

    def __init__(self, frames, snaps, stbs):
        self.frames, self.snaps, self.cn_stb = frames, snaps, stbs
        self.final = snaps[-1][1]


def run(model, cycles, schedule=()):
    """Run ``model`` for ``cycles`` clocks; ``schedule`` = iterable of
    ``(clock, port, value)`` or ``(clock, port, value, lo, width)``."""
    lines = []
    for item in schedule:
        c, port, value = item[:3]
        lo, w = item[3:5] if len(item) > 3 else (0, model.inputs[port])
        if port not in model.inputs:
            raise ValueError(f"no input {port!r} (inputs: {sorted(model.inputs)})")
        while w > 0:       # the harness takes at most 64 bits per line
            ww = min(w, 64)
            lines.append((c, port, lo, ww, value & (2**ww - 1)))
            value >>= ww
            lo += ww
            w -= ww
    lines.sort(key=lambda x: x[0])
    with tempfile.TemporaryDirectory() as tmp:
        sp, op = os.path.join(tmp, "s.txt"), os.path.join(tmp, "o.txt")
        with open(sp, "w") as f:
            for c, port, lo, w, v in lines:
                f.write(f"{c} {port} {lo} {w} {v}\n")
        subprocess.run([str(model.exe), sp, str(cycles), op], check=True)
        frames, snaps, stbs = [], [], []
        with open(op) as f:
            for line in f:
                p = line.split()
                if p[0] == "F":
                    frames.append(Frame(int(p[1]), int(p[2]),
                                        bytes.fromhex(p[4]) if len(p) > 4 else b"", int(p[3])))
                elif p[0] == "S":
                    snaps.append((int(p[1]), {k: int(v, 16) for k, v in
                                              (x.split("=") for x in p[2:])}))
                elif p[0] == "C":
                    stbs.append((int(p[1]), int(p[2]), int(p[3], 16)))
    return Result(frames, snaps, stbs)


def _speed():
    import time
    from amaranth.sim import Simulator
    res = {}
    for n in (5,):
        dut = PLNetwork(n)
        clocks = 10000

        async def tb(ctx):
            t0 = time.time()
            await ctx.tick().repeat(clocks)
            res["pysim"] = clocks / (time.time() - t0)
        sim = Simulator(dut)
        sim.add_clock(20e-9)
        sim.add_testbench(tb)
        sim.run()
        model = build(n)
        t0 = time.time()
        run(model, 400000)
        res["verilator"] = 400000 / (time.time() - t0)
        print(f"cns={n}: amaranth.sim {res['pysim']:.0f} clocks/s, "
              f"verilator {res['verilator']:.0f} clocks/s (incl. process start and output)")


if __name__ == "__main__":
    import sys
    if "--speed" in sys.argv:
        _speed()


# --- decoding helpers for results (layouts from .pdo, so offsets are not written twice) ---

def _s(v, w):
    return v - (1 << w) if v >> (w - 1) & 1 else v


def setpoint_cmds(clock, cn, motors):
    """Schedule items writing CN slot ``cn``'s 12 (setpoint, mode) pairs at ``clock``."""
    from cores.powerlink.pdo import Setpoints
    base = cn * Setpoints.size
    out = []
    for k, (sp, mode) in enumerate(motors):
        lo = base + k * Setpoints.elem_shape.size
        out.append((clock, "setpoints", (sp & 0xFFFFFFFF) | (mode & 0xFF) << 32, lo, 40))
    return out


def unpack_setpoints(value, cn):
    """12 (setpoint, mode) of CN slot ``cn`` from a ``setpoints``/``cn_setpoints`` integer."""
    from cores.powerlink.pdo import Setpoints
    v = value >> (cn * Setpoints.size)
    e = Setpoints.elem_shape.size
    return [(_s(v >> (k * e) & 0xFFFFFFFF, 32), v >> (k * e + 32) & 0xFF)
            for k in range(Setpoints.length)]


def unpack_feedback(value, cn):
    """12 (position, velocity, displacement, current, status) of slot ``cn``."""
    from cores.powerlink.pdo import Feedback
    v = value >> (cn * Feedback.size)
    e = Feedback.elem_shape.size
    out = []
    for k in range(Feedback.length):
        x = v >> (k * e)
        out.append((_s(x & 0xFFFFFFFF, 32), _s(x >> 32 & 0xFFFF, 16), _s(x >> 48 & 0xFFFF, 16),
                    _s(x >> 64 & 0xFFFF, 16), x >> 80 & 0xFFFF))
    return out


def element(value, i, width=16):
    """Element ``i`` of an ArrayLayout(unsigned(width), n) output."""
    return value >> (i * width) & ((1 << width) - 1)


def split_cycles(frames):
    """Frames grouped per cycle: a list of lists, each starting with a SoC (mtyp 1)."""
    cycles = []
    for f in frames:
        if len(f.data) > 14 and f.data[14] == 0x01:
            cycles.append([])
        if cycles:
            cycles[-1].append(f)
    return cycles
