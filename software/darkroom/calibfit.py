"""Lighthouse calibration fitting (thesis 3.4.2 "Calibration", the ten OOTX-style
parameters per station: phase, tilt, curve, gibphase, gibmag for both axes).

(a) :func:`fit_known_points` - sensors at *known* station-frame positions, e.g. the thesis'
    planar calibration object (Fig. 3.8, :func:`board_object`) placed at measured poses
    in front of the station: the ten parameters are fitted so that the model's predicted
    angles match the measured ones (``least_squares``, bounded by ``bundle.CAL_RANGE``).
(b) :func:`fit_from_motion` - a known object moved through the volume: poses are first
    estimated per frame with the current calibration (thesis: MLPE per frame), then the
    calibration of the stations and all frame motion states are fitted jointly
    (:func:`software.darkroom.bundle.bundle`), outliers rejected.

Both report per parameter the estimate, its 1-sigma (Gauss-Newton covariance), whether it
hit the search range, and the RMS angle residual; :func:`angle_error` gives the error of a
fitted calibration as the RMS difference of predicted angles over a field of view (the
quantity that matters for tracking, insensitive to the gibphase/gibmag trade-off when
gibmag is small).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from .bundle import CAL_NAMES, CAL_RANGE, bundle, cal_to_vec, initial_frames, make_frames, vec_to_cal
from .calibration import StationCal
from .objects import TrackedObject


@dataclass
class CalFit:
    """One station's fitted calibration: ``vec``/``sigma`` (10,) in the bundle layout (rad),
    ``rms`` angle residual (rad), ``n`` samples used, ``at_bound`` (10,) bool, ``method``."""

    station: int
    cal: StationCal
    vec: np.ndarray
    sigma: np.ndarray
    rms: float
    n: int
    at_bound: np.ndarray
    method: str

    def table(self, truth=None):
        """Human-readable report; with ``truth`` (StationCal) also the errors."""
        tv = None if truth is None else cal_to_vec(truth)
        lines = [f"station {'AB'[self.station]} ({self.method}): rms {self.rms * 1e6:.1f} urad over {self.n} angles",
                 "param      estimate[rad]   1-sigma     range       " + ("truth        error" if tv is not None else "")]
        for i, nm in enumerate(CAL_NAMES):
            s = (f"{nm:8s} {self.vec[i]:+13.6f} {self.sigma[i]:11.2e}   +-{CAL_RANGE[i]:.2f}"
                 f"{' AT BOUND' if self.at_bound[i] else '         '}")
            if tv is not None:
                s += f"  {tv[i]:+11.6f} {self.vec[i] - tv[i]:+10.2e}"
            lines.append(s)
        c = self.cal
        lines.append(f"as OOTX: phase {np.round(c.phase, 6).tolist()} tilt {np.round(c.tilt, 6).tolist()} "
                     f"curve {np.round(c.curve, 6).tolist()} gibphase {np.round(c.gibphase, 4).tolist()} "
                     f"gibmag {np.round(c.gibmag, 6).tolist()}")
        return "\n".join(lines)


def board_object(oid="board", cols=6, rows=5, pitch=0.08):
    """Planar calibration object (thesis Fig. 3.8): a cols x rows grid of sensors, ``pitch``
    m apart, in the object's x-y plane, all normals +z (towards the station it faces)."""
    x = (np.arange(cols) - (cols - 1) / 2) * pitch
    y = (np.arange(rows) - (rows - 1) / 2) * pitch
    pts = np.array([[a, b, 0.0] for b in y for a in x])
    return TrackedObject(oid, pts, np.tile([0.0, 0.0, 1.0], (len(pts), 1)))


def _bound_flags(x):
    return np.abs(x) > CAL_RANGE * 0.999


def fit_known_points(P_station, axis, angle, model, station=0, x0=None, loss="soft_l1", f_scale=1e-3):
    """(a) Calibration of one station from samples of sensors at known station-frame
    positions P_station (K,3) m, with their axis (K,) and measured angle (K,) rad.

    Starts at zero calibration (or ``x0``, a bundle-layout vector); returns CalFit."""
    P = np.atleast_2d(np.asarray(P_station, float))
    axis = np.asarray(axis, int)
    angle = np.asarray(angle, float)
    rows = np.arange(len(P))

    def resid(x):
        return model.project(P, vec_to_cal(x))[rows, axis] - angle

    x0 = np.zeros(10) if x0 is None else np.clip(x0, -CAL_RANGE * 0.99, CAL_RANGE * 0.99)
    sol = least_squares(resid, x0, bounds=(-CAL_RANGE, CAL_RANGE), loss=loss, f_scale=f_scale,
                        method="trf", x_scale="jac", xtol=1e-12, ftol=1e-12)
    r = resid(sol.x)
    J = sol.jac
    s2 = np.sum(r ** 2) / max(1, len(r) - 10)
    sigma = np.sqrt(np.diag(np.linalg.pinv(J.T @ J)) * s2)
    return CalFit(station, vec_to_cal(sol.x), sol.x, sigma, float(np.sqrt(np.mean(r ** 2))), len(r),
                  _bound_flags(sol.x), "known points")


def fit_from_motion(points, obs, times, stations, model, fit=(0, 1), frame_s=2 / 30, estimator="mlpe",
                    iterations=2):
    """(b) Calibration of stations ``fit`` from a moving object of known geometry
    (points (N,3), obs/times: all its samples). Per-frame poses with the stations' current
    calibration (``None`` = start uncalibrated), then joint refinement of calibration and
    frame states; repeated ``iterations`` times (poses re-estimated with the new
    calibration). Returns ({station: CalFit}, BundleResult)."""
    from .lighthouse import Station
    sts = [Station(s.index, s.R, s.t, s.cal, s.name, s.ootx_id) for s in stations]
    frames = make_frames(times, frame_s)
    res = None
    for _ in range(iterations):
        R0, t0 = initial_frames(points, obs, times, frames, sts, model, estimator)
        res = bundle(points, obs, times, frames, sts, model, R0, t0, fit_cal=tuple(fit))
        for s in sts:
            if s.index in res.cals:
                s.cal = res.cals[s.index]
    n = int(res.inliers.sum())
    fits = {k: CalFit(k, res.cals[k], res.cal_vec[k], res.cal_sigma[k], res.rms,
                      int(np.sum(res.inliers & (obs.station == k))), _bound_flags(res.cal_vec[k]),
                      f"moving object, {len(frames.t_ref)} frames, {n} inlier angles") for k in fit}
    return fits, res


def fov_points(az_deg=60.0, el_deg=45.0, n=25):
    """Station-frame unit directions on an az x el grid (+-az_deg, +-el_deg)."""
    az = np.radians(np.linspace(-az_deg, az_deg, n))
    el = np.radians(np.linspace(-el_deg, el_deg, n))
    A, E = np.meshgrid(az, el)
    return np.stack([np.sin(A) * np.cos(E), np.sin(E), -np.cos(A) * np.cos(E)], -1).reshape(-1, 3)


def angle_error(cal, truth, model, az_deg=60.0, el_deg=45.0):
    """RMS (rad) over an az x el field of view of the angle difference predicted by two
    calibrations - the tracking-relevant error of a fitted calibration."""
    P = fov_points(az_deg, el_deg)
    d = model.project(P, cal) - model.project(P, truth)
    return float(np.sqrt(np.mean(d ** 2)))


def board_poses(station, distances=(1.5, 2.5), az_deg=(-30.0, 0.0, 30.0), el_deg=(-20.0, 20.0)):
    """World poses (R, t) of the board facing ``station`` (normal towards it) at each
    distance (m) x azimuth x elevation (deg) in the station frame - the 'known poses' of
    strategy (a); several poses spread over the field of view make all ten parameters
    observable (a single pose covers a few degrees only, the thesis' failure)."""
    out = []
    for d in distances:
        for az in np.radians(az_deg):
            for el in np.radians(el_deg):
                u = np.array([np.sin(az) * np.cos(el), np.sin(el), -np.cos(az) * np.cos(el)])
                z = -u                      # board normal points back at the station
                x = np.cross([0.0, 1.0, 0.0], z)
                x /= np.linalg.norm(x)
                R_s = np.column_stack([x, np.cross(z, x), z])   # board -> station frame
                out.append((station.R @ R_s, station.R @ (d * u) + station.t))
    return out
