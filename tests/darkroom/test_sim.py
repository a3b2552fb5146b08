import numpy as np
import pytest

from software.darkroom import words as W
from software.darkroom.inputs import PacketParser, SensorMap, WordDecoder
from software.darkroom.objects import assign_channels
from software.darkroom.scenarios import CAL_A, random_poses, sphere_object, two_stations
from software.darkroom.sim import SLOT_S, Simulator, hits_to_words, static, words_to_packets

R0, T0 = random_poses(1, seed=3)[0]


def _sim(**kw):
    obj = assign_channels([sphere_object()])[0]
    return obj, Simulator(two_stations(), [obj], {obj.id: static(R0, T0)}, **kw)


def test_each_hit_has_its_own_time_in_its_slot():
    obj, sim = _sim()
    hits = sim.run(0.0, 4 * SLOT_S)
    slots = {(0, 0): 0, (0, 1): 1, (1, 0): 2, (1, 1): 3}
    for h in hits:
        k = slots[(h.station, h.axis)]
        # hit time = slot start + sweep time of its angle
        assert h.t == pytest.approx(k * SLOT_S + (h.angle + np.pi / 2) / np.pi * SLOT_S, abs=1e-12)
    assert len({h.t for h in hits}) == len(hits)
    assert {(h.station, h.axis) for h in hits} == set(slots)


def test_back_facing_sensors_are_not_seen():
    obj, sim = _sim()
    hits = sim.run(0.0, 4 * SLOT_S)
    st = {s.index: s for s in two_stations()}
    for h in hits:
        n = R0 @ obj.normals[h.sensor]
        p = R0 @ obj.points[h.sensor] + T0
        assert n @ (st[h.station].t - p) > 0
    seen0 = {h.sensor for h in hits if h.station == 0}
    assert 0 < len(seen0) < len(obj)   # a sphere hides its far side


def test_words_and_packets_match_the_fpga_format():
    obj, sim = _sim(noise_rad=65e-6)
    hits = sim.run(0.0, 8 * SLOT_S)
    t_us, w = hits_to_words(hits, [obj])
    f = W.decode(w)
    assert np.all(f["valid"] == 1)
    np.testing.assert_array_equal(f["sensor"], [obj.channels[h.sensor] for h in hits])
    np.testing.assert_allclose(W.ticks_to_angle(f["ticks"]), [h.angle for h in hits], atol=np.pi / 416666)
    for ts in (True, False):
        p, dec = PacketParser(), WordDecoder(SensorMap.from_objects([obj]))
        out = []
        for pk in words_to_packets(t_us, w, timestamped=ts):
            assert len(pk) != 32 if ts else len(pk) == 32
            out += dec.decode(*p.parse(pk, 0.0))
        assert len(out) == len(hits)
        if ts:
            np.testing.assert_allclose([o[0] for o in out], [h.t for h in hits], atol=1e-6)


def test_changes_while_running():
    obj, sim = _sim()
    a = sim.sweep(0.0, 0, 0)
    sim.set_calibration(0, None)
    b = sim.sweep(0.0, 0, 0)
    # phase of CAL_A axis 0 is the dominant difference
    assert np.median([x.angle - y.angle for x, y in zip(b, a)]) == pytest.approx(CAL_A.phase[0], abs=5e-3)
    sim.set_trajectory(obj.id, static(R0, T0 + [0.1, 0, 0]))
    c = sim.sweep(0.0, 0, 0)
    assert np.all(np.abs([x.angle - y.angle for x, y in zip(c, b)]) > 1e-3)


def test_moving_object_interleaving():
    obj = assign_channels([sphere_object()])[0]
    v = np.array([1.0, 0, 0])  # 1 m/s
    sim = Simulator(two_stations(), [obj], {obj.id: lambda t: (R0, T0 + v * t)})
    h0 = sim.sweep(0.0, 0, 0)
    h1 = sim.sweep(4 * SLOT_S, 0, 0)  # same sweep one cycle later: object moved 33 mm
    assert np.median([b.angle - a.angle for a, b in zip(h0, h1)]) != pytest.approx(0, abs=5e-3)


def test_bad_parameters():
    with pytest.raises(ValueError, match="trajectory"):
        Simulator(two_stations(), [sphere_object()], {})
    with pytest.raises(ValueError, match="noise"):
        _sim(noise_rad=-1)
