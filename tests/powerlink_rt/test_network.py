"""5 CNs x 12 motors at a 400 us cycle in the cycle-accurate network model (Verilator),
checked frame by frame against frames.py, and by tshark."""
import collections
import shutil
import subprocess

import pytest

from cores.powerlink import frames
from sim.powerlink import vsim
from cores.powerlink.pcap import write_pcap

CYCLE = 20000          # 400 us at 50 MHz
N = 5
MN_MAC = frames.node_mac(frames.NODE_MN)


def sps(k, cn):
    """Setpoints of change k for CN slot cn: mode 0 (position) on all 12 motors."""
    return [(((-1) ** m) * (100000 * k + 1000 * cn + m), 0) for m in range(frames.MOTORS)]


def mtyp(f):
    return f.data[14]


@pytest.fixture(scope="module")
def normal(model):
    # a setpoint change in the middle of cycles 2, 5 and 8 (the first SoC is at clock 2)
    changes = {c * CYCLE + CYCLE // 2: k for k, c in enumerate((2, 5, 8), start=1)}
    sched = [item for clk, k in changes.items() for cn in range(N)
             for item in vsim.setpoint_cmds(clk, cn, sps(k, cn))]
    return changes, vsim.run(model, 12 * CYCLE + 1000, sched)


def test_every_cn_answers_every_cycle(normal):
    _, r = normal
    cycles = vsim.split_cycles(r.frames)
    assert len(cycles) == 13      # SoCs at 2, 20002, ..., 240002
    for cyc in cycles[:-1]:
        assert [mtyp(f) for f in cyc] == [1] + [3, 4] * N + [5]
        assert [f.port for f in cyc] == [0] + [p for i in range(N) for p in (0, i + 1)] + [0]
        assert all(frames.check_fcs(f.data) for f in cyc)
    fin = r.final
    assert fin["cycles"] == 13 and fin["cycle_overrun"] == 0 and fin["lost"] == 0
    assert fin["soc_period_min"] == fin["soc_period_max"] == CYCLE
    assert fin["collisions"] == 0
    for i in range(N):
        assert vsim.element(fin["pres_miss"], i) == 0
        assert vsim.element(fin["pres_ok"], i) == 12
        # the 13th cycle's first PReq is through when the run stops
        assert vsim.element(fin["cn_preq_ok"], i) == 12 + (i == 0)
        # PReq end -> PRes start: 2 hub hops of 23 clocks + the CN's IFG of 48
        assert vsim.element(fin["lat_max"], i) == vsim.element(fin["lat_last"], i) == 94
        assert vsim.element(fin["cn_latency"], i) == 48
    starts = [c[0].start for c in cycles]
    assert {b - a for a, b in zip(starts, starts[1:])} == {CYCLE}


def test_frames_bit_exact(normal):
    changes, r = normal
    cycles = vsim.split_cycles(r.frames)
    cur = {cn: [(0, 0)] * frames.MOTORS for cn in range(N)}
    for ci, cyc in enumerate(cycles[:-1]):
        soc = frames.parse(cyc[0].data[:-4])
        t_ns = cyc[0].start * 20 - 40      # time latched 2 clocks before the first di-bit
        assert cyc[0].data == frames.with_fcs(frames.soc(
            MN_MAC, t_ns // 10**9, t_ns % 10**9, soc["rel_time_us"]))
        assert abs(soc["rel_time_us"] - t_ns / 1000) < 1
        for clk, k in changes.items():
            if clk < cyc[0].start:
                cur.update({cn: sps(k, cn) for cn in range(N)})
        for i in range(N):
            preq, pres = cyc[1 + 2 * i], cyc[2 + 2 * i]
            assert preq.data == frames.with_fcs(
                frames.preq(MN_MAC, i + 1, frames.pack_setpoints(cur[i])))
            p = frames.parse(pres.data[:-4])
            assert pres.data == frames.with_fcs(frames.pres(i + 1, p["payload"],
                                                            frames.ST_OPERATIONAL, frames.FL_RD))
        assert cyc[-1].data == frames.with_fcs(frames.soa(MN_MAC))


def test_setpoints_within_one_cycle(normal):
    """A change at the MN reaches the CN outputs within one cycle (at that cycle's PReq),
    and the PRes of the next cycle reports it (the plant follows at setpoints_stb; the CN
    samples at the SoC)."""
    changes, r = normal
    cycles = vsim.split_cycles(r.frames)
    for clk, k in changes.items():
        for cn in range(N):
            stb = [(t, v) for t, bits, v in r.cn_stb if bits >> cn & 1 and t > clk]
            t, v = stb[0]
            assert vsim.unpack_setpoints(v, cn) == sps(k, cn)
            assert t - clk <= CYCLE
            # the first SoC after the strobe samples the plant -> that cycle's PRes
            cyc = next(c for c in cycles if c[0].start > t)
            pres = frames.parse(cyc[2 + 2 * cn].data[:-4])
            fb = frames.unpack_feedback(pres["payload"])
            assert [x[0] for x in fb] == [s for s, _ in sps(k, cn)]
            assert all(x[4] == 1 for x in fb)          # enabled, mode 0
    # the MN's feedback port holds the last PRes of each CN
    last = vsim.split_cycles(r.frames)[-2]
    for cn in range(N):
        pres = frames.parse(last[2 + 2 * cn].data[:-4])
        assert vsim.unpack_feedback(r.final["feedback"], cn) == \
            frames.unpack_feedback(pres["payload"])


@pytest.mark.skipif(not shutil.which("tshark"), reason="tshark not installed")
def test_tshark_clean(normal, tmp_path):
    _, r = normal
    pcap = tmp_path / "net.pcap"
    n = write_pcap(pcap, r.frames)
    assert n == len(r.frames)
    bad = subprocess.run(["tshark", "-r", str(pcap), "-Y",
                          "_ws.malformed || _ws.expert.severity >= warning"],
                         capture_output=True, text=True, check=True)
    assert bad.stdout.strip() == ""
    out = subprocess.run(["tshark", "-r", str(pcap), "-T", "fields", "-e", "epl.mtyp"],
                         capture_output=True, text=True, check=True).stdout.split()
    # 12 full cycles + the 13th up to its first PReq
    want = {1: 13, 3: 5 * 12 + 1, 4: 5 * 12, 5: 12}
    assert collections.Counter(mtyp(f) for f in r.frames) == want
    assert collections.Counter(int(x) for x in out) == want


def test_muted_cn_lost_and_recovers(model):
    """CN slot 2 muted from cycle 3 to cycle 7: flagged lost after its 2nd missing PRes
    (threshold 15, +8 per miss), the others unaffected, back after the first good PRes."""
    mute, unmute = 3 * CYCLE, 7 * CYCLE
    r = vsim.run(model, 11 * CYCLE, [(mute, "cn_alive", 0b11011), (unmute, "cn_alive", 0b11111)])
    fin = r.final
    assert fin["cycle_overrun"] == 0 and fin["collisions"] == 0
    lost_at = [(t, s["lost"] >> 2 & 1, vsim.element(s["thr"], 2, 8)) for t, s in r.snaps]
    # snapshots are taken at each SoC: what the previous cycle's PRes left behind
    misses = [t for t, _, _ in lost_at if mute < t <= unmute]
    assert len(misses) == 4                      # cycles 3..6 polled while muted
    flags = [lost for t, lost, _ in lost_at]
    thr = [th for t, _, th in lost_at]
    # SoC k snapshot shows cycle k-1: cycles 3 and 4 missed -> lost from the SoC of cycle 5
    assert flags[:5] == [0] * 5 and flags[5:8] == [1, 1, 1] and flags[8:] == [0] * 4
    assert thr[4] == 8 and thr[5] == 16
    assert vsim.element(fin["loss_events"], 2) == 1
    assert vsim.element(fin["pres_miss"], 2) == 4
    for i in (0, 1, 3, 4):
        assert vsim.element(fin["pres_miss"], i) == 0
    assert fin["soc_period_min"] == fin["soc_period_max"] == CYCLE


def test_cycle_too_short_flagged(model):
    """5 CNs need 6902 clocks = 138.04 us, exactly frames.min_cycle_us (SoC, 5 x (PReq, 2 hub
    hops, IFG, PRes), SoA, each frame with its IFG): the exact fit runs clean, one clock
    less overruns every cycle."""
    fit = round(frames.min_cycle_us(N, hub_delay_ns=23 * 20) * 50)
    assert fit == 6902
    ok = vsim.run(model, 8 * fit, [(0, "cycle_ticks", fit)]).final
    assert ok["cycle_overrun"] == 0 and ok["soc_period_min"] == ok["soc_period_max"] == fit
    for i in range(N):
        assert vsim.element(ok["pres_miss"], i) == 0
    fin = vsim.run(model, 8 * fit, [(0, "cycle_ticks", fit - 1)]).final
    assert fin["cycle_overrun"] >= 6 and fin["late"] == 1
    assert fin["soc_period_max"] > fit - 1
