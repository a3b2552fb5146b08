"""Pose gate: a pose is published only when the geometry determines it.

A fit can be exact and still wrong: 7 angles of a 6-DOF pose always fit (an ambiguous
geometry), 13 angles of one sweep axis cannot fix a pose at all, and a station frame given
the wrong way round makes every fit converge to a point hundreds of metres away. So every
candidate pose passes, in this order (the first failing check is the counted reason):

1. ``few_angles``: fewer than ``min_angles`` angles (6 unknowns + redundancy);
2. ``axis_coverage``: fewer than ``min_per_axis`` angles on one of the two sweep axes;
3. ``no_estimate``: the estimator found no pose (too few sensors for it, non-finite fit);
4. ``residual``: reprojection RMS above ``max_rms`` rad;
5. ``ill_conditioned``: the 1-sigma position / rotation uncertainty from the fit's
   Jacobian (Gauss-Newton covariance ``s^2 (J^T J)^-1``, ``s`` = the fit's residual with
   ``sigma_floor`` as the least angle noise assumed) above ``max_sigma_pos`` m /
   ``max_sigma_rot`` rad (largest eigenvalue of each block);
6. ``out_of_range``: behind a station that saw it or farther than ``max_range`` m;
7. ``inconsistent``: a jump from the last accepted pose larger than ``max_speed`` m/s /
   ``max_rate`` rad/s over the elapsed time plus margins and 3 sigma of both poses;
   after ``max_inconsistent`` such rejections in a row the track restarts (cold start);
8. ``unconfirmed``: on a cold start (no accepted pose for ``reset_after`` s) a pose is
   published only after ``confirm`` consecutive mutually consistent candidates.

The motion-aware tracker adds ``motion_diverged`` (its fit disagrees with the per-cycle
estimate of the same instant, :class:`software.darkroom.motion.MotionTracker`).

Every accepted pose carries its covariance (``Pose.cov``, 6x6: world rotation vector rad,
position m) and the summaries ``sigma_pos`` (m) and ``sigma_rot`` (rad).
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, fields

import numpy as np
from scipy.spatial.transform import Rotation

from .estimators import predict_batch

REASONS = ("few_angles", "axis_coverage", "no_estimate", "residual", "ill_conditioned",
           "out_of_range", "inconsistent", "unconfirmed", "motion_diverged")


@dataclass(frozen=True)
class GateConfig:
    """Gate thresholds (module doc); angles in rad, lengths in m, times in s."""

    min_angles: int = 10
    min_per_axis: int = 3
    max_rms: float = 2e-3
    max_sigma_pos: float = 0.01
    max_sigma_rot: float = np.radians(1.5)
    sigma_floor: float = 65e-6
    max_range: float = 8.0
    max_speed: float = 5.0
    max_rate: float = 2 * np.pi
    margin_pos: float = 0.02
    margin_rot: float = np.radians(3.0)
    confirm: int = 2
    reset_after: float = 0.25
    max_inconsistent: int = 3

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"GateConfig.{f.name} must be a finite number >= 0, got {v!r}")
        if self.min_angles < 7:
            raise ValueError(f"GateConfig.min_angles must be >= 7 (6 unknowns + 1), got {self.min_angles!r}")
        if self.confirm < 1 or self.max_inconsistent < 1:
            raise ValueError(f"GateConfig.confirm and max_inconsistent must be >= 1, got "
                             f"{self.confirm!r}, {self.max_inconsistent!r}")


def observability(obs, cfg):
    """Reason string if ``obs`` cannot determine a pose (checks 1-2), else None."""
    if len(obs) < cfg.min_angles:
        return "few_angles"
    if min(np.sum(obs.axis == 0), np.sum(obs.axis == 1)) < cfg.min_per_axis:
        return "axis_coverage"
    return None


def pose_covariance(points, obs, stations, model, R, t, rms, sigma_floor=65e-6):
    """Gauss-Newton covariance (6,6) of a pose fit: parameters are a small world-frame
    rotation vector applied to R (rad) and the position (m). Infinite where J is rank
    deficient (an unobservable direction)."""
    h = 1e-6
    d = np.vstack([np.zeros(6), np.eye(6) * h])
    Rs = (Rotation.from_rotvec(d[:, :3]) * Rotation.from_matrix(R)).as_matrix()
    pr = predict_batch(points, Rs, t + d[:, 3:], stations, model, obs)
    J = ((pr[1:] - pr[0]) / h).T
    if not np.all(np.isfinite(J)):
        return np.full((6, 6), np.inf)
    n = len(obs)
    s2 = max(rms ** 2 * n / max(n - 6, 1), sigma_floor ** 2)
    JtJ = J.T @ J
    scale = np.sqrt(np.maximum(np.diag(JtJ), 1e-300))
    A = JtJ / np.outer(scale, scale)
    if np.linalg.cond(A) > 1e10:
        return np.full((6, 6), np.inf)
    return s2 * np.linalg.inv(A) / np.outer(scale, scale)


def sigmas(cov):
    """(position m, rotation rad) 1-sigma along the worst direction of each block."""
    if not np.all(np.isfinite(cov)):
        return float("inf"), float("inf")
    return (float(np.sqrt(max(np.linalg.eigvalsh(cov[3:, 3:]).max(), 0.0))),
            float(np.sqrt(max(np.linalg.eigvalsh(cov[:3, :3]).max(), 0.0))))


def rot_angle(Ra, Rb):
    """Angle (rad) of the rotation between two rotation matrices."""
    return float((Rotation.from_matrix(Ra).inv() * Rotation.from_matrix(Rb)).magnitude())


def rot_angle_deg(Ra, Rb):
    return float(np.degrees(rot_angle(Ra, Rb)))


@dataclass
class _Track:
    last: object = None        # last accepted Pose
    last_t: float = -np.inf
    cand: object = None        # cold start: latest candidate
    cand_t: float = -np.inf
    cand_n: int = 0
    bad: int = 0


class PoseGate:
    """Per-object gate state; ``rejected`` counts every rejection by reason."""

    def __init__(self, config=None):
        self.cfg = config if config is not None else GateConfig()
        if not isinstance(self.cfg, GateConfig):
            raise ValueError(f"gate config must be a GateConfig, got {type(self.cfg).__name__}")
        self.rejected = Counter()
        self._tracks = {}

    def reject(self, reason):
        self.rejected[reason] += 1
        return reason

    def last(self, oid, t):
        """The last accepted pose of ``oid`` if younger than ``reset_after`` at ``t``, else None."""
        tr = self._tracks.get(oid)
        if tr is None or tr.last is None or t - tr.last_t > self.cfg.reset_after:
            return None
        return tr.last

    def reset(self, oid):
        """Forget the object's track (next pose is a cold start)."""
        self._tracks.pop(oid, None)

    def precheck(self, obs):
        """Checks 1-2; the counted reason or None."""
        r = observability(obs, self.cfg)
        return self.reject(r) if r else None

    def check(self, oid, t, pose, points, obs, stations, model, cov=None):
        """Checks 3-8 for ``pose`` (or None) at time ``t`` s; sets ``pose.cov`` (``cov`` if
        given, e.g. a window fit's marginal, else from ``obs``). Returns the counted reason,
        or None when the pose may be published."""
        c = self.cfg
        if pose is None or not (np.all(np.isfinite(pose.t)) and np.all(np.isfinite(pose.R))):
            return self.reject("no_estimate")
        if not pose.rms <= c.max_rms:
            return self.reject("residual")
        pose.cov = cov if cov is not None else pose_covariance(points, obs, stations, model, pose.R, pose.t,
                                                               pose.rms, c.sigma_floor)
        if not (pose.sigma_pos <= c.max_sigma_pos and pose.sigma_rot <= c.max_sigma_rot):
            return self.reject("ill_conditioned")
        smap = {s.index: s for s in stations}
        for k in np.unique(obs.station):
            p = smap[int(k)].to_station(pose.t)[0]
            if p[2] >= 0 or np.linalg.norm(p) > c.max_range:
                return self.reject("out_of_range")
        return self._track(oid, t, pose)

    def _consistent(self, a, ta, b, tb):
        c = self.cfg
        dt = abs(tb - ta)
        dp = np.linalg.norm(b.t - a.t)
        dr = rot_angle(a.R, b.R)
        return (dp <= c.max_speed * dt + c.margin_pos + 3 * (a.sigma_pos + b.sigma_pos)
                and dr <= c.max_rate * dt + c.margin_rot + 3 * (a.sigma_rot + b.sigma_rot))

    def _track(self, oid, t, pose):
        c = self.cfg
        tr = self._tracks.setdefault(oid, _Track())
        if tr.last is not None and t - tr.last_t > c.reset_after:
            tr.last = None                      # gap: cold start
        if tr.last is not None:
            if self._consistent(tr.last, tr.last_t, pose, t):
                tr.last, tr.last_t, tr.bad = pose, t, 0
                return None
            tr.bad += 1
            if tr.bad >= c.max_inconsistent:    # the track itself may be the wrong one
                tr.last, tr.cand, tr.cand_n, tr.bad = None, None, 0, 0
            return self.reject("inconsistent")
        if (tr.cand is not None and t - tr.cand_t <= c.reset_after
                and self._consistent(tr.cand, tr.cand_t, pose, t)):
            tr.cand_n += 1
        else:
            tr.cand_n = 1
        tr.cand, tr.cand_t = pose, t
        if tr.cand_n < c.confirm:
            return self.reject("unconfirmed")
        tr.last, tr.last_t, tr.cand, tr.cand_n = pose, t, None, 0
        return None


class GatedCounts:
    """The rejection counters of a tracker that publishes through a PoseGate (``self._gate``):
    one definition for the per-cycle and the motion tracker."""

    @property
    def rejected(self):
        """Counter of rejected candidate poses by reason (REASONS)."""
        return self._gate.rejected

    @property
    def failed(self):
        """Number of solves that published no pose."""
        return sum(self._gate.rejected.values())
