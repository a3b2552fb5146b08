"""Small helpers for Amaranth-simulator tests of MyoControl (CSR access, pin traces)."""
from amaranth.sim import Simulator

CLK = 20e-9  # 50 MHz


def _port(dut, name):
    return getattr(dut.csr, name), dut.regmap[name]


def csr_set(ctx, dut, name, value=None, **fields):
    """Set an rw register: an int (single-field register) or fields by name; signed ints ok."""
    port, reg = _port(dut, name)
    widths = {f.name: f.width for f in reg.fields}
    if value is not None:
        if reg.plain:
            ctx.set(port, value & ((1 << reg.width) - 1))
            return
        (fname,) = widths
        fields = {fname: value}
    cur = {f.name: ctx.get(getattr(port, f.name)) for f in reg.fields}
    for k, v in fields.items():
        cur[k] = v & ((1 << widths[k]) - 1)
    ctx.set(port, cur)


async def csr_write(ctx, dut, name, value=None, **fields):
    """csr_set + one-cycle strobe (like a CPU write)."""
    csr_set(ctx, dut, name, value, **fields)
    stb = getattr(dut.csr, f"{name}_stb", None)
    if stb is not None:
        ctx.set(stb, 1)
        await ctx.tick()
        ctx.set(stb, 0)


def csr_get(ctx, dut, name, field=None, signed=False):
    port, reg = _port(dut, name)
    if reg.plain:
        v, w = ctx.get(port), reg.width
    else:
        if field is None:
            (f,) = reg.fields
        else:
            (f,) = [x for x in reg.fields if x.name == field]
        v, w = ctx.get(getattr(port, f.name)), f.width
    if signed and v & (1 << (w - 1)):
        v -= 1 << w
    return v


def run(dut, testbench, vcd=None, extra=()):
    sim = Simulator(dut)
    sim.add_clock(CLK)
    sim.add_testbench(testbench)
    for p in extra:
        sim.add_process(p)
    if vcd:
        with sim.write_vcd(vcd):
            sim.run()
    else:
        sim.run()


class Trace:
    """Per-cycle samples of one bus's pins: list of (cycle, ss_n, sck, mosi)."""

    def __init__(self):
        self.s = []

    def words(self, n_ss):
        """Decode mode-1 words: [(slave, mosi_word, t_ss_fall, t_ss_rise)] from the samples,
        sampling MOSI at falling SCK edges (as the slave does)."""
        out, cur, prev = [], None, None
        for t, ss, sck, mosi in self.s:
            if prev is not None:
                pss, psck = prev
                low = [i for i in range(n_ss) if not (ss >> i) & 1]
                if pss == (1 << n_ss) - 1 and low:
                    cur = {"slave": low[0], "bits": [], "fall": t, "n_low": len(low)}
                if cur is not None and psck and not sck:
                    cur["bits"].append(mosi)
                if cur is not None and ss == (1 << n_ss) - 1 and pss != ss:
                    w = 0
                    for b in cur["bits"]:
                        w = (w << 1) | b
                    out.append((cur["slave"], w, cur["fall"], t, len(cur["bits"]), cur["n_low"]))
                    cur = None
            prev = (ss, sck)
        return out
