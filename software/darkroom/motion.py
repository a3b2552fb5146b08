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


@dataclass
class _Buf:
    samples: deque = field(default_factory=deque)  # (t, sensor, station, axis, angle)
    last_key: tuple | None = None
    last_solve: float = -np.inf
    x: np.ndarray | None = None
    t_ref: float | None = None


@dataclass
class MotionTracker:
    """Sliding-window constant-velocity tracker; same ``feed`` interface and ``pose`` bus
    payload as :class:`software.darkroom.tracker.Tracker`.

    window: s of samples per fit (default 2 cycles + margin); period: s between fits;
    at: 'end' reports the pose at the newest sample (causal, no latency) or 'mid' at the
    window centre (half a window of latency, smaller error under acceleration);
    init: per-sweep estimator for the first pose and after a loss of track."""

    objects: list
    stations: list
    model: object = DEFAULT_MODEL
    window: float = 2 * CYCLE_S + 2e-3
    period: float = CYCLE_S * 0.98
    at: str = "end"
    init: str = "mlpe"
    min_samples: int = 12
    lost_rms: float = 5e-3   # rad: a fit worse than this re-initialises from a per-sweep pose
    bus: Bus = field(default_factory=Bus)

    def __post_init__(self):
        if isinstance(self.model, str):
            self.model = get_model(self.model)
        if self.at not in ("end", "mid"):
            raise ValueError(f"at must be 'end' or 'mid', got {self.at!r}")
        self._obj = {o.id: o for o in self.objects}
        self._buf = {o.id: _Buf() for o in self.objects}
        self.poses = []
        self.failed = 0
        self.velocities = []  # (t, object, w (3,), v (3,)) per pose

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

    def _initial(self, oid, obs, times, t_ref):
        b = self._buf[oid]
        if b.x is not None:
            return propagate(b.x, t_ref - b.t_ref)
        # newest angle per (sensor, station, axis) of the last cycle for a per-sweep pose
        last = {}
        for i in np.flatnonzero(times >= t_ref - CYCLE_S * 1.05):
            last[(obs.sensor[i], obs.station[i], obs.axis[i])] = i
        idx = np.array(sorted(last.values()))
        p = estimate(self.init, self._obj[oid].points, obs.subset(idx), self.stations, self.model)
        return None if p is None else state_from_pose(p.R, p.t)

    def _solve(self, oid):
        b = self._buf[oid]
        if len(b.samples) < self.min_samples:
            return None
        a = np.array(b.samples)
        times = a[:, 0]
        obs = Obs(a[:, 2].astype(int), a[:, 3].astype(int), a[:, 1].astype(int), a[:, 4])
        t_ref = float(times.max()) if self.at == "end" else float(times.min() + times.max()) / 2
        x0 = self._initial(oid, obs, times, t_ref)
        if x0 is None:
            self.failed += 1
            return None
        x, rms = fit_window(self._obj[oid].points, obs, times, t_ref, self.model, self.stations, x0)
        if not rms < self.lost_rms:   # diverged (or NaN): start again from a per-sweep pose
            b.x = None
            self.failed += 1
            return None
        b.x, b.t_ref = x, t_ref
        R, t = states_at(x[None], np.zeros(1))
        tp = TrackedPose(t_ref, oid, Pose(R[0], t[0], rms, len(obs), "motion"))
        self.poses.append(tp)
        self.velocities.append((t_ref, oid, x[6:9].copy(), x[9:12].copy()))
        self.bus.publish("pose", tp.payload())
        return tp
