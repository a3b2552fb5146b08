"""Verilator model of :class:`cores.lighthouse.Lighthouse` with a small C++ harness, for
replays of seconds of light (hundreds of millions of cycles, ~MHz instead of ~kHz in the
Amaranth simulator).

The harness reads a pulse schedule (:mod:`.schedule` text format) and drives the sensor pins
from it, counts ``timestamp`` = cycle, pops the hit FIFO like a CPU (at most one pop per
``pop_gap`` >= 3 cycles) and writes text records::

    HIT <cycle> <word> <ts>        a hit read from the FIFO (word as a decimal u32)
    TX <cycle> <level>             every edge of uart_tx (a test decodes it at 115200 baud)
    SPI <cycle> <hex bytes>        bytes of one ESP transfer (MOSI sampled on SCK rising edges
                                   while CS is low), only with spi=True
    REG <name> <value>             every read-only register after the last cycle

Builds are cached under ``build/lighthouse/<hash of Verilog + harness>/``.
"""
import os
import subprocess
import tempfile

from amaranth import *
from amaranth.back import verilog

from cores.lighthouse import Lighthouse
from sim.harness import power_on_reset, verilate

__all__ = ["build", "run", "verilog_of"]


_HARNESS = r"""
#include "Vlighthouse.h"
#include "verilated.h"
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <cstdint>
#include <vector>
#include <algorithm>

struct Edge { uint64_t c; int s; int lvl; };

int main(int argc, char **argv) {
    if (argc < 7) { fprintf(stderr, "usage: sched cycles ctrl pop_gap spi out\n"); return 2; }
    Verilated::commandArgs(argc, argv);
    FILE *fs = fopen(argv[1], "r");
    if (!fs) { perror(argv[1]); return 2; }
    uint64_t cycles = strtoull(argv[2], 0, 10);
    unsigned ctrl = strtoul(argv[3], 0, 10);
    unsigned pop_gap = strtoul(argv[4], 0, 10);
    int spi = atoi(argv[5]);
    FILE *fo = fopen(argv[6], "w");
    std::vector<Edge> ev;
    char line[256];
    while (fgets(line, sizeof line, fs)) {
        if (line[0] == '#') continue;
        unsigned long long st, ln; int s;
        if (sscanf(line, "%llu %d %llu", &st, &s, &ln) != 3) continue;
        ev.push_back({st, s, 1}); ev.push_back({st + ln, s, 0});
    }
    std::stable_sort(ev.begin(), ev.end(), [](const Edge &a, const Edge &b) {
        return a.c < b.c || (a.c == b.c && a.lvl < b.lvl); });
    Vlighthouse *top = new Vlighthouse;
    top->csr___05Fctrl = ctrl;
    top->clk = 0; top->eval(); top->clk = 1; top->eval();   // internal power-on reset
    uint64_t mask = 0; size_t k = 0;
    unsigned since_pop = 1000; int last_tx = 1, last_sck = 0, last_cs = 1;
    std::vector<uint8_t> spi_bytes; unsigned spi_bit = 0, spi_cur = 0;
    for (uint64_t c = 0; c < cycles; c++) {
        while (k < ev.size() && ev[k].c <= c) {
            if (ev[k].lvl) mask |= 1ULL << ev[k].s; else mask &= ~(1ULL << ev[k].s);
            k++;
        }
        top->sensors = mask;
        top->csr___05Fhit_pop_stb = 0;
        if (since_pop >= pop_gap && (top->csr___05Fhit_level >> HIT_LEVEL_BITS) & 1) {
            fprintf(fo, "HIT %llu %u %llu\n", (unsigned long long)c,
                    (unsigned)top->csr___05Fhit_word, (unsigned long long)top->csr___05Fhit_ts);
            top->csr___05Fhit_pop_stb = 1;
            since_pop = 0;
        } else since_pop++;
        top->clk = 0; top->eval();
        top->clk = 1; top->eval();
        if (top->uart_tx != last_tx) { last_tx = top->uart_tx; fprintf(fo, "TX %llu %d\n", (unsigned long long)c, last_tx); }
        if (spi) {
            if (!top->esp_cs_n && top->esp_sck && !last_sck) {
                spi_cur = (spi_cur << 1) | top->esp_mosi;
                if (++spi_bit == 8) { spi_bytes.push_back(spi_cur & 0xff); spi_bit = 0; spi_cur = 0; }
            }
            if (top->esp_cs_n && !last_cs) {
                fprintf(fo, "SPI %llu ", (unsigned long long)c);
                for (uint8_t b : spi_bytes) fprintf(fo, "%02x", b);
                fprintf(fo, " %u\n", spi_bit);
                spi_bytes.clear(); spi_bit = 0; spi_cur = 0;
            }
            last_sck = top->esp_sck; last_cs = top->esp_cs_n;
        }
    }
REGDUMP
    fclose(fo);
    top->final();
    delete top;
    return 0;
}
"""


class _SimTop(Elaboratable):
    """The harness' view: the SoC's cycle counter is inside (so the C++ model's inputs
    rarely change: Verilator re-evaluates input-driven logic on every eval), and the CSR
    inputs pass one flop, as in the LiteX CSR bank."""

    def __init__(self, dut):
        self.dut = dut
        self.cd = ClockDomain("sync")
        self.ports = {"clk": self.cd.clk, "sensors": Signal(len(dut.sensors), name="sensors"),
                      "csr__ctrl": Signal(len(dut.csr.ctrl.as_value()), name="csr__ctrl"),
                      "csr__hit_pop_stb": Signal(name="csr__hit_pop_stb")}
        for name, _, value in dut.signature.flatten(dut):
            path = "__".join(str(x) for x in name)
            if path not in self.ports and path not in ("timestamp", "csr__hit_pop"):
                self.ports[path] = Signal(len(Value.cast(value)), name=path)

    def elaborate(self, platform):
        m = Module()
        m.domains.sync = cd = self.cd
        power_on_reset(m, cd)
        m.submodules.dut = dut = self.dut
        ts = Signal(64)
        m.d.sync += ts.eq(ts + 1)
        m.d.comb += dut.timestamp.eq(ts)
        m.d.comb += dut.sensors.eq(self.ports["sensors"])
        m.d.sync += [dut.csr.ctrl.eq(self.ports["csr__ctrl"]),
                     dut.csr.hit_pop_stb.eq(self.ports["csr__hit_pop_stb"])]
        for name, _, value in dut.signature.flatten(dut):
            path = "__".join(str(x) for x in name)
            if path in ("clk", "sensors", "csr__ctrl", "csr__hit_pop_stb", "timestamp", "csr__hit_pop"):
                continue
            m.d.comb += self.ports[path].eq(value)
        return m


def verilog_of(**kw):
    dut = Lighthouse(**kw)
    top = _SimTop(dut)
    return dut, verilog.convert(top, name="lighthouse", ports=list(top.ports.values()),
                                emit_src=False)


def _harness(dut):
    dump = []
    for r in dut.regs:
        if r.access == "ro":
            dump.append(f'    fprintf(fo, "REG {r.name} %llu\\n", '
                        f'(unsigned long long)top->csr___05F{r.name});')
    level_bits = dut.regs["hit_level"].fields[0].width
    return (_HARNESS.replace("REGDUMP", "\n".join(dump))
            .replace("HIT_LEVEL_BITS", str(level_bits)))


def build(**kw):
    """Build (or reuse) the model of ``Lighthouse(**kw)``; returns (binary path, dut)."""
    if kw.get("sensors", 32) > 64:
        raise ValueError("the harness drives at most 64 sensor lines")
    dut, v = verilog_of(**kw)
    cpp = _harness(dut)
    exe = verilate("lighthouse", "lighthouse", v, cpp)
    return exe, dut


def run(exe, schedule, cycles=None, ctrl=None, pop_gap=3, spi=False):
    """Run a model on a :class:`PulseSchedule`; returns dict(hits, tx, spi, regs)."""
    if ctrl is None:
        ctrl = 1 | (1 << 11) | (1 << 12)          # ootx_any, uart_enable, esp_enable
    with tempfile.TemporaryDirectory() as tmp:
        sp, op = os.path.join(tmp, "s.txt"), os.path.join(tmp, "o.txt")
        schedule.save(sp)
        subprocess.run([str(exe), sp, str(cycles or schedule.cycles), str(ctrl), str(pop_gap),
                        str(int(spi)), op], check=True)
        hits, tx, spis, regs = [], [], [], {}
        for line in open(op):
            p = line.split()
            if p[0] == "HIT":
                hits.append((int(p[1]), int(p[2]), int(p[3])))
            elif p[0] == "TX":
                tx.append((int(p[1]), int(p[2])))
            elif p[0] == "SPI":
                spis.append((int(p[1]), bytes.fromhex(p[2]), int(p[3])))
            elif p[0] == "REG":
                regs[p[1]] = int(p[2])
    return {"hits": hits, "tx": tx, "spi": spis, "regs": regs}
