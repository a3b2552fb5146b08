"""Comparison with libsurvive on a real recording, and the calibration-model decision.

- :func:`load_libsurvive_session`: recording + .json -> stations, objects (head frame), samples;
- :func:`model_residuals`: reprojection residuals of the recording's A angles for each
  calibration model, (a) at libsurvive's own POSE records and (b) after refitting the pose
  per cycle with that model (the station poses are libsurvive's either way);
- :func:`compare_poses`: our poses vs libsurvive's POSE records (position / orientation).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from .calibration import MODELS, get_model
from .errors import DarkRoomError
from .estimators import Obs, predict, refine
from .objects import object_from_steamvr
from .recfile import TICK_HZ_LIBSURVIVE, read_libsurvive_config, read_recording, stations_from_config
from .tracker import Tracker


@dataclass
class Session:
    """A loaded libsurvive session: stations (lh0 = A), objects by device name, the
    recording, and per device the A-record samples with host-aligned device times."""

    stations: list
    objects: dict
    recording: object
    samples: dict

    def reference(self, dev):
        """libsurvive POSE records of ``dev``: (M, 8) [t, x, y, z, qw, qx, qy, qz]."""
        return self.recording.pose_array(dev)


def static_pose(ref):
    """World pose (R, t) of a device at rest from its libsurvive POSE records ``ref`` (rows
    [t, xyz, wxyz]): the mean quaternion (one hemisphere) and the median position."""
    q = ref[:, 4:8] * np.sign(ref[:, 4:8] @ ref[0, 4:8])[:, None]
    return Rotation.from_quat(q.mean(0), scalar_first=True).as_matrix(), np.median(ref[:, 1:4], 0)


def static_part(sess, dev, samples=None):
    """(points, Obs, (R, t) object to world) of static device ``dev`` placed at libsurvive's
    POSE, for :func:`software.darkroom.stationpose.merge_objects`. ``samples``: the rows
    (t, sensor, station, axis, angle) to use (default: all of the device's since its first
    POSE record)."""
    from .bundle import samples_to_obs
    ref = sess.reference(dev)
    if not len(ref):
        raise DarkRoomError(f"device {dev!r} has no POSE records to place it in the world")
    if samples is None:
        s = sess.samples[dev]
        samples = s[s.t >= ref[0, 0]]
    return sess.objects[dev].points, samples_to_obs(samples)[0], static_pose(ref)


def load_libsurvive_session(rec_path, json_path=None):
    """Load ``*.rec.gz`` and its ``.json`` (default: the name with .gz/.rec.gz -> .rec.json)."""
    rec_path = Path(rec_path)
    if json_path is None:
        name = rec_path.name.split(".rec")[0]
        cands = sorted(rec_path.parent.glob(name.split("_first")[0] + "*.rec.json"))
        json_path = cands[0] if cands else rec_path.with_suffix(".json")
    cfg = read_libsurvive_config(json_path)
    stations = stations_from_config(cfg, json_path)
    rec = read_recording(rec_path)
    if not rec.configs:
        bad = {k: v for k, v in rec.stats.items() if k.startswith("bad:")}
        raise DarkRoomError(f"{rec_path}: no device CONFIG line, not a usable libsurvive recording "
                            f"(lines rejected: {bad or 'none'})")
    objects, samples = {}, {}
    for dev, c in rec.configs.items():
        objects[dev] = object_from_steamvr(c, dev, path=f"{rec_path}:{dev} CONFIG")
        a = rec.angle_array(dev)
        if not len(a):
            continue
        keep = (a["sensor"] >= 0) & (a["sensor"] < len(objects[dev]))
        if not keep.all():
            rec.stats["bad:sensor_range"] += int((~keep).sum())
        a = a[keep]
        # device ticks -> seconds on the host clock (the offset is nearly constant)
        tdev = a["ts"] / TICK_HZ_LIBSURVIVE
        off = np.median(a["t"] - tdev)
        samples[dev] = np.rec.fromarrays(
            [tdev + off, a["sensor"], a["lh"], a["acode"] & 1, a["angle"]],
            names="t,sensor,station,axis,angle")
    if not samples:
        bad = {k: v for k, v in rec.stats.items() if k.startswith("bad:")}
        raise DarkRoomError(f"{rec_path}: no usable angle (A) records (lines rejected: {bad or 'none'})")
    return Session(stations, objects, rec, samples)


def track_session(sess, dev, estimator="tpe", model="libsurvive", refine=True, gate=None, tracker=None):
    """Run the tracker over one device's A records; list of TrackedPose. ``gate``: a
    quality.GateConfig (default thresholds if None); ``tracker``: a list that receives the
    Tracker (for its rejection counts)."""
    kw = {} if gate is None else {"gate": gate}
    tr = Tracker([sess.objects[dev]], sess.stations, model=model, estimator=estimator, refine=refine, **kw)
    if tracker is not None:
        tracker.append(tr)
    s = sess.samples[dev]
    for r in s:
        tr.feed(float(r.t), dev, int(r.sensor), int(r.station), int(r.axis), float(r.angle))
    tr.flush()
    return tr.poses


def _pose_at(ref, t):
    i = np.clip(np.searchsorted(ref[:, 0], t), 1, len(ref) - 1)
    i = np.where(np.abs(ref[i - 1, 0] - t) < np.abs(ref[i, 0] - t), i - 1, i)
    return i


def compare_poses(poses, ref, max_dt=0.05):
    """Match each libsurvive POSE (rows [t, xyz, wxyz]) to our nearest pose in time.

    Returns dict with per-match arrays (dt, pos_err_m, rot_err_deg, ours_t, ref_t) and
    summary numbers (median / rmse, mm and deg, count)."""
    if not poses or not len(ref):
        return {"n": 0}
    tt = np.array([p.t for p in poses])
    order = np.argsort(tt)
    tt = tt[order]
    P = np.array([poses[i].pose.t for i in order])
    Q = [poses[i].pose.R for i in order]
    j = np.clip(np.searchsorted(tt, ref[:, 0]), 1, len(tt) - 1)
    j = np.where(np.abs(tt[j - 1] - ref[:, 0]) < np.abs(tt[j] - ref[:, 0]), j - 1, j)
    dt = np.abs(tt[j] - ref[:, 0])
    ok = dt <= max_dt
    Rref = Rotation.from_quat(ref[:, 4:8], scalar_first=True)
    pos_err = np.linalg.norm(P[j] - ref[:, 1:4], axis=1)
    rot_err = np.degrees((Rotation.from_matrix(np.array(Q)[j]).inv() * Rref).magnitude())
    pe, re = pos_err[ok], rot_err[ok]
    return {
        "n": int(ok.sum()), "dt": dt[ok], "pos_err_m": pe, "rot_err_deg": re,
        "ours_t": P[j][ok], "ref_t": ref[ok, 1:4], "t": ref[ok, 0],
        "pos_median_mm": float(np.median(pe) * 1e3), "pos_rmse_mm": float(np.sqrt(np.mean(pe ** 2)) * 1e3),
        "rot_median_deg": float(np.median(re)), "rot_rmse_deg": float(np.sqrt(np.mean(re ** 2))),
    }


def model_residuals(sess, models=tuple(MODELS), window_s=0.2):
    """Per model: RMS / median |residual| (rad) of the A angles (a) at libsurvive's POSE
    (nearest in time, only where POSE records exist) and (b) after refitting the object's
    pose with that model on windows of ``window_s`` (objects are static in the recording).

    Returns {model: {"at_libsurvive": (rms, med), "refit": (rms, med), "n": count}}."""
    out = {}
    for name in models:
        model = get_model(name)
        ra, rb = [], []
        for dev, s in sess.samples.items():
            obj = sess.objects[dev]
            ref = sess.reference(dev)
            if not len(ref):
                continue
            m = (s.t >= ref[0, 0]) & (s.t <= ref[-1, 0])
            ss = s[m]
            idx = _pose_at(ref, ss.t)
            for i in np.unique(idx):  # group samples by their reference pose
                g = ss[idx == i]
                R = Rotation.from_quat(ref[i, 4:8], scalar_first=True).as_matrix()
                obs = Obs(g.station, g.axis, g.sensor, g.angle)
                ra.append(g.angle - predict(obj.points, R, ref[i, 1:4], sess.stations, model, obs))
            # (b) refit on windows
            w = np.floor((s.t - s.t[0]) / window_s).astype(int)
            R0 = Rotation.from_quat(ref[0, 4:8], scalar_first=True).as_matrix()
            t0 = ref[0, 1:4]
            for k in np.unique(w):
                g = s[w == k]
                if len(g) < 20:
                    continue
                obs = Obs(g.station, g.axis, g.sensor, g.angle)
                p = refine(obj.points, obs, sess.stations, model, R0, t0)
                rb.append(g.angle - predict(obj.points, p.R, p.t, sess.stations, model, obs))
        ra, rb = np.concatenate(ra), np.concatenate(rb)
        out[name] = {"at_libsurvive": (float(np.sqrt(np.mean(ra ** 2))), float(np.median(np.abs(ra)))),
                     "refit": (float(np.sqrt(np.mean(rb ** 2))), float(np.median(np.abs(rb)))),
                     "n": int(len(ra))}
    return out
