"""Sensor-position self-calibration of a tracked object from a recording (thesis DarkRoom
button S): the object is moved in front of calibrated stations at known poses; its sensor
positions and one motion state per frame are fitted jointly to all angles
(:func:`software.darkroom.bundle.bundle`), with a robust loss and outlier rejection
(reflections / mis-hits beyond 5 robust sigmas are dropped before the final fit).

Gauge: the object frame is only defined up to a rigid motion; a weak prior (default 5 mm
1-sigma) towards the configured positions fixes it, and the result is finally aligned to
the configured positions by a Kabsch fit (so poses tracked with the new config stay in the
old object frame). Sensors seen fewer than ``min_angles`` times keep their configured
position. The scale comes from the stations' known baseline.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .bundle import bundle, initial_frames, make_frames
from .estimators import kabsch
from .objects import TrackedObject


@dataclass
class SelfCalResult:
    """object: the calibrated TrackedObject; moved (N,) m per sensor vs the config;
    n_angles (N,) inlier angles per sensor; outliers: rejected sample count; rms rad."""

    object: TrackedObject
    moved: np.ndarray
    n_angles: np.ndarray
    outliers: int
    rms: float


MIN_SAMPLES = 100      # fewer angles of an object than this: refused, not fitted
MIN_ANGLES = 20        # a sensor with fewer inlier angles keeps its configured position


def self_calibrate_samples(obj, samples, stations, model, source="", **kw):
    """:func:`self_calibrate` of ``obj`` on its rows among tracker samples (t, obj, sensor,
    station, axis, angle); DarkRoomError when it has fewer than MIN_SAMPLES."""
    from .bundle import object_obs
    from .errors import DarkRoomError
    obs, times = object_obs(samples, obj.id)
    if len(times) < MIN_SAMPLES:
        raise DarkRoomError(f"{source + ': ' if source else ''}object {obj.id!r} has only {len(times)} samples "
                            f"(self-calibration needs {MIN_SAMPLES})")
    return self_calibrate(obj, obs, times, stations, model, **kw)


def self_calibrate(obj, obs, times, stations, model, frame_s=2 / 30, estimator="mlpe", min_angles=MIN_ANGLES,
                   point_prior=5e-3):
    """Fit ``obj``'s sensor positions from its samples (Obs + times (K,) s) seen by
    ``stations`` (poses and calibration known). Returns SelfCalResult."""
    frames = make_frames(times, frame_s)
    R0, t0 = initial_frames(obj.points, obs, times, frames, stations, model, estimator)
    res = bundle(obj.points, obs, times, frames, stations, model, R0, t0, fit_points=True,
                 point_prior=point_prior)
    n = np.bincount(obs.sensor[res.inliers], minlength=len(obj)).astype(int)
    P = np.where((n >= min_angles)[:, None], res.points, obj.points)
    ok = n >= min_angles
    R, t = kabsch(P[ok], obj.points[ok])   # remove the residual rigid gauge drift
    P = np.where(ok[:, None], P @ R.T + t, obj.points)
    new = TrackedObject(obj.id, P, obj.normals, obj.channels)
    return SelfCalResult(new, np.linalg.norm(P - obj.points, axis=1), n,
                         int(np.sum(~res.inliers & np.isfinite(res.residuals))), res.rms)
