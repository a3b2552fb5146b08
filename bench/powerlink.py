"""POWERLINK benchmark: prints ``BENCH <name> <value> <unit>`` lines.

Functional figures of the multi-process setup (an MN and N CNs as separate Verilator models on
a bridge in a private network namespace, sim/powerlink/netns.py), not real-time ones: each
model runs at its own pace (~50-100x slower than real time with 3 models on 2 cores), so the
times below are the MN's simulated time from its own timer; issue 8 is the cycle-accurate model.

- powerlink.boot_to_operational_ms[cns=N]: `pl mn` to every CN OPERATIONAL (MN sim time)
- powerlink.cycle_us[cns=N,multiprocess]: the shortest cycle (of those tried) that ran
  CYCLES cycles with no PRes timeout and no overrun
- powerlink.pres_latency_us[cns=N]: mean PReq -> PRes latency seen by the MN (firmware CN)
- powerlink.wall_s_per_cycle[...]: wall-clock seconds per cycle at that cycle time

Needs root (namespace, TAPs). Usage: .venv/bin/python bench/powerlink.py [--cns 2]
"""
import argparse
import inspect
import os
import re
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from sim.powerlink.netns import PlNet  # noqa: E402
from targets import sim  # noqa: E402

BUILD = os.path.join(ROOT, "build", "pl-sim")
CYCLES = 40


def bench(name, value, unit):
    print(f"BENCH {name} {value:.4g} {unit}", flush=True)


def kv(text):
    return {k: v for k, v in re.findall(r"(\w+)=(\S+)", text)}


def wait(fn, timeout):
    deadline = time.time() + timeout
    while time.time() < deadline:
        r = fn()
        if r:
            return r
        time.sleep(0.5)
    raise SystemExit("bench: timeout")


def run(ncns, cycle_us, with_boot):
    with PlNet(BUILD, os.path.join(ROOT, "build", "pl-bench"), ncns + 1) as net:
        for n in net.nodes:
            n.start()
        mn, cns = net.nodes[0], net.nodes[1:]
        for i, c in enumerate(cns):
            c.cmd(f"pl node {i + 1}")
        mn.cmd(f"pl mn {cycle_us} " + " ".join(str(i + 1) for i in range(ncns)))
        st = wait(lambda: (lambda s: int(s["boot_to_operational_us"]) and s)(
            kv(mn.cmd("pl stats"))), 300)
        c0, t0 = int(st["cycles"]), time.time()
        st = wait(lambda: (lambda s: int(s["cycles"]) >= c0 + CYCLES and s)(
            kv(mn.cmd("pl stats"))), 600)
        wall = (time.time() - t0) / (int(st["cycles"]) - c0)
        nodes = mn.cmd("pl nodes")
        miss = sum(int(x) for x in re.findall(r"pres_miss=(\d+)", nodes))
        lost = sum(int(x) for x in re.findall(r"losses=(\d+)", nodes))
        lat = [int(x) for x in re.findall(r"lat_us=\d+/(\d+)/", nodes)]
        ok = miss == 0 and lost == 0 and int(st["overruns"]) == 0
        return ok, int(st["boot_to_operational_us"]) / 1000, wall, sum(lat) / len(lat)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--cns", type=int, nargs="*", default=[2])
    ap.add_argument("--cycles-us", type=int, nargs="*", default=[5000, 2000, 1000])
    args = ap.parse_args()
    extra = {"spi_buses": 0} if "spi_buses" in inspect.signature(sim.build).parameters else {}
    sim.build(BUILD, ethernet=True, log=lambda *a: None, **extra)
    for n in args.cns:
        best = None
        for i, cyc in enumerate(sorted(args.cycles_us, reverse=True)):
            ok, boot_ms, wall, lat = run(n, cyc, i == 0)
            if i == 0:
                bench(f"powerlink.boot_to_operational_ms[cns={n},cycle_us={cyc}]", boot_ms, "ms")
                bench(f"powerlink.pres_latency_us[cns={n}]", lat, "us")
            if not ok:
                break
            best = (cyc, wall)
        if best:
            bench(f"powerlink.cycle_us[cns={n},multiprocess]", best[0], "us")
            bench(f"powerlink.wall_s_per_cycle[cns={n},cycle_us={best[0]}]", best[1], "s")


if __name__ == "__main__":
    main()
