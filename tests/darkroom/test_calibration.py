import numpy as np
import pytest

from software.darkroom.calibration import MODELS, StationCal, get_model
from software.darkroom.lighthouse import plane_angles, ray_from_angles
from software.darkroom.scenarios import CAL_B

GOLDEN_CAL = StationCal(phase=(0.0228424072265625, 0.0290985107421875),
                        tilt=(-0.00945281982421875, -0.00785064697265625),
                        curve=(0.0023136138916015625, 0.0020542144775390625),
                        gibphase=(1.810546875, -1.1767578125),
                        gibmag=(0.0206146240234375, -0.01227569580078125))


def test_libsurvive_golden_vector():
    P = np.array([[0.6626900065515442, -1.4600844631038516, -2.2421641136382124]])
    x, y = get_model("libsurvive").project(P, GOLDEN_CAL)[0]
    assert x == pytest.approx(1.2759991100686086 - np.pi / 2, abs=1e-9)
    assert y == pytest.approx(0.97860273679241472 - np.pi / 2, abs=1e-9)


@pytest.mark.parametrize("name", sorted(MODELS))
def test_frame_convention_zero_calibration(name):
    m = get_model(name)
    a = m.project(np.array([[0.0, 1.0, -1.0], [1.0, 0.0, -1.0]]), StationCal())
    np.testing.assert_allclose(a, [[0, np.pi / 4], [-np.pi / 4, 0]], atol=1e-12)


@pytest.mark.parametrize("name", sorted(MODELS))
def test_undistort_inverts_project(name):
    """One model: the inverse used for rays is the exact inverse of the forward model."""
    rng = np.random.default_rng(3)
    P = np.c_[rng.uniform(-1.5, 1.5, (200, 2)), -rng.uniform(1, 4, 200)]
    m = get_model(name)
    uv = m.undistort(m.project(P, CAL_B), CAL_B)
    np.testing.assert_allclose(uv, P[:, :2] / -P[:, 2:], atol=1e-10)


def test_thesis_ray_planes_roundtrip():
    rng = np.random.default_rng(4)
    P = np.c_[rng.uniform(-1, 1, (50, 2)), -rng.uniform(1, 3, 50)]
    a = plane_angles(P, 0.02, -0.015)
    r = ray_from_angles(a[:, 0], a[:, 1], 0.02, -0.015)
    np.testing.assert_allclose(r, P / np.linalg.norm(P, axis=1, keepdims=True), atol=1e-12)


def test_calibration_changes_angles_by_phase_order():
    P = np.array([[0.0, 0.0, -2.0]])
    base = get_model("libsurvive").project(P, StationCal())
    ph = get_model("libsurvive").project(P, StationCal(phase=(0.01, -0.02)))
    np.testing.assert_allclose(ph - base, [[-0.01, 0.02]], atol=1e-12)


def test_bad_calibration_rejected():
    with pytest.raises(ValueError, match="phase"):
        StationCal(phase=(0.1,))
    with pytest.raises(ValueError, match="unknown lighthouse model"):
        get_model("foo")
