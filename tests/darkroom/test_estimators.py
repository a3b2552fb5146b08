import numpy as np
import pytest

from software.darkroom.calibration import get_model
from software.darkroom.estimators import estimate, triangulate_sensors
from software.darkroom.scenarios import box_object, random_poses, sphere_object, two_stations

from .helpers import errors, observe

ST = two_stations()
MODEL = get_model("libsurvive")
OBJ = sphere_object(radius=0.08)
POSES = random_poses(6, seed=11)


@pytest.mark.parametrize("name", ["tpe", "mlpe", "epnp"])
@pytest.mark.parametrize("refine", [False, True])
def test_recovers_pose_noiseless(name, refine):
    done = 0
    for R, t in POSES:
        obs = observe(ST, OBJ, R, t)
        p = estimate(name, OBJ.points, obs, ST, MODEL, refine=refine)
        if p is None:  # TPE needs 4 sensors seen by both stations; not every pose has them
            assert name == "tpe"
            continue
        dp, dr = errors(p, R, t)
        # EPnP alone is a single-station closed form: looser; everything else exact-ish
        tol = (1e-6, 1e-4) if refine or name != "epnp" else (5e-3, 1.0)
        assert dp < tol[0] and dr < tol[1], (name, refine, dp, dr)
        done += 1
    assert done >= 3


@pytest.mark.parametrize("name", ["tpe", "mlpe", "epnp"])
def test_recovers_pose_with_noise(name):
    errs = []
    for R, t in POSES:
        obs = observe(ST, OBJ, R, t, noise=65e-6, seed=5)
        p = estimate(name, OBJ.points, obs, ST, MODEL)
        if p is not None:
            errs.append(errors(p, R, t))
    e = np.array(errs)
    assert len(e) >= 3
    assert np.sqrt(np.mean(e[:, 0] ** 2)) < 1e-3      # < 1 mm at ~3 m with 65 urad noise
    assert np.sqrt(np.mean(e[:, 1] ** 2)) < 0.5       # deg, 16 cm sphere


def test_triangulation_positions():
    R, t = POSES[0]
    obs = observe(ST, OBJ, R, t)
    ids, pw, miss = triangulate_sensors(obs, ST, MODEL)
    assert len(ids) >= 2
    np.testing.assert_allclose(pw, OBJ.points[ids] @ R.T + t, atol=1e-9)
    assert np.all(miss < 1e-9)


def test_mlpe_single_station_and_few_angles():
    obj = box_object(size=(0.2, 0.15, 0.1))
    R, t = np.eye(3), POSES[1][1]
    obs = observe(ST[:1], obj, R, t)   # one station only: TPE impossible, MLPE works
    assert len(obs) >= 12
    assert estimate("tpe", obj.points, obs, ST[:1], MODEL) is None
    p = estimate("mlpe", obj.points, obs, ST[:1], MODEL)
    assert errors(p, R, t)[0] < 1e-5   # one station: depth is the weak direction
    few = obs.subset(np.arange(8))      # 8 angles: needs a guess, then refines
    assert estimate("mlpe", obj.points, few, ST[:1], MODEL) is None
    g = estimate("mlpe", obj.points, few, ST[:1], MODEL, guess=(R, t + 0.01))
    assert errors(g, R, t)[0] < 1e-5


def test_calibrated_beats_uncalibrated_in_simulation():
    """Stations with OOTX values; tracking with the model vs ignoring the calibration."""
    err = {}
    for m in ("libsurvive", "none"):
        e = [errors(estimate("mlpe", OBJ.points, observe(ST, OBJ, R, t, noise=65e-6), ST, get_model(m)), R, t)[0]
             for R, t in POSES]
        err[m] = np.sqrt(np.mean(np.square(e)))
    assert err["libsurvive"] < 1e-3 < 20e-3 < err["none"]


def test_unknown_estimator():
    with pytest.raises(ValueError, match="unknown estimator"):
        estimate("foo", OBJ.points, None, ST, MODEL)
