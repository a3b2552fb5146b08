"""POWERLINK benchmark: prints ``BENCH <name> <value> <unit>`` lines.

Functional figures of the multi-process setup (an MN and N CNs as separate Verilator models on
a bridge in a private network namespace, sim/powerlink/netns.py), not real-time ones: each
model runs at its own pace (~50-100x slower than real time with 3 models on 2 cores), so the
times below are the MN's simulated time from its own timer; issue 8 is the cycle-accurate model.

- powerlink.boot_to_operational_ms[cns=N,cycle_us=C]: `pl mn` to every CN OPERATIONAL (MN sim
  time)
- powerlink.pres_latency_us[cns=N]: mean PReq -> PRes latency seen by the MN (firmware CN)
- powerlink.sdo_write_cycles[cns=N,cycle_us=C]: MN cycles per expedited SDO write (median of
  SDO_WRITES writes of 0x1C14 to CN 1 in OPERATIONAL, as `pl sdo` counts them)
- powerlink.cycle_us[cns=N,multiprocess]: the shortest cycle (of those tried that the cycle
  budget allows) that ran CYCLES cycles with no PRes timeout and no overrun
- powerlink.wall_s_per_cycle[...]: wall-clock seconds per cycle at that cycle time

A case that fails prints ``BENCH-FAIL <case>: <reason>`` on stderr and the bench goes on (exit
status 1 at the end); a cycle that is not stable just ends the search for that CN count.
Needs root (namespace, TAPs). Usage: .venv/bin/python bench/powerlink.py [--cns 2] [--smoke]
"""
import argparse
import os
import re
import statistics
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from sim.powerlink.netns import PlNet  # noqa: E402
from targets import sim  # noqa: E402

BUILD = os.path.join(ROOT, "build", "pl-sim")    # the tests' build (tests/powerlink/conftest.py)
CYCLES = 40
SDO_WRITES = 5


class CaseFailed(Exception):
    """One bench case did not give its figure (the reason is the message)."""


def bench(name, value, unit):
    print(f"BENCH {name} {value:.4g} {unit}", flush=True)


def bench_fail(case, reason):
    print(f"BENCH-FAIL {case}: {reason}", file=sys.stderr, flush=True)


def kv(text):
    return {k: v for k, v in re.findall(r"(\w+)=(\S+)", text)}


def wait(what, fn, timeout):
    deadline = time.time() + timeout
    while time.time() < deadline:
        r = fn()
        if r:
            return r
        time.sleep(0.5)
    raise CaseFailed(f"timeout ({timeout} s) waiting for {what}")


def run(ncns, cycle_us, cycles, sdo_writes):
    """Boots ncns CNs at cycle_us, runs `cycles` cycles; returns (ok, boot_ms, wall s per
    cycle, mean PRes latency us, [cycles per SDO write])."""
    with PlNet(BUILD, os.path.join(ROOT, "build", "pl-bench"), ncns + 1) as net:
        for n in net.nodes:
            n.start()
        mn, cns = net.nodes[0], net.nodes[1:]
        for i, c in enumerate(cns):
            c.cmd(f"pl node {i + 1}")
        out = mn.cmd(f"pl mn {cycle_us} " + " ".join(str(i + 1) for i in range(ncns)))
        if "role: MN" not in out:          # e.g. refused by the cycle budget
            raise CaseFailed(f"pl mn {cycle_us}: {out.strip().splitlines()[0]}")
        st = wait("all CNs OPERATIONAL", lambda: (lambda s: int(s.get(
            "boot_to_operational_us", 0)) and s)(kv(mn.cmd("pl stats"))), 300)
        sdo = []
        for k in range(sdo_writes):
            r = mn.cmd(f"pl sdo write 1 0x1C14 0 {50000000 + k}", 120)
            m = re.search(r"sdo: ok cycles=(\d+)", r)
            if not m:
                raise CaseFailed(f"SDO write {k + 1}: {r.strip()!r}")
            sdo.append(int(m.group(1)))
        c0, t0 = int(st["cycles"]), time.time()
        st = wait(f"{cycles} cycles", lambda: (lambda s: int(s["cycles"]) >= c0 + cycles and s)(
            kv(mn.cmd("pl stats"))), 600)
        wall = (time.time() - t0) / (int(st["cycles"]) - c0)
        nodes = mn.cmd("pl nodes")
        miss = sum(int(x) for x in re.findall(r"pres_miss=(\d+)", nodes))
        lost = sum(int(x) for x in re.findall(r"losses=(\d+)", nodes))
        lat = [int(x) for x in re.findall(r"lat_us=\d+/(\d+)/", nodes)]
        ok = miss == 0 and lost == 0 and int(st["overruns"]) == 0
        return ok, int(st["boot_to_operational_us"]) / 1000, wall, \
            sum(lat) / max(len(lat), 1), sdo


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cns", type=int, nargs="*", default=[2], help="CN counts (default 2)")
    ap.add_argument("--cycles-us", type=int, nargs="*", default=[5000, 3000, 2500],
                    help="cycles to try, us (default 5000 3000 2500; 2 firmware CNs need "
                    ">= 2183 us)")
    ap.add_argument("--smoke", action="store_true",
                    help="1 CN, one 5000 us cycle, 10 cycles, 3 SDO writes (~1-2 min)")
    args = ap.parse_args()
    cns, tries, cycles, writes = args.cns, args.cycles_us, CYCLES, SDO_WRITES
    if args.smoke:
        cns, tries, cycles, writes = [1], [5000], 10, 3
    if os.geteuid() != 0:
        bench_fail("powerlink", "needs root (network namespace, TAP devices)")
        return 1
    try:
        if args.smoke and os.path.exists(os.path.join(BUILD, "gateware", "obj_dir", "Vsim")):
            # the model as the tests left it: regenerating it could rewrite files under
            # the tests' running nodes
            print(f"[bench] --smoke: reusing {BUILD}", file=sys.stderr)
        else:
            # as tests/conftest.py pl_build: no MyoControl buses
            sim.build(BUILD, ethernet=True, spi_buses=0, log=lambda *a: None)
    except Exception as e:             # noqa: BLE001 - reported, nothing to run
        bench_fail("powerlink.build", f"{type(e).__name__}: {e}")
        return 1
    failed = False
    for n in cns:
        best = None
        for i, cyc in enumerate(sorted(tries, reverse=True)):
            case = f"powerlink[cns={n},cycle_us={cyc}]"
            try:
                ok, boot_ms, wall, lat, sdo = run(n, cyc, cycles, writes if i == 0 else 0)
            except Exception as e:     # noqa: BLE001 - one case fails, the bench goes on
                bench_fail(case, f"{type(e).__name__}: {e}")
                failed = True
                break
            if i == 0:
                bench(f"powerlink.boot_to_operational_ms[cns={n},cycle_us={cyc}]", boot_ms, "ms")
                bench(f"powerlink.pres_latency_us[cns={n}]", lat, "us")
                bench(f"powerlink.sdo_write_cycles[cns={n},cycle_us={cyc}]",
                      statistics.median(sdo), "cycles")
            if not ok:                 # the search's end, not a failure
                print(f"[bench] {case}: PRes missed, CN lost or MN overrun", file=sys.stderr)
                break
            best = (cyc, wall)
        if best:
            bench(f"powerlink.cycle_us[cns={n},multiprocess]", best[0], "us")
            bench(f"powerlink.wall_s_per_cycle[cns={n},cycle_us={best[0]}]", best[1], "s")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
