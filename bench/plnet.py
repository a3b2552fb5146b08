"""POWERLINK in the full SoC, cycle-accurate: prints ``BENCH <name> <value> <unit>`` lines.

The plnet model (targets/plnet.py): the MN SoC (firmware NMT/SDO/async, gateware engine for
SoC/PReq/PRes/SoA) and 5 CN SoCs (firmware NMT, gateware PRes from MyoControl) and a hub in
one Verilator model with one clock; every frame is in capture.pcap with its clock.

- powerlink.soc_cycle_us[cns=N]: shortest tried cycle (tries_us) at which, over CYCLES cycles after
  all N CNs are OPERATIONAL, every PReq got its PRes, the SoC period never moved and the
  MN firmware followed every cycle (no overrun); also as a ratio to the wire limit
  (cores.powerlink.frames.min_cycle_us with the CN's 1 us response and an async slot for
  one frame of 14 + AsyncMTU bytes - 1500 = a full Ethernet frame, 300 = DS 301's minimum
  `pl mn -m 300`, which the CNs report - or, if longer, a CN answer 50 us after the SoA
  (`pl mn -a`, default) with the CN's async gate guard)
- powerlink.soc_jitter_ns[cns=N]: SoC period max - min in the capture at that cycle
- powerlink.soc_preq_to_pres_us: PReq end -> PRes start at the hub tap
- powerlink.soc_boot_to_operational_ms[cns=N,cycle_us=C]: `pl mn` to all CNs OPERATIONAL
  (sim time) at that cycle
- powerlink.cn_async_response_us[cns=N,stat=min|median|max]: SoA end -> the invited CN's
  ASnd start at the hub tap (its firmware answering IdentRequest/StatusRequest/SDO
  invitations), over that stable trial from `pl mn` on
- powerlink.cn_async_unanswered[cns=N]: share of those invitations without an ASnd from the
  invited CN right after the SoA (its answer not ready yet - e.g. the first IdentRequests
  before it left NOT_ACTIVE, an SDO invitation before it processed the request - or skipped
  as late: async_late / async_blocked, printed per CN)
- powerlink.plnet_clocks_per_s: simulation speed of the 6-SoC model
- sim.build_s[config=plnet]: its cold build (generation, firmware and a C++ compile from
  scratch: the full run removes the model's obj_dir first; not in --smoke)

A case that fails prints ``BENCH-FAIL <case>: <reason>`` on stderr and the bench goes on
(exit status 1 at the end); a cycle that is not stable just moves on to the next one tried.

Usage: .venv/bin/python bench/plnet.py [N:MTU ...] [--smoke]   (builds build/plnet-bench from
scratch, ~5 min; --smoke: 1 CN, 10 cycles, on the model tests/powerlink/test_plnet.py built,
reused as it is - built only if it is missing)
"""
import argparse
import math
import os
import re
import shutil
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from cores.powerlink import frames as plf  # noqa: E402
from cores.powerlink.pcap import read_pcap  # noqa: E402
from soc.console import Console  # noqa: E402
from sim import ccache  # noqa: E402
from targets import plnet  # noqa: E402

BUILD = os.path.join(ROOT, "build", "plnet-bench")
PORT = 2480
SMOKE_BUILD = os.path.join(ROOT, "build", "plnet-test")   # tests/powerlink/test_plnet.py
SMOKE_PORT = 2470          # not test_plnet.py's 2460: the two may run at the same time
N = 5
CYCLES = 40
CMD_TIMEOUT_S = 180     # console replies: the simulated UART is cycle-accurate (115200 baud),
                        # a few hundred characters take ~1 min of wall time at ~30 k clocks/s
RESPONSE_NS = 1000        # the CN assist's IdentResponse ResponseTime
ASYNC_RESPONSE_NS = 50000  # pl mn -a default (PL_ASYNC_RESPONSE_US in software/firmware/pl_defs.h)


BOOT_TIMEOUT_S = 300     # wall time (the model runs ~30 k clocks/s: ~200 ms of network time)
# (CNs, AsyncMTU); 1400: the largest async slot with which 5 CNs fit 250 us
CASES = ((1, 1500), (3, 1500), (5, 1500), (5, 1400), (5, 300))


class CaseFailed(Exception):
    """A bench case did not give its figures (the reason is the message)."""


def bench_fail(case, reason):
    print(f"BENCH-FAIL {case}: {reason}", file=sys.stderr, flush=True)


def parse_case(text):
    """'N:MTU' -> (N, MTU), N 1..5 CNs, MTU 300..1500 (pl mn -m); argparse reports errors."""
    try:
        n, mtu = (int(x) for x in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"bad case '{text}' (N:MTU, e.g. 5:300)") from None
    if not 1 <= n <= N or not 300 <= mtu <= 1500:
        raise argparse.ArgumentTypeError(f"bad case '{text}': N 1..{N}, MTU 300..1500")
    return n, mtu


def budget_us(cns, mtu):
    """The firmware's cycle budget (the same formula): the wire limit of the schedule with a
    CN response time of RESPONSE_NS and an async slot for one frame of 14 + mtu bytes or a
    CN answer ASYNC_RESPONSE_NS after the SoA (`pl mn -a`, default) and the CN's gate guard."""
    return plf.min_cycle_us(cns, pres_latency_ns=RESPONSE_NS, hub_delay_ns=0,
                            async_bytes=14 + mtu, async_response_ns=ASYNC_RESPONSE_NS)


def tries_us(cns, mtu):
    """Cycles tried, shortest first: the budget, 10 % above it, and the thesis' 400 us."""
    need = math.ceil(budget_us(cns, mtu))
    return sorted({need, math.ceil(need * 1.1), 400})


def bench(name, value, unit):
    print(f"BENCH {name} {value:.4g} {unit}", flush=True)


def kv(text):
    return dict(re.findall(r"(\w+)=(\S+)", text))


def nodes(mn):
    return {int(m.group(1)): kv(m.group(2))
            for m in re.finditer(r"^cn (\d+): (.*)$", mn.command("pl nodes", CMD_TIMEOUT_S),
                                 re.M)}


def wait(what, fn, timeout):
    t = time.time() + timeout
    while time.time() < t:
        v = fn()
        if v:
            return v
        time.sleep(1)
    raise CaseFailed(f"timeout ({timeout} s) waiting for {what}")


_CN_CONSOLES = {}


def cn_consoles(cns):
    for k in range(1, cns + 1):
        if k not in _CN_CONSOLES:
            _CN_CONSOLES[k] = Console(f"socket://127.0.0.1:{PORT + k}", timeout=60)
    return [_CN_CONSOLES[k] for k in range(1, cns + 1)]


def async_responses(frames, cns):
    """(latencies in clocks of the invited CNs' answers, invitations without an answer in
    their cycle) for the SoAs in ``frames`` that invited a CN."""
    lat, unanswered = [], 0
    for i, f in enumerate(frames):
        d = f.data
        if d[14] != plf.MT_SOA or d[20] == 0 or not 1 <= d[21] <= cns:
            continue
        nxt = frames[i + 1] if i + 1 < len(frames) else None
        if nxt is None:
            continue
        if nxt.data[14] == plf.MT_ASND and nxt.data[16] == d[21]:
            lat.append(nxt.start - f.end)
        else:
            unanswered += 1
    return lat, unanswered


def trial(mn, pcap, cycle_us, cns, mtu, cycles=CYCLES):
    """Boot `cns` at cycle_us; returns (ok, jitter_ns, boot_ms, gaps, async) over `cycles`
    cycles (async: async_responses from `pl mn` on)."""
    ids = " ".join(map(str, range(1, cns + 1)))
    n_start = len(read_pcap(pcap))
    out = mn.command(f"pl mn {cycle_us} -r {RESPONSE_NS} -m {mtu} {ids}", CMD_TIMEOUT_S)
    if re.search(r"^error", out, re.M):           # e.g. refused by the cycle budget
        print(f"[bench] pl mn {cycle_us}: {out.strip()}", file=sys.stderr)
        return False, None, None, None, None
    # watched in the capture, not on the console: console output holds the MN firmware up
    # (cycles it does not follow), so polling `pl nodes` would slow the boot it measures
    def operational():
        last = plf.cn_states_since_boot(read_pcap(pcap)[n_start:])
        return all(last.get(k) == plf.ST_OPERATIONAL for k in range(1, cns + 1))
    try:
        wait("CNs OPERATIONAL", operational, BOOT_TIMEOUT_S)
        boot_us = wait("boot time", lambda: int(kv(mn.command("pl stats", CMD_TIMEOUT_S)).get(
            "boot_to_operational_us", 0)), 300)
    except CaseFailed as e:            # a CN that does not finish its boot: not stable
        print(f"[bench]   cycle {cycle_us} us: {e}; MN: "
              f"{' | '.join(mn.command('pl nodes', CMD_TIMEOUT_S).strip().splitlines())}",
              file=sys.stderr)
        return False, None, None, None, None
    boot_ms = boot_us / 1000
    before = {k: v for k, v in nodes(mn).items()}
    ov0 = int(kv(mn.command("pl stats", CMD_TIMEOUT_S))["overruns"])
    n0 = len(read_pcap(pcap))

    def socs():
        return sum(1 for f in read_pcap(pcap)[n0:] if f.data[14] == plf.MT_SOC)
    wait("cycles", lambda: socs() >= cycles, 900)       # console quiet meanwhile
    fr = read_pcap(pcap)[n0:]
    st = kv(mn.command("pl stats", CMD_TIMEOUT_S))  # first: a cycle missed printing `pl nodes` is
    after = nodes(mn)                    # the console's, counted after it
    soc = [f.start for f in fr if f.data[14] == plf.MT_SOC]
    periods = [b - a for a, b in zip(soc, soc[1:])]
    jitter_ns = (max(periods) - min(periods)) * 20
    missed = sum(int(after[k]["pres_miss"]) - int(before[k]["pres_miss"])
                 for k in range(1, cns + 1))
    gaps = [b.start - a.end for a, b in zip(fr, fr[1:])
            if a.data[14] == plf.MT_PREQ and b.data[14] == plf.MT_PRES]
    ov = int(st["overruns"]) - ov0
    cn_rx = [kv(c.command("pl status", CMD_TIMEOUT_S)) for c in cn_consoles(cns)]
    print("[bench]   CN frames dropped by LiteEth (RX slots full) / async replies replaced "
          "before an invitation / invitations skipped late (firmware) / suppressed by the "
          "gate, since boot of the model: " +
          ", ".join(f"CN {k + 1} {s.get('hw_dropped')}/{s.get('async_overrun')}/"
                    f"{s.get('async_late')}/{s.get('async_blocked')}"
                    for k, s in enumerate(cn_rx)), file=sys.stderr)
    ok = missed == 0 and jitter_ns == 0 and ov == 0 and set(periods) == {cycle_us * 50}
    print(f"[bench]   cycle {cycle_us} us: {missed} PRes missed, {ov} firmware overruns, "
          f"{st['console_missed']} cycles missed while the console printed (all runs), "
          f"SoC periods {sorted(set(periods))} clocks", file=sys.stderr)
    return ok, jitter_ns, boot_ms, gaps, async_responses(read_pcap(pcap)[n_start:], cns)


def run_case(mn, pcap, cns, mtu, tries, cycles):
    """Tries the cycles for one case (shortest first) and prints its BENCH lines."""
    best, best_jitter, gaps_best, async_best = None, None, None, None
    tag = f"cns={cns}" + ("" if mtu == 1500 else f",mtu={mtu}")
    for cyc in tries:
        ok, jitter, boot_ms, gaps, asy = trial(mn, pcap, cyc, cns, mtu, cycles)
        print(f"[bench] {tag} cycle={cyc} us: {'stable' if ok else 'NOT stable'} "
              f"jitter={jitter} ns boot={boot_ms} ms", file=sys.stderr)
        if ok:
            best, best_jitter, gaps_best, async_best = cyc, jitter, gaps, asy
            bench(f"powerlink.soc_boot_to_operational_ms[{tag},cycle_us={cyc}]",
                  boot_ms, "ms")
            break
    if best is None:
        raise CaseFailed(f"no tried cycle was stable ({tries} us)")
    bench(f"powerlink.soc_cycle_us[{tag}]", best, "us")
    bench(f"powerlink.soc_cycle_wire_ratio[{tag}]", best / budget_us(cns, mtu), "ratio")
    bench(f"powerlink.soc_jitter_ns[{tag}]", best_jitter, "ns")
    if cns == N and gaps_best:
        bench(f"powerlink.soc_preq_to_pres_us[{tag},at=tap]", max(gaps_best) * 0.02, "us")
    lat, unanswered = async_best
    if lat:
        lat.sort()
        for stat, v in (("min", lat[0]), ("median", lat[len(lat) // 2]), ("max", lat[-1])):
            bench(f"powerlink.cn_async_response_us[{tag},stat={stat}]", v * 0.02, "us")
        bench(f"powerlink.cn_async_unanswered[{tag}]",
              unanswered / (unanswered + len(lat)), "ratio")


def model_state(p, pcap, log_path):
    """Why a case failed, as far as the model shows it: is the process alive, is simulated
    time still moving (the capture's last frame, 5 s apart), the end of its log."""
    def last_clock():
        try:
            fr = read_pcap(pcap)
            return fr[-1].start if fr else 0
        except Exception as e:     # noqa: BLE001 - a diagnostic only
            return f"unreadable ({e})"
    c0 = last_clock()
    time.sleep(5)
    c1 = last_clock()
    try:
        tail = open(log_path, errors="replace").read()[-1500:]
    except OSError as e:
        tail = f"(no log: {e})"
    return (f"[bench] model: pid {p.pid} {'running' if p.poll() is None else f'exited {p.returncode}'}"
            f", capture's last frame at clock {c0}, 5 s later {c1}; vsim.log ends:\n{tail}")


def main():
    global PORT
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("cases", nargs="*", type=parse_case, metavar="N:MTU",
                    help="only these cases (CNs:AsyncMTU, e.g. 5:300; default: "
                    + " ".join(f"{n}:{m}" for n, m in CASES) + ")")
    ap.add_argument("--smoke", action="store_true",
                    help="1 CN, 10 cycles, on the model the tests build (build/plnet-test)")
    args = ap.parse_args()
    build, cases, cycles = BUILD, tuple(args.cases) or CASES, CYCLES
    if args.smoke:
        build, PORT, cases, cycles = SMOKE_BUILD, SMOKE_PORT, ((1, 1500),), 10
    t0 = time.time()
    try:
        if args.smoke and os.path.exists(os.path.join(build, "gateware", "obj_dir", "Vsim")):
            # the model as the tests left it (a rebuild takes minutes; the smoke run must not)
            print(f"[bench] --smoke: reusing {build}", file=sys.stderr)
        else:
            # a cold compile (issue 14's sim.build_s[config=plnet]): the model's C++ is removed
            # and compiled with an empty ccache (the tests' build may hold the same objects)
            shutil.rmtree(os.path.join(build, "gateware", "obj_dir"), ignore_errors=True)
            with ccache.empty_cache():
                plnet.build(build, n_cns=N, port=PORT, log=lambda m: print(m, file=sys.stderr))
            bench("sim.build_s[config=plnet]", time.time() - t0, "s")
    except Exception as e:             # noqa: BLE001 - reported, nothing to run
        bench_fail("plnet.build", f"{type(e).__name__}: {e}")
        return 1
    print(f"[bench] plnet build {time.time() - t0:.0f} s", file=sys.stderr)
    work = os.path.join(build, "bench-run")   # private: the tests may run the same build
    os.makedirs(work, exist_ok=True)
    log = open(os.path.join(work, "vsim.log"), "w")
    p = plnet.run(build, port=PORT, workdir=work, stdout=log, stderr=subprocess.STDOUT)
    pcap = os.path.join(work, "capture.pcap")
    failed = False
    try:
        time.sleep(0.5)
        mn = Console(f"socket://127.0.0.1:{PORT}", timeout=120)
        mn.wait_prompt(120)
        w0 = time.time()
        for cns, mtu in cases:
            tries = tries_us(cns, mtu)[:2] if args.smoke else tries_us(cns, mtu)
            try:
                run_case(mn, pcap, cns, mtu, tries, cycles)
            except Exception as e:     # noqa: BLE001 - one case fails, the bench goes on
                bench_fail(f"plnet[cns={cns},mtu={mtu}]", f"{type(e).__name__}: {e}")
                failed = True
        frames_all = read_pcap(pcap)
        c0 = frames_all[-1].start if frames_all else 0
        bench("powerlink.plnet_clocks_per_s", c0 / (time.time() - w0), "clocks/s")
    except Exception as e:             # noqa: BLE001 - the model itself failed
        bench_fail("plnet", f"{type(e).__name__}: {e}")
        failed = True
    finally:
        if failed:
            log.flush()
            print(model_state(p, pcap, log.name), file=sys.stderr, flush=True)
        p.kill()
        p.wait()
        log.close()
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
