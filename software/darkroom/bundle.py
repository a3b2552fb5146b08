"""Joint least-squares over a recording ("bundle adjustment") shared by the lighthouse
calibration fit (``calibfit``), the station-pose refinement (``stationpose``) and the
sensor self-calibration (``selfcal``).

Unknowns, each optional: the ten calibration parameters of chosen stations, the pose of
chosen stations, the object's sensor positions, and one motion state per frame (pose at
the frame's reference time, plus constant angular / linear velocity when ``motion`` is on,
the model of :mod:`software.darkroom.motion`). Every angle sample is predicted at its own
timestamp. ``scipy.optimize.least_squares`` with a sparse Jacobian pattern (frames only
touch their own samples) and a robust soft-L1 loss; outliers (reflections, mis-hits) are
then rejected at ``reject_k`` robust sigmas and the fit repeated on the inliers.

Calibration vector per station (10,), rad: phase0, phase1, tilt0, tilt1, curve0, curve1,
gc0, gc1, gs0, gs1 with (gc, gs) = gibmag * (cos gibphase, sin gibphase) - the gibbous
term gibmag cos(a + gibphase) = gc cos a - gs sin a is linear in (gc, gs) and has no
phase wrap or sign ambiguity (gibmag < 0 is the same as gibphase + pi).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import lil_matrix
from scipy.spatial.transform import Rotation

from .calibration import StationCal
from .estimators import Obs, estimate
from .lighthouse import Station
from .motion import predict_timed

CAL_NAMES = ("phase0", "phase1", "tilt0", "tilt1", "curve0", "curve1", "gc0", "gc1", "gs0", "gs1")
#: search ranges (rad) of the calibration vector: well beyond the factory values seen
#: (|phase| < 0.07, |tilt| < 0.01, |curve| < 0.004, |gibmag| < 0.03 in the recording)
CAL_RANGE = np.array([0.2, 0.2, 0.1, 0.1, 0.05, 0.05, 0.1, 0.1, 0.1, 0.1])


def cal_to_vec(cal):
    """StationCal (or None) -> calibration vector (10,)."""
    c = cal or StationCal()
    gm, gp = np.asarray(c.gibmag), np.asarray(c.gibphase)
    return np.r_[c.phase, c.tilt, c.curve, gm * np.cos(gp), gm * np.sin(gp)]


def vec_to_cal(x):
    """Calibration vector (10,) -> StationCal with gibmag >= 0 (canonical sign)."""
    gc, gs = x[6:8], x[8:10]
    return StationCal(phase=tuple(x[0:2]), tilt=tuple(x[2:4]), curve=tuple(x[4:6]),
                      gibphase=tuple(np.arctan2(gs, gc)), gibmag=tuple(np.hypot(gc, gs)))


@dataclass
class Frames:
    """Samples grouped into frames: ``index`` (K,) frame of each sample, ``t_ref`` (F,) s."""

    index: np.ndarray
    t_ref: np.ndarray


def make_frames(times, frame_s):
    """Consecutive frames of ``frame_s`` s; t_ref = the middle of each frame's samples."""
    times = np.asarray(times, float)
    raw = np.floor((times - times.min()) / frame_s).astype(int)
    _, idx = np.unique(raw, return_inverse=True)
    t_ref = np.array([(times[idx == f].min() + times[idx == f].max()) / 2 for f in range(idx.max() + 1)])
    return Frames(idx, t_ref)


def initial_frames(points, obs, times, frames, stations, model, estimator="mlpe", max_rms=0.05):
    """Per-frame pose from a per-sweep estimator (R (F,3,3), t (F,3)); frames without a
    pose, or with an rms residual above ``max_rms`` rad (generous: an uncalibrated station
    is off by up to ~60 mrad of phase), get NaN (the bundle drops their samples)."""
    F = len(frames.t_ref)
    R, t = np.full((F, 3, 3), np.nan), np.full((F, 3), np.nan)
    for f in range(F):
        m = frames.index == f
        p = estimate(estimator, points, obs.subset(m), stations, model)
        if p is not None and p.rms < max_rms:
            R[f], t[f] = p.R, p.t
    return R, t


@dataclass
class BundleResult:
    """Fit result. cals: {station: StationCal}; cal_vec / cal_sigma: {station: (10,)};
    stations: list of Station (poses updated); points (N,3); frame_R (F,3,3), frame_t (F,3),
    frame_wv (F,6); rms (rad, inliers), inliers (K,) bool, cost, success."""

    cals: dict
    cal_vec: dict
    cal_sigma: dict
    stations: list
    points: np.ndarray
    frame_R: np.ndarray
    frame_t: np.ndarray
    frame_wv: np.ndarray
    rms: float
    inliers: np.ndarray
    residuals: np.ndarray
    success: bool


def bundle(points, obs, times, frames, stations, model, frame_R, frame_t, fit_cal=(), fit_pose=(),
           fit_points=False, motion=True, point_prior=5e-3, angle_sigma=65e-6, reject_k=5.0, loss="soft_l1", f_scale=1e-3,
           max_nfev=30):
    """Joint fit (see module doc). ``fit_cal`` / ``fit_pose``: station indices whose
    calibration / pose are unknowns; ``fit_points``: sensor positions are unknowns, with a
    weak prior of ``point_prior`` m (1-sigma, relative to an angle noise of ``angle_sigma``
    rad) towards ``points`` that fixes the object-frame gauge and keeps unseen sensors in
    place. Samples of frames whose initial pose is NaN
    are dropped. Returns :class:`BundleResult`."""
    smap = {s.index: s for s in stations}
    keep = np.isfinite(frame_t[frames.index, 0])
    if not keep.any():
        raise ValueError("bundle: no frame has an initial pose (too few sensors seen?)")
    inl = keep.copy()
    st0 = {k: (Rotation.from_matrix(s.R), s.t.copy()) for k, s in smap.items()}
    F, N = len(frames.t_ref), len(points)
    nf = 12 if motion else 6
    R0m = np.where(np.isfinite(frame_R), frame_R, np.eye(3))
    t0f = np.where(np.isfinite(frame_t), frame_t, 0.0)
    # parameter layout: [cal blocks][station pose blocks][points][frames]
    off, o = {}, 0
    for k in fit_cal:
        off[("cal", k)] = o
        o += 10
    for k in fit_pose:
        off[("pose", k)] = o
        o += 6
    if fit_points:
        off["points"] = o
        o += 3 * N
    off["frames"] = o
    n_par = o + nf * F
    x0 = np.zeros(n_par)
    for k in fit_cal:
        x0[off[("cal", k)]:off[("cal", k)] + 10] = cal_to_vec(smap[k].cal)
    if fit_points:
        x0[off["points"]:off["points"] + 3 * N] = points.ravel()
    lo, hi = np.full(n_par, -np.inf), np.full(n_par, np.inf)
    for k in fit_cal:
        lo[off[("cal", k)]:off[("cal", k)] + 10] = -CAL_RANGE
        hi[off[("cal", k)]:off[("cal", k)] + 10] = CAL_RANGE

    def unpack(x):
        cals = {k: vec_to_cal(x[off[("cal", k)]:off[("cal", k)] + 10]) if k in fit_cal else smap[k].cal
                for k in smap}
        sts = {}
        for k, s in smap.items():
            if k in fit_pose:
                d = x[off[("pose", k)]:off[("pose", k)] + 6]
                R = (Rotation.from_rotvec(d[:3]) * st0[k][0]).as_matrix()
                sts[k] = Station(k, R, st0[k][1] + d[3:], s.cal, s.name, s.ootx_id)
            else:
                sts[k] = s
        P = x[off["points"]:off["points"] + 3 * N].reshape(N, 3) if fit_points else points
        fr = x[off["frames"]:].reshape(F, nf)
        return cals, sts, P, fr

    def predict(x, m):
        cals, sts, P, fr = unpack(x)
        f = frames.index[m]
        # per-frame rotation matrices first, then gather: Rotation ops per sample are slow
        Rf = np.einsum("fij,fjk->fik", Rotation.from_rotvec(fr[:, :3]).as_matrix(), R0m)[f]
        tf = t0f[f] + fr[f, 3:6]
        if motion:
            dt = times[m] - frames.t_ref[f]
            Rf = np.einsum("kij,kjl->kil", Rotation.from_rotvec(fr[f, 6:9] * dt[:, None]).as_matrix(), Rf)
            tf = tf + fr[f, 9:12] * dt[:, None]
        return predict_timed(P[obs.sensor[m]], Rf, tf, sts, model, obs.station[m], obs.axis[m], cals)

    def sparsity(m):
        idx = np.flatnonzero(m)
        n_prior = 3 * N if fit_points else 0
        S = lil_matrix((len(idx) + n_prior, n_par), dtype=int)
        for r, i in enumerate(idx):
            k = obs.station[i]
            if k in fit_cal:
                S[r, off[("cal", k)]:off[("cal", k)] + 10] = 1
            if k in fit_pose:
                S[r, off[("pose", k)]:off[("pose", k)] + 6] = 1
            if fit_points:
                p = off["points"] + 3 * obs.sensor[i]
                S[r, p:p + 3] = 1
            f = off["frames"] + nf * frames.index[i]
            S[r, f:f + nf] = 1
        for j in range(n_prior):
            S[len(idx) + j, off["points"] + j] = 1
        return S

    def resid(x, m):
        r = predict(x, m) - obs.angle[m]
        if fit_points:  # prior weighted as one angle of sigma angle_sigma per point_prior m
            dp = (x[off["points"]:off["points"] + 3 * N] - points.ravel()) / point_prior * angle_sigma
            r = np.concatenate([r, dp])
        return r

    x = x0
    for _ in range(2):  # robust fit, reject outliers, refit on the inliers
        sol = least_squares(resid, x, args=(inl,), jac_sparsity=sparsity(inl), bounds=(lo, hi), loss=loss,
                            f_scale=f_scale, method="trf", x_scale="jac", max_nfev=max_nfev, xtol=1e-10,
                            ftol=1e-12)
        x = sol.x
        r_all = np.full(len(obs), np.nan)
        r_all[keep] = predict(x, keep) - obs.angle[keep]
        mad = 1.4826 * np.median(np.abs(r_all[keep]))
        new = keep & (np.abs(r_all) <= max(reject_k * mad, 1e-4))
        if np.array_equal(new, inl):
            break
        inl = new
    sol = least_squares(resid, x, args=(inl,), jac_sparsity=sparsity(inl), bounds=(lo, hi), loss="linear",
                        method="trf", x_scale="jac", max_nfev=max_nfev, xtol=1e-10, ftol=1e-12)
    x = sol.x
    cals, sts, P, fr = unpack(x)
    r_in = predict(x, inl) - obs.angle[inl]
    rms = float(np.sqrt(np.mean(r_in ** 2)))
    sig = _global_sigma(sol, off["frames"], nf, F)
    cal_vec = {k: x[off[("cal", k)]:off[("cal", k)] + 10].copy() for k in fit_cal}
    cal_sig = {k: sig[off[("cal", k)]:off[("cal", k)] + 10] for k in fit_cal}
    Rf = np.einsum("fij,fjk->fik", Rotation.from_rotvec(fr[:, :3]).as_matrix(), R0m)
    wv = fr[:, 6:12] if motion else np.zeros((F, 6))
    return BundleResult({k: cals[k] for k in fit_cal}, cal_vec, cal_sig, [sts[k] for k in sorted(sts)], P,
                        Rf, t0f + fr[:, 3:6], wv, rms, inl, r_all, bool(sol.success))


def _global_sigma(sol, n_glob, nf, F):
    """1-sigma (n_glob,) of the non-frame parameters from the Gauss-Newton covariance,
    marginalising the frames by the Schur complement (their normal-matrix blocks are
    block diagonal, so this avoids inverting the full (n_glob + nf F)^2 matrix)."""
    J = sol.jac.tocsc() if hasattr(sol.jac, "tocsc") else np.asarray(sol.jac)
    r = sol.fun
    s2 = float(r @ r / max(1, J.shape[0] - J.shape[1]))
    if n_glob == 0:
        return np.zeros(0)
    Ja = J[:, :n_glob].toarray() if hasattr(J, "toarray") else J[:, :n_glob]
    S = Ja.T @ Ja
    for f in range(F):
        Jb = J[:, n_glob + nf * f:n_glob + nf * (f + 1)]
        Jb = Jb.toarray() if hasattr(Jb, "toarray") else Jb
        rows = np.flatnonzero(np.any(Jb != 0, axis=1))
        if not len(rows):
            continue
        Hab = Ja[rows].T @ Jb[rows]
        S -= Hab @ np.linalg.pinv(Jb[rows].T @ Jb[rows]) @ Hab.T
    return np.sqrt(np.abs(np.diag(np.linalg.pinv(S))) * s2)


def samples_to_obs(samples):
    """Rows (t, sensor, station, axis, angle) (or a numpy record array with those names)
    -> (Obs, times (K,))."""
    if hasattr(samples, "dtype") and samples.dtype.names:
        s = samples
        return Obs(s["station"], s["axis"], s["sensor"], s["angle"]), np.asarray(s["t"], float)
    a = np.asarray(samples, float).reshape(-1, 5)
    return Obs(a[:, 2].astype(int), a[:, 3].astype(int), a[:, 1].astype(int), a[:, 4]), a[:, 0]


def object_rows(samples, oid):
    """The rows (t, sensor, station, axis, angle) of object ``oid`` among tracker samples
    (t, obj, sensor, station, axis, angle)."""
    return [(t, s, k, a, ang) for t, o, s, k, a, ang in samples if o == oid]


def object_obs(samples, oid):
    """:func:`object_rows` -> (Obs, times (K,)); K may be 0."""
    return samples_to_obs(object_rows(samples, oid))
