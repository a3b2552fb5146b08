"""The calibration panel: the tracker's fits (software/darkroom) run on what the source has,
scored against the truth the source knows.

Fits (:data:`FITS`, the page's choice):

- ``board``: calibfit.fit_known_points on a *simulated* planar board at known poses in front
  of each station (``calib-fit --method board``); the stations' OOTX calibration is the truth.
- ``station-poses``: stationpose.from_static_object on the source's objects at rest over the
  window (``station-poses``: each object placed at its known world pose - a recording's
  libsurvive POSE, the simulator's truth, a live session's origin); scored against the
  source's reference stations (a recording's libsurvive station poses).
- ``station-refine``: stationpose.refine_from_motion of station B (A is the gauge) from one
  object's angles, starting at the stations the tracker uses.
- ``calib-motion``: calibfit.fit_from_motion of both stations' ten parameters from one object,
  starting uncalibrated (``calib-fit --method motion``); the OOTX calibration is the truth.
- ``selfcal``: selfcal.self_calibrate of one object's sensor positions (``selfcal``).

All but ``board`` take the source's angle samples of the last ``window_s`` seconds
(:meth:`software.dashboard.sources.Source.window`). Results are plain dicts (JSON for the page);
not enough data, no object, no stations raise DarkRoomError with the reason.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from software.darkroom.calibration import DEFAULT_MODEL, get_model
from software.darkroom.errors import DarkRoomError
from software.darkroom.selfcal import MIN_SAMPLES

__all__ = ["FITS", "board_fit", "compute", "prepare", "run_fit"]

FITS = {
    "board": "calibration: simulated board at known poses (calib-fit --method board)",
    "station-poses": "station poses from the objects at rest (station-poses)",
    "station-refine": "station B refined from an object's motion (refine_from_motion)",
    "calib-motion": "calibration from an object's angles (calib-fit --method motion)",
    "selfcal": "sensor positions of an object (selfcal)",
}


def board_fit(stations, model=DEFAULT_MODEL, cycles=4, noise_rad=65e-6, seed=0):
    """Per station with a calibration: fitted table, RMS residual, angle error (urad)."""
    from software.darkroom.calibfit import board_object, board_poses, fit_known_points
    from software.darkroom.sim import Simulator, static
    model = get_model(model)
    board = board_object()
    out = []
    for st in stations or []:
        if st.cal is None:
            continue
        P, ax, an = [], [], []
        for i, (R, t) in enumerate(board_poses(st)):
            hits = Simulator([st], [board], {board.id: static(R, t)}, noise_rad=noise_rad,
                             seed=seed + i).run(0.0, cycles * 4 / 120)
            P.append(st.to_station(board.points[[h.sensor for h in hits]] @ R.T + t))
            ax += [h.axis for h in hits]
            an += [h.angle for h in hits]
        f = fit_known_points(np.vstack(P), np.array(ax), np.array(an), model, station=st.index)
        out.append(_cal_row(f, st.cal, model))
    if not out:
        raise DarkRoomError("calibration fit: no station with a calibration yet (OOTX not decoded "
                            "or stations not located)")
    return out


def _cal_row(f, truth, model):
    """One station's CalFit for the page: table, residual, angle error vs ``truth`` (urad)."""
    from software.darkroom.calibfit import angle_error
    row = {"station": "AB"[f.station], "table": f.table(truth), "rms_urad": f.rms * 1e6, "n": f.n,
           "vec": f.vec, "angle_error_urad": None, "uncalibrated_urad": None}
    if truth is not None:
        row["angle_error_urad"] = angle_error(f.cal, truth, model) * 1e6
        row["uncalibrated_urad"] = angle_error(None, truth, model) * 1e6
    return row


def _pose_row(st, ref, rms=None):
    q = Rotation.from_matrix(st.R).as_quat(scalar_first=True)
    row = {"station": "AB"[st.index], "position": st.t, "quaternion": q,
           "rms_urad": None if rms is None else rms * 1e6, "pos_err_mm": None, "rot_err_deg": None}
    if ref is not None and st.index in ref:
        row["pos_err_mm"], row["rot_err_deg"] = ref[st.index]["pos_mm"], ref[st.index]["rot_deg"]
    return row


def _need_stations(source):
    if not source.stations:
        raise DarkRoomError("no stations yet (OOTX not decoded or stations not located)")
    return list(source.stations)


def _object_rows(source, samples, oid, window_s, what):
    """(object, its tracker samples) of ``oid`` (default: the object with most samples);
    DarkRoomError below MIN_SAMPLES."""
    if not source.objects:
        raise DarkRoomError(f"{what}: the source tracks no object")
    if oid is None:
        counts = {o.id: sum(1 for s in samples if s[1] == o.id) for o in source.objects}
        oid = max(counts, key=counts.get)
    obj = next((o for o in source.objects if o.id == oid), None)
    if obj is None:
        raise DarkRoomError(f"{what}: no object {oid!r} (have {', '.join(o.id for o in source.objects)})")
    rows = [s for s in samples if s[1] == oid]
    if len(rows) < MIN_SAMPLES:
        raise DarkRoomError(f"{what}: object {oid!r} has only {len(rows)} angle samples in the last "
                            f"{window_s:g} s (needs {MIN_SAMPLES}); wait for more data or widen the window")
    return obj, rows


# Each fit: _prep_<fit>(source, samples, window_s, oid) -> kwargs (cheap, reads the source, in
# the server) and _fit_<fit>(**kwargs) -> result dict (the darkroom fit: picklable input, so
# the server runs it in a worker process).

def _prep_station_poses(source, samples, window_s, oid):
    from software.darkroom.bundle import object_rows
    from software.darkroom.session import STILL_RAD, angle_spread
    stations = _need_stations(source)
    parts, used, moving = [], [], {}
    for o in source.objects:
        if oid is not None and o.id != oid:
            continue
        rows = object_rows(samples, o.id)
        if len(rows) < MIN_SAMPLES:
            continue
        # at rest? the live session's test, on the interquartile range: the shared recording's
        # devices at rest spread <= 134 urad in any 0.3-5 s window (reflections spike its peak-to-peak to ~800),
        # the simulator's wandering object >= 2700 urad in 0.1 s
        spread = angle_spread(*np.array([r[1:] for r in rows]).T, trim=0.25)
        if spread > STILL_RAD:
            moving[o.id] = spread
            continue
        parts.append(source.static_part(o.id, rows))
        used.append(o.id)
    if not parts:
        raise DarkRoomError(f"station poses: no object at rest with {MIN_SAMPLES} angle samples in the last "
                            f"{window_s:g} s" + (" (moving: " + ", ".join(
                                f"{k} {v * 1e3:.2f} mrad" for k, v in moving.items()) + ")" if moving else ""))
    return {"parts": parts, "stations": stations, "ref": source.reference_stations(),
            "extra": {"objects_used": used, "objects_moving": moving}}


def _fit_station_poses(parts, stations, ref, extra, model):
    from software.darkroom.stationpose import compare_stations, locate_stations, merge_objects
    P, O = merge_objects(parts)
    est, rms, why = locate_stations(P, O, stations, model, "station poses")
    d = compare_stations(est, ref) if ref else {}
    return {**extra, "not_located": {"AB"[k]: v for k, v in why.items()},
            "stations": [_pose_row(s, d, rms[s.index]) for s in est], "relative": d.get("relative")}


def _prep_object(what):
    def prep(source, samples, window_s, oid):
        obj, rows = _object_rows(source, samples, oid, window_s, what)
        return {"obj": obj, "rows": rows, "stations": _need_stations(source),
                "ref": source.reference_stations(), "truth_is_config": source.reference_label == "simulator truth",
                "window_s": window_s}
    return prep


def _fit_station_refine(obj, rows, stations, ref, model, **_):
    from software.darkroom.bundle import object_obs
    from software.darkroom.stationpose import compare_stations, refine_from_motion
    obs, times = object_obs(rows, obj.id)
    est, res = refine_from_motion(obj.points, obs, times, stations, model, fixed=0)
    d = compare_stations(est, ref) if ref else {}
    out = [_pose_row(s, d, res.rms) for s in est]
    for r in out:
        r["fixed"] = r["station"] == "A"
    return {"objects_used": [obj.id], "stations": out, "relative": d.get("relative"),
            "rms_urad": res.rms * 1e6, "inliers": int(res.inliers.sum())}


def _fit_calib_motion(obj, rows, stations, model, **_):
    from software.darkroom.bundle import object_obs
    from software.darkroom.calibfit import fit_from_motion
    from software.darkroom.lighthouse import Station
    obs, times = object_obs(rows, obj.id)
    blank = [Station(s.index, s.R, s.t, None, s.name, s.ootx_id) for s in stations]   # start uncalibrated
    fits, res = fit_from_motion(obj.points, obs, times, blank, model, iterations=1)
    truth = {s.index: s.cal for s in stations}
    return {"objects_used": [obj.id], "rms_urad": res.rms * 1e6,
            "stations": [_cal_row(fits[k], truth.get(k), model) for k in sorted(fits)]}


def _fit_selfcal(obj, rows, stations, model, truth_is_config, window_s, **_):
    from software.darkroom.bundle import object_obs
    from software.darkroom.selfcal import MIN_ANGLES, self_calibrate_samples
    obs, _ = object_obs(rows, obj.id)
    seen = int((np.bincount(obs.sensor, minlength=len(obj)) >= MIN_ANGLES).sum())
    if seen < 3:   # the result is aligned to the config on the calibrated sensors (Kabsch)
        raise DarkRoomError(f"self-calibration: only {seen} sensors of {obj.id!r} have {MIN_ANGLES} angles "
                            f"in the last {window_s:g} s (needs 3); widen the window")
    r = self_calibrate_samples(obj, rows, stations, model, "self-calibration")
    ok = r.n_angles >= MIN_ANGLES
    return {"objects_used": [obj.id], "stations": [], "objects": [{
        "id": obj.id, "sensors": len(obj), "calibrated": int(ok.sum()), "rms_urad": r.rms * 1e6,
        "outliers": r.outliers, "moved_mm": r.moved * 1e3,
        "moved_median_mm": float(np.median(r.moved[ok]) * 1e3) if ok.any() else None,
        "moved_max_mm": float(np.max(r.moved[ok]) * 1e3) if ok.any() else None,
        "truth": "the source's object config" if truth_is_config else None}]}


_FITS = {"station-poses": (_prep_station_poses, _fit_station_poses),
         "station-refine": (_prep_object("station refine"), _fit_station_refine),
         "calib-motion": (_prep_object("calibration from motion"), _fit_calib_motion),
         "selfcal": (_prep_object("self-calibration"), _fit_selfcal)}


def prepare(name, source, window_s=2.0, oid=None, model=DEFAULT_MODEL):
    """The input of fit ``name`` (:data:`FITS`) from ``source``: (name, msg, kwargs), cheap;
    :func:`compute` runs the fit on it (picklable: the server sends it to a worker process)."""
    if name not in FITS:
        raise DarkRoomError(f"calibration fit {name!r}: not one of {', '.join(FITS)}")
    msg = {"type": "calib", "fit": name, "title": FITS[name], "reference": source.reference_label,
           "window": None, "n_samples": None, "objects": []}
    if name == "board":
        return name, msg, {"stations": list(source.stations or []), "model": model}
    samples = source.window(window_s)
    if not samples:
        raise DarkRoomError(f"{name}: no angle samples from the source yet")
    msg.update(window=[samples[0][0], samples[-1][0]], n_samples=len(samples), window_s=window_s)
    return name, msg, {**_FITS[name][0](source, samples, window_s, oid), "model": model}


def compute(name, msg, kw):
    """Run a :func:`prepare`d fit; the page's ``calib`` message."""
    if name == "board":
        return {**msg, "stations": board_fit(**kw)}
    kw = {**kw, "model": get_model(kw["model"])}
    try:
        return {**msg, **_FITS[name][1](**kw)}
    except (np.linalg.LinAlgError, ValueError) as e:   # e.g. too few frames for a least-squares fit
        raise DarkRoomError(f"{name}: the fit failed on {msg['n_samples']} samples ({type(e).__name__}: {e})") from None


def run_fit(name, source, window_s=2.0, oid=None, model=DEFAULT_MODEL):
    """Fit ``name`` on ``source`` in this thread (:func:`prepare` + :func:`compute`)."""
    return compute(*prepare(name, source, window_s, oid, model))
