"""Sensor-position self-calibration recovers perturbed sensor positions, rejects outliers."""
import numpy as np

from software.darkroom.bundle import samples_to_obs
from software.darkroom.calibration import get_model
from software.darkroom.estimators import kabsch
from software.darkroom.objects import TrackedObject, load_objects, save_objects
from software.darkroom.scenarios import sphere_object, two_stations, wander
from software.darkroom.selfcal import self_calibrate
from software.darkroom.sim import Simulator


def _rigid_rmse_mm(P, Q):
    R, t = kabsch(P, Q)
    return float(np.sqrt(np.mean(np.sum((P @ R.T + t - Q) ** 2, 1))) * 1e3)


def test_selfcal_recovers_perturbed_positions(tmp_path):
    st = two_stations()
    cfg = sphere_object(n=16, radius=0.08)
    rng = np.random.default_rng(4)
    true = TrackedObject(cfg.id, cfg.points + rng.normal(0, 2e-3, cfg.points.shape), cfg.normals)
    hits = Simulator(st, [true], {true.id: wander()}, noise_rad=65e-6, seed=3).run(0.0, 2.0)
    rows = np.array([(h.t, h.sensor, h.station, h.axis, h.angle) for h in hits])
    bad = rng.random(len(rows)) < 0.02   # 2 % reflections: 2-20 mrad off
    rows[bad, 4] += rng.choice([-1, 1], bad.sum()) * rng.uniform(2e-3, 2e-2, bad.sum())
    obs, times = samples_to_obs(rows)
    r = self_calibrate(cfg, obs, times, st, get_model("libsurvive"))
    ok = r.n_angles >= 20
    before = _rigid_rmse_mm(cfg.points[ok], true.points[ok])
    after = _rigid_rmse_mm(r.object.points[ok], true.points[ok])
    print(f"{ok.sum()} sensors calibrated: {before:.2f} -> {after:.2f} mm; outliers {r.outliers} of {bad.sum()}")
    assert ok.sum() >= 8 and before > 2.0 and after < 0.6
    assert abs(r.outliers - bad.sum()) <= 0.1 * bad.sum()   # the injected reflections, not more
    np.testing.assert_array_equal(r.object.points[~ok], cfg.points[~ok])   # unseen: unchanged
    f = save_objects([r.object], tmp_path / "cal.yaml")
    np.testing.assert_allclose(load_objects(tmp_path / "cal.yaml")[0].points, r.object.points)
