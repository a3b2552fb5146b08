"""Lighthouse calibration fitting: (a) planar board at known poses, (b) moving object."""
import numpy as np
import pytest

from software.darkroom.bundle import CAL_NAMES, cal_to_vec, samples_to_obs, vec_to_cal
from software.darkroom.calibfit import angle_error, board_object, board_poses, fit_from_motion, fit_known_points
from software.darkroom.calibration import StationCal, get_model
from software.darkroom.scenarios import CAL_A, CAL_B, box_object, two_stations, wander
from software.darkroom.sim import Simulator, static

M = get_model("libsurvive")
BOARD = board_object()


def board_samples(station, poses, cycles=4, seed=0):
    """Station-frame sensor positions, axes, noisy angles of the board at known poses."""
    P, ax, an = [], [], []
    for i, (R, t) in enumerate(poses):
        sim = Simulator([station], [BOARD], {BOARD.id: static(R, t)}, noise_rad=65e-6, seed=seed + i)
        hits = sim.run(0.0, cycles * 4 / 120)
        P.append(station.to_station(BOARD.points[[h.sensor for h in hits]] @ R.T + t))
        ax += [h.axis for h in hits]
        an += [h.angle for h in hits]
    return np.vstack(P), np.array(ax), np.array(an)


@pytest.mark.parametrize("k,truth", [(0, CAL_A), (1, CAL_B)])
def test_board_fit_recovers_parameters(k, truth):
    st = two_stations()[k]
    f = fit_known_points(*board_samples(st, board_poses(st)), M, station=k)
    err = f.vec - cal_to_vec(truth)
    print(f.table(truth))
    # stated tolerance: every parameter within 5 sigma of its own reported uncertainty
    # and within 100 urad; the tracking-relevant angle error over +-60 x 45 deg < 20 urad
    assert np.all(np.abs(err) < 5 * f.sigma + 1e-6), dict(zip(CAL_NAMES, err))
    assert np.all(np.abs(err) < 1e-4)
    assert angle_error(f.cal, truth, M) < 20e-6
    assert 55e-6 < f.rms < 75e-6 and not f.at_bound.any()   # residual = the 65 urad noise


def test_single_board_pose_is_ill_conditioned():
    """Thesis: one board pose covers a small field of view - the fit is only valid there."""
    st = two_stations()[0]
    one = fit_known_points(*board_samples(st, board_poses(st, (2.0,), (0.0,), (0.0,)), cycles=20), M)
    many = fit_known_points(*board_samples(st, board_poses(st)), M)
    assert np.max(one.sigma) > 10 * np.max(many.sigma)
    assert angle_error(one.cal, CAL_A, M) > 5 * angle_error(many.cal, CAL_A, M)
    # inside the board's own +-5 deg the single-pose fit is still good
    assert angle_error(one.cal, CAL_A, M, 5, 5) < 0.1 * angle_error(None, CAL_A, M, 5, 5)


def test_fit_from_motion_recovers_the_angle_model():
    """(b) both stations start uncalibrated; a 0.5 m box wanders for 4 s. Measured angle
    error over +-60 x 45 deg: ~1 mrad of 61 (A) / 15 (B) mrad uncalibrated; the single
    parameters are weakly determined (phase trades against the frame poses), so the
    stated tolerance is on the angle model and on the reported sigmas."""
    st = two_stations()
    obj = box_object(size=(0.5, 0.4, 0.3))
    sim = Simulator(st, [obj], {obj.id: wander()}, noise_rad=65e-6, seed=3)
    hits = sim.run(0.0, 4.0)
    obs, times = samples_to_obs([(h.t, h.sensor, h.station, h.axis, h.angle) for h in hits])
    fits, res = fit_from_motion(obj.points, obs, times, two_stations(calibrated=False), M, iterations=1)
    assert res.rms < 70e-6
    for k, truth in ((0, CAL_A), (1, CAL_B)):
        e = angle_error(fits[k].cal, truth, M)
        print(f"station {k}: angle error {e * 1e6:.0f} urad (uncalibrated {angle_error(None, truth, M) * 1e6:.0f})")
        assert e < 2.5e-3 and e < 0.1 * angle_error(None, truth, M)
        err = fits[k].vec - cal_to_vec(truth)
        assert np.all(np.abs(err) < 5 * fits[k].sigma + 2e-4)


def test_cal_vector_roundtrip_canonical_sign():
    c = StationCal(phase=(0.01, -0.02), tilt=(0.001, 0.002), curve=(0.003, -0.004),
                   gibphase=(0.5, 0.024), gibmag=(0.01, -0.004))
    back = vec_to_cal(cal_to_vec(c))
    assert back.gibmag[1] > 0 and abs(back.gibphase[1] - (0.024 - np.pi)) < 1e-12
    P = np.array([[0.3, -0.2, -2.0], [-0.5, 0.4, -3.0]])
    np.testing.assert_allclose(M.project(P, back), M.project(P, c), atol=1e-15)
