"""Motion-aware pose estimation: a sliding-window constant-velocity fit that uses every
sweep sample at its own timestamp.

The per-sweep estimators (``estimators.py``) treat the angles of one 33.3 ms cycle as if
they were taken at one instant; the four sweeps of a cycle are 8.3 ms apart, so an object
moving at 1 m/s is seen up to 25 mm apart between sweeps (thesis Fig. 4.10-4.13). Here the
state is the pose at a reference time t_ref plus a constant world-frame angular velocity
w (rad/s) and linear velocity v (m/s)::

    R(t) = exp([w] (t - t_ref)) R_ref,     p(t) = p_ref + v (t - t_ref)

and each angle sample is predicted at its own time through the calibration model. The
window (default two cycles, so every station/axis is swept twice) is refitted by
``scipy.optimize.least_squares`` (robust soft-L1 loss as in ``estimators.refine``) after
every cycle, started from the previous state propagated to the new t_ref.

State vector ``x`` (12,): rotation vector of R_ref (rad), p_ref (m), w (rad/s), v (m/s).
The helpers :func:`states_at` / :func:`predict_timed` are shared with the calibration,
station-pose and self-calibration fits, which use the same motion model per frame.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from .calibration import DEFAULT_MODEL, get_model
from .estimators import Obs, Pose, estimate
from .live import Bus
from .quality import GateConfig, GatedCounts, PoseGate, pose_covariance, rot_angle
from .tracker import CYCLE_S, TrackedPose


def states_at(X, dt):
    """Poses at offsets ``dt`` (K,) s from the reference of state rows ``X`` (K,12).

    Returns R (K,3,3), t (K,3) object-to-world."""
    X = np.atleast_2d(X)
    R = (Rotation.from_rotvec(X[:, 6:9] * dt[:, None]) * Rotation.from_rotvec(X[:, :3])).as_matrix()
    return R, X[:, 3:6] + X[:, 9:12] * dt[:, None]


def predict_timed(pts, R, t, stations, model, station, axis, cals=None):
    """Measured angles (K,) rad of object points ``pts`` (K,3) moved by per-sample poses
    (R (K,3,3), t (K,3)), each seen by ``station[k]`` on ``axis[k]``. ``stations`` maps
    index -> Station; ``cals`` optionally overrides the stations' calibration (index -> cal)."""
    pw = np.einsum("kij,kj->ki", R, pts) + t
    out = np.empty(len(pts))
    for k in np.unique(station):
        m = station == k
        st = stations[k]
        cal = st.cal if cals is None else cals[k]
        ang = model.project(st.to_station(pw[m]), cal)
        out[m] = np.take_along_axis(ang, axis[m][:, None], 1)[:, 0]
    return out


def state_from_pose(R, t, w=(0, 0, 0), v=(0, 0, 0)):
    """12-vector from a pose and velocities."""
    return np.concatenate([Rotation.from_matrix(R).as_rotvec(), t, w, v])


def propagate(x, dt):
    """State ``x`` moved forward by ``dt`` s under constant velocity."""
    R, t = states_at(x[None], np.array([float(dt)]))
    return np.concatenate([Rotation.from_matrix(R[0]).as_rotvec(), t[0], x[6:]])


def fit_window(points, obs, times, t_ref, model, stations, x0, loss="soft_l1", f_scale=2e-3):
    """Constant-velocity fit of one window.

    points (N,3) object frame; obs: Obs of K samples; times (K,) s; t_ref: reference time
    (s) of the returned state; x0: initial 12-vector at t_ref. Returns (x (12,), rms rad)."""
    smap = {s.index: s for s in stations}
    dt = np.asarray(times, float) - t_ref
    pts = points[obs.sensor]
    h = np.r_[[1e-6] * 6, [1e-5] * 6]  # rad, m, rad/s, m/s: well above float noise

    def resid_batch(Xs):
        # Xs (B,12): evaluate all B states in one model call per station
        B = len(Xs)
        R, t = states_at(np.repeat(Xs, len(obs), 0), np.tile(dt, B))
        pr = predict_timed(np.tile(pts, (B, 1)), R, t, smap, model,
                           np.tile(obs.station, B), np.tile(obs.axis, B))
        return pr.reshape(B, -1) - obs.angle

    def jac(x):
        r = resid_batch(np.vstack([x, x + np.diag(h)]))
        return ((r[1:] - r[0]) / h[:, None]).T

    sol = least_squares(lambda x: resid_batch(x[None])[0], x0, jac=jac, loss=loss, f_scale=f_scale,
                        x_scale=np.r_[1, 1, 1, .1, .1, .1, 1, 1, 1, .1, .1, .1], method="trf",
                        xtol=1e-10, ftol=1e-10, max_nfev=40)
    r = resid_batch(sol.x[None])[0]
    return sol.x, float(np.sqrt(np.mean(r ** 2)))


def window_covariance(points, obs, times, t_ref, model, stations, x, rms, sigma_floor=65e-6):
    """Gauss-Newton covariance (6,6) of the pose at t_ref of a window fit, marginalised
    over the velocities (12-parameter J; rotation as a small world-frame rotation vector
    applied to R_ref, rad, then position m). Infinite where J is rank deficient."""
    smap = {s.index: s for s in stations}
    dt = np.asarray(times, float) - t_ref
    pts = points[obs.sensor]
    h = np.r_[[1e-6] * 6, [1e-5] * 6]
    X = np.tile(x, (13, 1))
    R0 = Rotation.from_rotvec(x[:3])
    for j in range(12):
        if j < 3:
            X[j + 1, :3] = (Rotation.from_rotvec(np.eye(3)[j] * h[j]) * R0).as_rotvec()
        else:
            X[j + 1, j] += h[j]
    R, t = states_at(np.repeat(X, len(obs), 0), np.tile(dt, 13))
    pr = predict_timed(np.tile(pts, (13, 1)), R, t, smap, model, np.tile(obs.station, 13),
                       np.tile(obs.axis, 13)).reshape(13, -1)
    J = ((pr[1:] - pr[0]) / h[:, None]).T
    n = len(obs)
    if not np.all(np.isfinite(J)) or n <= 12:
        return np.full((6, 6), np.inf)
    s2 = max(rms ** 2 * n / (n - 12), sigma_floor ** 2)
    JtJ = J.T @ J
    sc = np.sqrt(np.maximum(np.diag(JtJ), 1e-300))
    A = JtJ / np.outer(sc, sc)
    if np.linalg.cond(A) > 1e10:
        return np.full((6, 6), np.inf)
    return (s2 * np.linalg.inv(A) / np.outer(sc, sc))[:6, :6]


@dataclass
class _Buf:
    samples: deque = field(default_factory=deque)  # (t, sensor, station, axis, angle)
    last_key: tuple | None = None
    last_solve: float = -np.inf
    x: np.ndarray | None = None
    t_ref: float | None = None


@dataclass
class MotionTracker(GatedCounts):
    """Sliding-window constant-velocity tracker; same ``feed`` interface and ``pose`` bus
    payload as :class:`software.darkroom.tracker.Tracker`.

    window: s of samples per fit (default 1.5 cycles + margin: every station/axis swept at
    least once, twice for half of them; 2 cycles was worse under hand-held accelerations);
    period: s between fits; at: 'mid' (default) reports the pose at the window centre (26 ms
    latency; the per-cycle Tracker stamps its poses at the cycle's mean sample time, 17 ms),
    'end' at the newest sample (causal, no latency, larger error under acceleration);
    init: per-sweep estimator for the first pose and after a loss of track.

    Safety (issue 18): every fit is checked against the per-cycle estimate of the same
    instant (the window's newest angle per sensor/station/axis interpolated to t_ref,
    refined from the motion pose): when they differ by more than 4 sigma of the per-cycle
    pose plus ``xcheck_pos`` m / ``xcheck_rot`` rad the motion state is dropped and
    re-initialised from the per-cycle pose (reason ``motion_diverged``); after a gap of
    more than ``max_gap`` s without a fit the state is re-initialised (``resets``
    counts both); the published pose then passes the tracker's gate
    (:mod:`software.darkroom.quality`, same reasons, ``rejected``)."""

    objects: list
    stations: list
    model: object = DEFAULT_MODEL
    window: float = 1.5 * CYCLE_S + 2e-3
    period: float = CYCLE_S * 0.98
    at: str = "mid"
    init: str = "mlpe"
    min_samples: int = 18   # 12 unknowns + 6
    lost_rms: float = 5e-3   # rad: a fit worse than this re-initialises from a per-sweep pose
    bus: Bus = field(default_factory=Bus)
    gate: GateConfig = field(default_factory=GateConfig)
    max_gap: float = 2.5 * CYCLE_S
    xcheck_pos: float = 0.01
    xcheck_rot: float = np.radians(2.0)

    def __post_init__(self):
        if isinstance(self.model, str):
            self.model = get_model(self.model)
        if self.at not in ("end", "mid"):
            raise ValueError(f"at must be 'end' or 'mid', got {self.at!r}")
        self._obj = {o.id: o for o in self.objects}
        self._buf = {o.id: _Buf() for o in self.objects}
        self.poses = []
        self.velocities = []  # (t, object, w (3,), v (3,)) per pose
        self._gate = PoseGate(self.gate)
        self.resets = {"gap": 0, "motion_diverged": 0, "lost": 0}

    def feed(self, t, obj, sensor, station, axis, angle):
        """One angle sample; returns a TrackedPose if it completed a fit, else None."""
        b = self._buf.get(obj)
        if b is None:
            raise KeyError(f"unknown object {obj!r}")
        if not 0 <= sensor < len(self._obj[obj]):
            raise IndexError(f"object {obj!r} has no sensor {sensor}")
        out = None
        key = (station, axis)
        if b.last_key is not None and key != b.last_key and t - b.last_solve >= self.period:
            out = self._solve(obj)
            b.last_solve = t
        b.last_key = key
        b.samples.append((t, sensor, station, axis, angle))
        while b.samples and b.samples[0][0] < t - self.window:
            b.samples.popleft()
        return out

    def feed_many(self, samples):
        res = [self.feed(*s) for s in samples]
        return [r for r in res if r is not None]

    def flush(self):
        return [p for p in (self._solve(oid) for oid in self._buf) if p is not None]

    def _cycle_obs(self, obs, times, t_ref):
        """Per-cycle view of the window at ``t_ref``: the newest angle per (sensor, station,
        axis) of the last cycle, interpolated to t_ref from its previous sample when that is
        one cycle older (as Tracker._aligned)."""
        last, prev = {}, {}
        for i in range(len(times)):
            k = (obs.sensor[i], obs.station[i], obs.axis[i])
            if k in last:
                prev[k] = last[k]
            last[k] = i
        idx, ang = [], []
        for k, i in last.items():
            if times[i] < t_ref - CYCLE_S * 1.05 and times[i] < times.max() - CYCLE_S * 1.05:
                continue
            a = obs.angle[i]
            j = prev.get(k)
            if j is not None and 0.5 * CYCLE_S < times[i] - times[j] < 1.5 * CYCLE_S:
                a = a + (a - obs.angle[j]) * (t_ref - times[i]) / (times[i] - times[j])
            idx.append(i), ang.append(a)
        idx = np.array(idx, dtype=int)
        return Obs(obs.station[idx], obs.axis[idx], obs.sensor[idx], np.array(ang, dtype=float))

    def _solve(self, oid):
        b = self._buf[oid]
        if not b.samples:
            return None
        newest = b.samples[-1][0]
        while b.samples and b.samples[0][0] < newest - self.window:   # never fit across a gap
            b.samples.popleft()
        if len(b.samples) < self.min_samples:
            return None
        a = np.array(b.samples)
        times = a[:, 0]
        obs = Obs(a[:, 2].astype(int), a[:, 3].astype(int), a[:, 1].astype(int), a[:, 4])
        t_ref = float(times.max()) if self.at == "end" else float(times.min() + times.max()) / 2
        cyc = self._cycle_obs(obs, times, t_ref)
        if self._gate.precheck(cyc):
            return None
        pts = self._obj[oid].points
        if b.x is not None and t_ref - b.t_ref > self.max_gap:
            b.x = None
            self.resets["gap"] += 1
        if b.x is not None:
            x0 = propagate(b.x, t_ref - b.t_ref)
        else:
            p = estimate(self.init, pts, cyc, self.stations, self.model)
            x0 = None if p is None else state_from_pose(p.R, p.t)
        if x0 is None:
            self._gate.reject("no_estimate")
            return None
        x, rms = fit_window(pts, obs, times, t_ref, self.model, self.stations, x0)
        if not rms < self.lost_rms:   # diverged (or NaN): start again from a per-sweep pose
            b.x = None
            self.resets["lost"] += 1
            self._gate.reject("residual")
            return None
        R, t = states_at(x[None], np.zeros(1))
        pose = Pose(R[0], t[0], rms, len(obs), "motion")
        # the per-cycle estimate of the same instant, started from the motion pose
        pc = estimate(self.init, pts, cyc, self.stations, self.model, guess=(pose.R, pose.t))
        if pc is not None:
            pc.cov = pose_covariance(pts, cyc, self.stations, self.model, pc.R, pc.t, pc.rms, self.gate.sigma_floor)
        if pc is None or not (np.linalg.norm(pc.t - pose.t) <= 4 * pc.sigma_pos + self.xcheck_pos
                              and rot_angle(pc.R, pose.R) <= 4 * pc.sigma_rot + self.xcheck_rot):
            b.x = None if pc is None else state_from_pose(pc.R, pc.t)
            b.t_ref = t_ref
            self.resets["motion_diverged"] += 1
            self._gate.reject("motion_diverged")
            return None
        b.x, b.t_ref = x, t_ref
        pose.cov = window_covariance(pts, obs, times, t_ref, self.model, self.stations, x, rms, self.gate.sigma_floor)
        if pose.rms > 1.5 * pc.rms + self.gate.sigma_floor:
            # the window fits worse than one cycle does: the constant-velocity model does not
            # hold (strong acceleration) - publish the per-cycle pose of the same instant
            pc.method = "motion:cycle"
            pose = pc
        reason = self._gate.check(oid, t_ref, pose, pts, cyc, self.stations, self.model, cov=pose.cov)
        if reason:
            if reason in ("residual", "ill_conditioned", "out_of_range"):
                b.x = None
            return None
        tp = TrackedPose(t_ref, oid, pose)
        self.poses.append(tp)
        self.velocities.append((t_ref, oid, x[6:9].copy(), x[9:12].copy()))
        self.bus.publish("pose", tp.payload())
        return tp
