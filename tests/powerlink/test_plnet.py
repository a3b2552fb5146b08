"""The cycle-accurate network (targets/plnet.py): the MN SoC and 5 CN SoCs (firmware NMT,
SDO, async; CN PRes from the gateware assist, fed by MyoControl on 12 virtual boards; the MN's
isochronous phase - SoC, PReqs, PRes collection, SoA - from its gateware engine) and a hub in
one Verilator model with one clock.  Every frame on
the hub is in capture.pcap with its clock, so timings are asserted in 20 ns clocks.

No network device is used (the whole network is inside the model): no root needed.
The tests share one running model (module fixture) and run in file order.
"""
import os
import re
import subprocess
import time

import pytest

from cores.powerlink import frames as plf
from cores.powerlink.pcap import read_pcap
from soc.console import Console
from tests import plnet_model

from .conftest import cn_line, cn_lines, kv, wait_for

BUILD = plnet_model.BUILD
N = plnet_model.N
CYCLE_US = 400
CYCLE_CLK = CYCLE_US * 50
# consoles 127.0.0.1:PORT (MN) .. PORT+5; another checkout testing beside this one needs its own
PORT = int(os.environ.get("ROBOY_PLNET_TEST_PORT", "2460"))
HUB_DELAY = 23                  # clocks, targets.plnet.HUB_DELAY
IFG = 48                        # clocks (96 bit times)
MN_SRC = 240


class _Console(Console):
    """The console with the `cmd` name the shared helpers (conftest.cn_line) use. The model's
    UARTs are cycle-accurate at ~25 k clocks per wall second: ~75 characters/s, so a status
    page (`pl node`, ~600 characters with the configuration layer's counters) needs longer
    than Console's 10 s default (CI: 'pl node 4' cut off after 10 s mid-answer)."""

    def command(self, line, timeout=60.0):
        return super().command(line, timeout)

    def cmd(self, line, timeout=60.0):
        return self.command(line, timeout)


@pytest.fixture(scope="module")
def net():
    from targets import plnet
    assert plnet.HUB_DELAY == HUB_DELAY
    plnet_model.build(PORT)         # shared with tests/host/test_mnport.py: one compile
    work = BUILD + "-plnet"         # a private run folder: test_mnport may run the model too
    os.makedirs(work, exist_ok=True)
    log = open(os.path.join(work, "vsim.log"), "w")
    proc = plnet.run(BUILD, port=PORT, workdir=work, stdout=log, stderr=subprocess.STDOUT)
    try:
        time.sleep(0.5)
        mn = _Console(f"socket://127.0.0.1:{PORT}", timeout=60)
        # typed while the MN boots (this slow model boots for ~1-3 s of wall time): the
        # firmware must drop it, not go deaf (test_console_answers_after_typing_during_boot)
        mn.port.write(b"\n" * 8)
        mn.wait_prompt(60)
        cns = {k: _Console(f"socket://127.0.0.1:{PORT + k}", timeout=60)
               for k in range(1, N + 1)}
        yield mn, cns, os.path.join(work, "capture.pcap")
    finally:
        proc.kill()
        proc.wait()
        log.close()


def _frames(pcap):
    out = []
    for fr in read_pcap(pcap):
        p = plf.parse(fr.data[:-4])
        out.append((fr, p))
    return out


def _mtyp(fr):
    return fr.data[14]


def test_console_answers_after_typing_during_boot(net):
    """LiteX's UART signals RX on the FIFO becoming non-empty: newlines typed before
    uart_init() used to leave it non-empty for good, and the MN's console never echoed again
    (CI: `pl mn` got nothing in 180 s). The fixture typed 8 of them during the boot."""
    mn, _, _ = net
    assert "Roboy POWERLINK MN (plnet)" in mn.command("version")


def test_cycle_budget_and_response_time_refusals(net):
    mn, cns, _ = net
    # SoC 6.72 + 5 x (PReq 8.64 + 1 + PRes 15.36) + SoA 6.72 + async MTU 123.04 us
    budget = plf.min_cycle_us(N, pres_latency_ns=1000, hub_delay_ns=0, async_bytes=1514)
    out = mn.command(f"pl mn 200 -r 1000 {' '.join(map(str, range(1, N + 1)))}")
    assert f"needs >= {int(-(-budget // 1))} us" in out, (out, budget)
    assert "error: bad response time 'x'" in mn.command("pl mn 1000 -r x 1")
    # AsyncMTU 300 (DS 301's minimum, what the CNs report): the async slot shrinks to what
    # a firmware CN's answer 50 us after the SoA needs with the CN's gate guard (79.04 us;
    # the 314-byte frame alone is 27.04 us): 212.68 us; -a 100: 262.68 us; outside 300..1500
    # refused
    ids = " ".join(map(str, range(1, N + 1)))
    for a_us in (50, 100):
        small = plf.min_cycle_us(N, pres_latency_ns=1000, hub_delay_ns=0, async_bytes=314,
                                 async_response_ns=a_us * 1000)
        out = mn.command(f"pl mn {int(small)} -m 300 -a {a_us} -r 1000 {ids}")
        slot = a_us * 1000 + plf.CN_ASYNC_GUARD_NS
        assert f"needs >= {int(-(-small // 1))} us" in out and f"async {slot} ns" in out and \
            f"314-byte frame {314 * 80 + 24 * 80} ns" in out, (out, small)
    assert "error: bad MTU '299' (bytes, 300..1500)" in mn.command("pl mn 1000 -m 299 1")
    assert "error: bad async response time 'x'" in mn.command("pl mn 1000 -a x 1")
    assert "error: unknown option '-x'" in mn.command("pl mn 1000 -x 5 1")
    # a cycle planned for 500 ns responses: every CN (ResponseTime 1000 ns) is refused
    mn.command(f"pl mn 2000 -r 500 {' '.join(map(str, range(1, N + 1)))}")
    wait_for("all CNs refused", lambda: [v.get("step") for v in cn_lines(mn).values()] ==
             ["refused"] * N, 300, interval=3.0,     # wall time: the model slows under load
             detail=lambda: mn.command("pl nodes"))


def test_boot_to_operational(net):
    mn, cns, _ = net
    for k, c in cns.items():
        assert re.search(rf"^node: {k}$", c.command("pl status"), re.M)   # from the strap
    out = mn.command(f"pl mn {CYCLE_US} -r 1000 {' '.join(map(str, range(1, N + 1)))}")
    assert "role: MN" in out
    # polled every 3 s with one `pl nodes`: console output holds the MN firmware up (the
    # simulated UART is cycle-accurate), and a test that asks all the time slows the boot
    wait_for("5 CNs OPERATIONAL", lambda: [v.get("state") for v in cn_lines(mn).values()] ==
             ["OPERATIONAL"] * N, 600, interval=3.0,
             detail=lambda: mn.command("pl nodes") + mn.command("pl stats") +
             mn.command("pl status") + "".join(c.command("pl status") for c in cns.values()))
    st = kv(mn.command("pl stats"))
    assert st["engine"] == "on" and int(st["boot_to_operational_us"]) > 0
    for k, c in cns.items():
        s = kv(c.command("pl status"))
        assert "OPERATIONAL" in c.command("pl status")
        assert int(s["rx_pl"]) > 0


def test_soc_grid_exact_and_pres_from_gateware(net):
    """SoC periods exactly CYCLE_CLK; each PRes starts IFG + hub delay after its PReq at the
    tap (the CN answers one IFG after the PReq's end at its pins); FCS good on every frame."""
    mn, cns, pcap = net
    time.sleep(5)
    fr = _frames(pcap)
    assert all(plf.check_fcs(f.data) for f, _ in fr)
    socs = [f.start for f, _ in fr if _mtyp(f) == plf.MT_SOC]
    assert len(socs) > 20
    periods = {b - a for a, b in zip(socs, socs[1:])}
    assert periods == {CYCLE_CLK}, sorted(periods)[:5]
    # the engine measures the same turnaround at the MN's pins: IFG + 2 hub passes
    for k in range(1, N + 1):
        assert cn_line(mn, k)["lat_clk"] == f"{IFG + 2 * HUB_DELAY}/{IFG + 2 * HUB_DELAY}"
    gaps = []
    for (a, pa), (b, pb) in zip(fr, fr[1:]):
        if _mtyp(a) == plf.MT_PREQ and _mtyp(b) == plf.MT_PRES and a.data[15] == b.data[16]:
            gaps.append(b.start - a.end)
    assert len(gaps) > 50 and set(gaps) == {IFG + HUB_DELAY}, sorted(set(gaps))


def test_setpoints_applied_within_one_cycle(net):
    """A new mode in CN 3's PReq of cycle k shows in CN 3's PRes of cycle k + 1 (the PRes
    payload is sampled at the SoC, so k + 1 is the first that can show it)."""
    mn, cns, pcap = net
    n0 = len(read_pcap(pcap))
    assert mn.command("pl set 3 0 40 1") == ""          # all 12 motors: velocity mode
    wait_for("CN 3 PRes with mode 1",
             lambda: "status=0x0011" in mn.command("pl motors 3"), 180)
    fr = read_pcap(pcap)[n0:]
    cycle, first_preq, first_pres = -1, None, None
    for f in fr:
        if _mtyp(f) == plf.MT_SOC:
            cycle += 1
        elif _mtyp(f) == plf.MT_PREQ and f.data[15] == 3 and first_preq is None:
            sp = plf.unpack_setpoints(f.data[24:24 + plf.PREQ_PAYLOAD])
            if all(mode == 1 for _, mode in sp):
                first_preq = cycle
        elif _mtyp(f) == plf.MT_PRES and f.data[16] == 3 and first_preq is not None:
            fb = plf.unpack_feedback(f.data[24:24 + plf.PRES_PAYLOAD])
            if all((m[4] >> 4) & 3 == 1 for m in fb):
                first_pres = cycle
                break
    assert first_preq is not None and first_pres == first_preq + 1, (first_preq, first_pres)


def test_late_async_reply_is_held_off_the_cycle(net):
    """A CN firmware that answers its SoA invitation 300 us late (`pl late`, as console output
    holds it up; the reply would start in the next cycle's isochronous phase): the firmware
    finds the async gate shut and skips the reply (async_late), the MN invites again and the
    SDO read completes; with `raw` the firmware sends anyway and the gateware suppresses the
    frame (async_blocked), the MN's SDO resend gets the answer.  Meanwhile every SoC stays on
    its slot and every frame on the hub is intact."""
    mn, cns, pcap = net
    n0 = len(read_pcap(pcap))
    assert "usage: pl late" in cns[2].command("pl late 0")
    before = kv(cns[2].command("pl status"))
    assert cns[2].command("pl late 300") == ""
    assert "sdo: value=400 " in mn.command("pl sdo read 2 0x1006 0", timeout=120)
    mid = kv(cns[2].command("pl status"))
    # (>=: after the stall the backlog may make the next invitation late as well)
    assert int(mid["async_late"]) >= int(before["async_late"]) + 1
    assert mid["async_blocked"] == before["async_blocked"]
    assert cns[2].command("pl late 300 raw") == ""
    assert "sdo: value=400 " in mn.command("pl sdo read 2 0x1006 0", timeout=120)
    after = kv(cns[2].command("pl status"))
    assert int(after["async_blocked"]) == int(before["async_blocked"]) + 1
    fr = read_pcap(pcap)[n0:]
    assert all(plf.check_fcs(f.data) for f in fr)
    socs = [f.start for f in fr if _mtyp(f) == plf.MT_SOC]
    assert len(socs) > 10 and {b - a for a, b in zip(socs, socs[1:])} == {CYCLE_CLK}


def _cycles_pass(pcap, n):
    """Waits (without using the MN's console, which would hold its firmware up) until n
    more SoCs are in the capture."""
    def socs():
        return sum(1 for f in read_pcap(pcap) if _mtyp(f) == plf.MT_SOC)
    s0 = socs()
    wait_for(f"{n} cycles", lambda: socs() >= s0 + n, 300)


def test_lost_cn_detected_within_threshold_and_reboots(net):
    mn, cns, pcap = net
    assert cns[4].command("pl stop") == ""              # CN 4 silent at once (assist off)
    _cycles_pass(pcap, 10)
    assert int(cn_line(mn, 4)["losses"]) == 1
    fr = read_pcap(pcap)
    # PReqs to CN 4 after its last PRes (which may be before the stop command returned):
    # threshold 24 / +8 per miss = 3, then it is out of the cycle
    last = max(i for i, f in enumerate(fr) if _mtyp(f) == plf.MT_PRES and f.data[16] == 4)
    unanswered = [f for f in fr[last:] if _mtyp(f) == plf.MT_PREQ and f.data[15] == 4]
    assert len(unanswered) == 3, len(unanswered)
    lines = cn_lines(mn)
    assert all(lines[k].get("state") == "OPERATIONAL" for k in (1, 2, 3, 5))
    assert "NOT_ACTIVE" in cns[4].command("pl node 4")
    wait_for("CN 4 OPERATIONAL again", lambda: (lambda c4: c4.get("state") == "OPERATIONAL"
             and c4.get("boots") == "2")(cn_line(mn, 4)), 300, interval=3.0)


def test_capture_dissects_clean(net):
    mn, cns, pcap = net
    time.sleep(1)

    def tshark(*args):
        r = subprocess.run(["tshark", "-r", pcap, "-o", "eth.check_fcs:TRUE", *args],
                           capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        return r.stdout
    assert tshark("-Y", "_ws.malformed || _ws.expert.severity >= warning "
                        "|| eth.fcs.status != 1") == ""
    rows = tshark("-T", "fields", "-e", "epl.mtyp", "-e", "epl.src").split("\n")
    kinds = {r.split("\t")[0] for r in rows if r}
    assert {"1", "3", "4", "5", "6"} <= kinds
    assert {str(k) for k in range(1, N + 1)} | {str(MN_SRC)} <= \
        {r.split("\t")[1] for r in rows if "\t" in r}
