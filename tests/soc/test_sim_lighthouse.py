"""Lighthouse decoders inside the Verilator SoC, lit by the virtual lighthouse pair (lhplayer
sim module playing sim/lighthouse's pulse schedule): hits reach the firmware with the angles
the scene dictates."""
import re

from soc.base import SYS_CLK_HZ
from tests.soc.conftest import SENSORS

FIFO_DEPTH = 16      # cores/lighthouse/top.py's default for 8 sensors: max(16, 2 x sensors)

HIT = re.compile(r"^(\d+) sensor\s+(\d+) ([AB]) axis (\d) (valid  |INVALID)\s+(\d+) ticks", re.M)


def test_hits_match_the_virtual_scene(console, sim_build):
    from targets.sim import lighthouse_scene
    _, truth = lighthouse_scene(SENSORS)          # the same deterministic scene the build plays
    expected = {}
    for h in truth["hits"]:
        expected.setdefault((h["sensor"], h["station"], h["axis"]), []).append(h["angle"])

    table = console.command("lh table 30", timeout=120)
    m = re.search(r"locked 1, hits (\d+), lost (\d+)", table)
    assert m and int(m.group(1)) > 0, table
    # nothing drains the 16-entry hit FIFO before `lh hits`: a hit is lost only when it is full
    assert int(m.group(2)) == 0 or int(m.group(1)) == FIFO_DEPTH, table
    hits = HIT.findall(console.command("lh hits 16", timeout=60))
    # The oldest sweep in the FIFO may be the one whose sync acquired the lock: that sync is
    # not yet certain (cores/lighthouse/sync.py), so its hits are INVALID by design - at most
    # one sweep of the sensors. Every later hit must be valid and right.
    lead = next((i for i, h in enumerate(hits) if h[4].strip() == "valid"), len(hits))
    assert lead <= SENSORS, hits[:lead]
    hits = hits[lead:]
    assert len(hits) >= 8
    for ts, sensor, station, axis, valid, ticks in hits:
        key = (int(sensor), 0 if station == "A" else 1, int(axis))
        assert valid.strip() == "valid"
        assert min(abs(int(ticks) - a) for a in expected[key]) <= 2, key
    # A sensor's hits of one station and axis come one full two-station cycle (33.3 ms) apart.
    by_key = {}
    for ts, sensor, station, axis, *_ in hits:
        by_key.setdefault((sensor, station, axis), []).append(int(ts))
    gaps = [b - a for t in by_key.values() for a, b in zip(t, t[1:])]
    for g in gaps:
        assert abs(g - SYS_CLK_HZ / 30) < 2000
    rejects = console.command("lh rejects")
    assert "glitch 0 long 0" in rejects
    # the sweeps the gateware refused to reference are counted, not silently dropped
    assert re.search(r"uncertain \d+ missed \d+", rejects), rejects


def test_lh_command_errors(console):
    assert f"is not 'any' or a sensor 0..{SENSORS - 1}" in console.command(f"lh src {SENSORS}")
    assert "usage: lh" in console.command("lh frobnicate")
