"""Station poses from a static object, refinement from motion, the stations file, and the
comparison with libsurvive's station poses on the real recording."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from software.darkroom.bundle import samples_to_obs
from software.darkroom.calibration import get_model
from software.darkroom.recfile import read_libsurvive_config, stations_from_config
from software.darkroom.scenarios import box_object, two_stations, wander
from software.darkroom.sim import Simulator, static
from software.darkroom.stationpose import (compare_stations, from_static_object, merge_objects,
                                           refine_from_motion, save_stations)

M = get_model("libsurvive")


def _obs(sim, duration):
    hits = sim.run(0.0, duration)
    return samples_to_obs([(h.t, h.sensor, h.station, h.axis, h.angle) for h in hits])


def test_static_object_recovers_known_setup():
    truth = two_stations()
    obj = box_object(size=(0.5, 0.4, 0.3))
    pose = (Rotation.from_euler("z", 20, degrees=True).as_matrix(), np.array([0.0, 2.5, 1.0]))
    obs, _ = _obs(Simulator(truth, [obj], {obj.id: static(*pose)}, noise_rad=65e-6, seed=1), 1.0)
    blank = [type(s)(s.index, np.eye(3), np.zeros(3), s.cal) for s in truth]   # poses unknown
    est, rms = from_static_object(obj.points, obs, blank, M, pose)
    d = compare_stations(est, truth)
    print(d)
    assert len(est) == 2 and max(rms.values()) < 80e-6
    for k in (0, 1):   # one station, 0.5 m object at 3 m, 30 cycles: depth is the weak axis
        assert d[k]["pos_mm"] < 2.0 and d[k]["rot_deg"] < 0.05


def test_refine_from_motion_recovers_perturbed_station():
    truth = two_stations()
    obj = box_object(size=(0.5, 0.4, 0.3))
    obs, times = _obs(Simulator(truth, [obj], {obj.id: wander()}, noise_rad=65e-6, seed=2), 2.0)
    bad = two_stations()
    bad[1].R = Rotation.from_euler("xyz", [1.0, -0.5, 0.8], degrees=True).as_matrix() @ bad[1].R
    bad[1].t = bad[1].t + [0.03, -0.02, 0.04]
    before = compare_stations(bad, truth)[1]
    est, res = refine_from_motion(obj.points, obs, times, bad, M, fixed=0)
    after = compare_stations(est, truth)
    print(before, after)
    assert after[0]["pos_mm"] == 0.0    # the gauge station is not moved
    assert after[1]["pos_mm"] < 3.0 and after[1]["rot_deg"] < 0.05
    assert res.rms < 70e-6


def test_stations_file_roundtrip(tmp_path):
    st = two_stations()
    f = save_stations(tmp_path / "stations.json", st)
    back = stations_from_config(read_libsurvive_config(f), f)
    d = compare_stations(back, st)
    assert d[0]["pos_mm"] < 1e-9 and d[1]["rot_deg"] < 1e-6
    assert back[1].cal == st[1].cal


def _static_parts(session, devs):
    parts = []
    for dev in devs:
        ref = session.reference(dev)
        s = session.samples[dev]
        obs, _ = samples_to_obs(s[s.t >= ref[0, 0]])
        q = ref[:, 4:8] * np.sign(ref[:, 4:8] @ ref[0, 4:8])[:, None]
        pose = (Rotation.from_quat(q.mean(0), scalar_first=True).as_matrix(), np.median(ref[:, 1:4], 0))
        parts.append((session.objects[dev].points, obs, pose))
    return parts


def test_station_poses_vs_libsurvive(session):
    """Both static devices at libsurvive's POSE define the world; each station's pose from
    its own angles. Measured: A 62 mm / 1.33 deg, B 9 mm / 0.30 deg, B-from-A 57 mm /
    1.50 deg (HMD alone: A 82 mm / 1.5 deg, B 30 mm / 0.8 deg)."""
    P, O = merge_objects(_static_parts(session, ("HMD", "T20")))
    est, rms = from_static_object(P, O, session.stations, M)
    d = compare_stations(est, session.stations)
    print(d, rms)
    assert d[0]["pos_mm"] < 95 and d[0]["rot_deg"] < 2.0
    assert d[1]["pos_mm"] < 15 and d[1]["rot_deg"] < 0.5
    assert d["relative"]["pos_mm"] < 90 and d["relative"]["rot_deg"] < 2.3
    assert max(rms.values()) < 0.5e-3
