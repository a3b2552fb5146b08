"""Base-station poses (thesis DarkRoom buttons G/H) and the stations file the tracker loads.

- :func:`from_static_object`: a static object of known geometry at a known world pose
  (default: the object frame *is* the world frame) seen by every station: per station the
  object's pose in the station frame from that station's angles alone (OpenCV IPPE for a
  coplanar object, SQPnP otherwise, on the median angle per sensor/axis; every candidate
  refined by least squares on all its angles), inverted into the station's world pose.
  Needs >= 4 sensors seen on both axes by each station; a planar object whose two mirror
  solutions fit equally well (residuals within 2x, > 2 deg apart) leaves that station out
  with the reason ``ambiguous``.
- :func:`locate_stations`: the same, refusing (DarkRoomError) when no station is located.
- :func:`merge_objects`: several static objects at known poses used as one.
- :func:`refine_from_motion`: the object moved around; all station poses except the gauge
  station ``fixed`` and one motion state per frame are fitted jointly
  (:func:`software.darkroom.bundle.bundle`), outliers rejected.
- :func:`save_stations` writes a libsurvive-style JSON (``lighthouseN.pose`` x y z qw qx qy
  qz + ``fcal*``) that ``track --stations`` / ``listen --stations`` and
  :func:`software.darkroom.recfile.stations_from_config` load.
- :func:`compare_stations`: position (mm) / orientation (deg) differences, absolute and of
  the gauge-free relative pose of station B seen from station A.
"""
from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from .bundle import bundle, initial_frames, make_frames
from .estimators import _CV_FROM_STATION, AMBIGUITY_FLOOR, Obs, is_coplanar, refine, station_pixels
from .lighthouse import Station
from .quality import rot_angle_deg


def _median_obs(obs):
    """One observation per (station, sensor, axis): the median angle (static object)."""
    key = obs.station * 100000 + obs.sensor * 2 + obs.axis
    u, inv = np.unique(key, return_inverse=True)
    med = np.array([np.median(obs.angle[inv == i]) for i in range(len(u))])
    first = np.array([np.flatnonzero(inv == i)[0] for i in range(len(u))])
    return Obs(obs.station[first], obs.axis[first], obs.sensor[first], med)


def _candidates(points, med, obs, local, model):
    """Refined poses (best first) of the object in one station's frame from every PnP solution."""
    pix = station_pixels(med, [local], model).get(local.index)
    if pix is None or len(pix[0]) < 4:
        return []
    ids, uv = pix
    flag = cv2.SOLVEPNP_IPPE if is_coplanar(points) else cv2.SOLVEPNP_SQPNP
    try:
        n, rv, tv, _ = cv2.solvePnPGeneric(points[ids].astype(np.float64),
                                           np.stack([uv[:, 0], -uv[:, 1]], -1).astype(np.float64),
                                           np.eye(3), None, flags=flag)
    except cv2.error:
        return []
    out = []
    for r, t in zip(rv[:n], tv[:n]):
        p = refine(points, obs, [local], model, _CV_FROM_STATION @ cv2.Rodrigues(r)[0], _CV_FROM_STATION @ t.ravel())
        if p is not None:
            out.append(p)
    return sorted(out, key=lambda p: p.rms)


def from_static_object(points, obs, stations, model, object_pose=None, reasons=None):
    """Station poses from a static object (module doc). ``stations``: Stations whose index
    and calibration are used (their poses are ignored); ``object_pose``: (R, t) object to
    world (default identity). Returns (list of Station, {index: rms rad}); a station that
    cannot be located is left out of the list and, if ``reasons`` (a dict) is given, its
    index maps to the reason (``too_few_sensors`` < 4 seen on both axes, ``ambiguous``)."""
    R_wo, t_wo = (np.eye(3), np.zeros(3)) if object_pose is None else map(np.asarray, object_pose)
    out, rms = [], {}
    reasons = {} if reasons is None else reasons
    med = _median_obs(obs)
    for s in stations:
        local = Station(s.index, np.eye(3), np.zeros(3), s.cal, s.name, s.ootx_id)
        m_med, m_all = med.station == s.index, obs.station == s.index
        cands = _candidates(points, med.subset(m_med), obs.subset(m_all), local, model)
        if not cands:
            reasons[s.index] = "too_few_sensors"
            continue
        p = cands[0]   # object in station frame
        if len(cands) > 1 and cands[1].rms < max(2 * p.rms, AMBIGUITY_FLOOR) and rot_angle_deg(p.R, cands[1].R) > 2:
            reasons[s.index] = "ambiguous"
            continue
        R = R_wo @ p.R.T
        out.append(Station(s.index, R, t_wo - R @ p.t, s.cal, s.name, s.ootx_id))
        rms[s.index] = p.rms
    return out, rms


def locate_stations(points, obs, stations, model, source="", object_pose=None):
    """:func:`from_static_object` that refuses when no station could be located: returns
    (list of Station, {index: rms rad}, {index: reason a station was left out})."""
    from .errors import DarkRoomError
    why = {}
    est, rms = from_static_object(points, obs, stations, model, object_pose, reasons=why)
    if not est:
        raise DarkRoomError(f"{source + ': ' if source else ''}no station could be located ({why})")
    return est, rms, why


def merge_objects(parts):
    """Several static objects at known world poses as one rigid 'object' in world
    coordinates: parts = [(points (N,3), Obs, (R, t) object to world)]. Returns (points,
    Obs) with sensor indices offset per part - two devices metres apart constrain a
    station's distance far better than one 15 cm device."""
    pts, st, ax, se, an = [], [], [], [], []
    n = 0
    for P, o, (R, t) in parts:
        pts.append(np.asarray(P) @ np.asarray(R).T + t)
        st.append(o.station), ax.append(o.axis), se.append(o.sensor + n), an.append(o.angle)
        n += len(P)
    return np.vstack(pts), Obs(np.concatenate(st), np.concatenate(ax), np.concatenate(se), np.concatenate(an))


def refine_from_motion(points, obs, times, stations, model, fixed=0, frame_s=2 / 30, estimator="mlpe"):
    """Refine all station poses but ``fixed`` (the world-frame gauge) from a moving object.
    Returns (list of Station, BundleResult)."""
    frames = make_frames(times, frame_s)
    R0, t0 = initial_frames(points, obs, times, frames, stations, model, estimator)
    fit = tuple(s.index for s in stations if s.index != fixed)
    res = bundle(points, obs, times, frames, stations, model, R0, t0, fit_pose=fit)
    return res.stations, res


def _cal_json(cal):
    from .calibration import ZERO_CAL
    return (cal or ZERO_CAL).libsurvive_dict()


def save_stations(path, stations, extra=None):
    """Write stations as libsurvive-style JSON (loadable by ``stations_from_config``)."""
    d = dict(extra or {})
    for s in stations:
        q = Rotation.from_matrix(s.R).as_quat(scalar_first=True)
        e = {"index": s.index, "pose": [*map(float, s.t), *map(float, q)], **_cal_json(s.cal)}
        if s.ootx_id is not None:
            e["id"] = int(s.ootx_id)
        d[f"lighthouse{s.index}"] = e
    Path(path).write_text(json.dumps(d, indent=1))
    return path


def compare_stations(est, ref):
    """Differences of estimated vs reference stations (lists of Station): per index
    {"pos_mm", "rot_deg"} and, when both have stations 0 and 1, "relative": B in A's frame
    {"pos_mm", "rot_deg", "baseline_mm"} (independent of the world frame)."""
    e, r = {s.index: s for s in est}, {s.index: s for s in ref}
    out = {k: {"pos_mm": float(np.linalg.norm(e[k].t - r[k].t) * 1e3), "rot_deg": rot_angle_deg(e[k].R, r[k].R)}
           for k in sorted(set(e) & set(r))}
    if {0, 1} <= set(e) & set(r):
        def rel(m):
            return m[0].R.T @ m[1].R, m[0].R.T @ (m[1].t - m[0].t)
        (Re, te), (Rr, tr) = rel(e), rel(r)
        out["relative"] = {"pos_mm": float(np.linalg.norm(te - tr) * 1e3), "rot_deg": rot_angle_deg(Re, Rr),
                           "baseline_mm": float((np.linalg.norm(te) - np.linalg.norm(tr)) * 1e3)}
    return out
