"""Command line: ``python -m software.darkroom <command> ...`` (``--help`` on each).

User errors (bad files, fields, options) print one ``error: ...`` line and exit 2.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from .calibration import DEFAULT_MODEL, MODELS
from .data import DEFAULT_REC
from .errors import DarkRoomError
from .estimators import CHOICES, ESTIMATORS, why_not



def _hostport(s):
    host, _, port = s.rpartition(":")
    try:
        return host or "127.0.0.1", int(port)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT, got {s!r}") from None


def _outputs(args, bus):
    from .outputs import CsvWriter, JsonlWriter, UdpPoseSender
    sinks = []
    if getattr(args, "csv", None):
        sinks.append(CsvWriter(args.csv))
    if getattr(args, "jsonl", None):
        sinks.append(JsonlWriter(args.jsonl))
    if getattr(args, "udp_out", None):
        sinks.append(UdpPoseSender(*args.udp_out))
    for s in sinks:
        bus.subscribe("pose", s)
    return sinks


def _positive(kind):
    """argparse type: a number > 0 (int or float), error naming the allowed range."""
    def conv(s):
        try:
            v = kind(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number > 0, got {s!r}") from None
        if not (v > 0 and np.isfinite(v)):
            raise argparse.ArgumentTypeError(f"must be > 0, got {s}")
        return v
    return conv


def _nonneg(s):
    try:
        v = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {s!r}") from None
    if not (v >= 0 and np.isfinite(v)):
        raise argparse.ArgumentTypeError(f"must be >= 0, got {s}")
    return v


def _common(p, rec=True):
    if rec:
        p.add_argument("recording", nargs="?", default=str(DEFAULT_REC),
                       help="libsurvive .rec/.rec.gz (default: the shared recording)")
        p.add_argument("--json", help="libsurvive .rec.json with station poses + OOTX (default: beside it)")
    p.add_argument("--model", default=DEFAULT_MODEL, choices=sorted(MODELS), help="calibration model")
    p.add_argument("--estimator", default="auto", choices=CHOICES,
                   help="pose estimator (auto: the first of epnp, pnp, mlpe, tpe that gives a pose)")
    p.add_argument("--no-refine", action="store_true", help="skip the least-squares refinement")


def _rejections(tracker):
    """One line: rejected candidate poses by reason (quality.REASONS)."""
    r = {k: v for k, v in sorted(tracker.rejected.items()) if v}
    return f"rejected poses {sum(r.values())}: {r if r else 'none'}"


def _check_estimator(name, objs, stations, what="--estimator"):
    """DarkRoomError if estimator ``name`` can never work for one of the objects."""
    for o in objs:
        why = why_not(name, o.points, len(stations))
        if why:
            raise DarkRoomError(f"{what} {name}: object {o.id!r}: {why}; try {what} auto")


def cmd_replay(args):
    from .agreement import load_libsurvive_session
    from .tracker import Tracker
    sess = load_libsurvive_session(args.recording, args.json)
    devs = args.device or sorted(sess.samples)
    for d in devs:
        if d not in sess.samples:
            raise DarkRoomError(f"{args.recording}: no device {d!r} (have {sorted(sess.samples)})")
    _check_estimator(args.estimator, [sess.objects[d] for d in devs], sess.stations)
    tr = Tracker([sess.objects[d] for d in devs], sess.stations, model=args.model,
                 estimator=args.estimator, refine=not args.no_refine)
    sinks = _outputs(args, tr.bus)
    merged = sorted((float(r.t), d, int(r.sensor), int(r.station), int(r.axis), float(r.angle))
                    for d in devs for r in sess.samples[d])
    t0 = time.perf_counter()
    tr.feed_many(merged)
    tr.flush()
    el = time.perf_counter() - t0
    for s in sinks:
        s.close()
    print(f"recording {args.recording}: malformed lines {sum(v for k, v in sess.recording.stats.items() if k.startswith('bad:'))}")
    for d in devs:
        ps = [p for p in tr.poses if p.object == d]
        print(f"{d}: {len(ps)} poses ({args.estimator}, model {args.model})")
    print(_rejections(tr))
    if not tr.poses:
        print(f"error: {args.recording}: no pose published", file=sys.stderr)
        return 1
    print(f"runtime {el / len(tr.poses) * 1e3:.2f} ms per pose")
    return 0


def cmd_compare(args):
    from .agreement import compare_poses, load_libsurvive_session, track_session
    sess = load_libsurvive_session(args.recording, args.json)
    print("device estimator model            n  pos_med_mm pos_rmse_mm rot_med_deg rot_rmse_deg")
    ests = [args.estimator] if args.estimator != "all" else sorted(ESTIMATORS)
    matched = 0
    for d in sorted(sess.samples):
        for e in ests:
            tr = []
            c = compare_poses(track_session(sess, d, e, args.model, not args.no_refine, tracker=tr), sess.reference(d))
            if not c["n"]:
                print(f"{d:6s} {e:9s} {args.model:16s}    0  (no pose matched; {_rejections(tr[0])})")
                continue
            matched += c["n"]
            print(f"{d:6s} {e:9s} {args.model:16s} {c['n']:4d} {c['pos_median_mm']:10.2f} {c['pos_rmse_mm']:11.2f}"
                  f" {c['rot_median_deg']:11.3f} {c['rot_rmse_deg']:12.3f}  {_rejections(tr[0])}")
    if not matched:
        print(f"error: {args.recording}: no pose matched a libsurvive POSE record", file=sys.stderr)
        return 1
    return 0


def cmd_models(args):
    from .agreement import load_libsurvive_session, model_residuals
    sess = load_libsurvive_session(args.recording, args.json)
    res = model_residuals(sess)
    print("model                 at-libsurvive-POSE rms/median [mrad]   refit rms/median [mrad]")
    for k, v in sorted(res.items(), key=lambda kv: kv[1]["refit"][1]):
        a, b = v["at_libsurvive"], v["refit"]
        print(f"{k:22s} {a[0] * 1e3:8.3f} / {a[1] * 1e3:6.3f}              {b[0] * 1e3:8.3f} / {b[1] * 1e3:6.3f}")
    best = min(res, key=lambda k: res[k]["refit"][1])
    print(f"best fit: {best}; default model: {DEFAULT_MODEL}")
    return 0


def _stations_arg(path):
    from .angles import load_stations
    return load_stations(path)


PLAIN_SUFFIXES = (".csv", ".jsonl", ".ndjson")


def _plain(args, path, need_stations=True):
    """Plain angle input (software/darkroom/angles.py): (objects, stations, samples, stats)."""
    from .angles import read_angles
    from .objects import load_objects
    if not args.objects:
        raise DarkRoomError(f"{path}: plain angle input needs --objects (the sensor layouts)")
    if need_stations and not args.stations:
        raise DarkRoomError(f"{path}: plain angle input needs --stations (station poses)")
    objs = load_objects(args.objects)
    stations = _stations_arg(args.stations) if args.stations else None
    samples, stats = read_angles(path, objs)
    print(f"{path}: {len(samples)} angles; rejected rows {dict(stats) or 'none'}")
    return objs, stations, samples, stats


def _print_poses(tr, objs):
    for o in objs:
        ps = [p for p in tr.poses if p.object == o.id]
        if ps:
            p = ps[-1].pose
            print(f"  {o.id}: {len(ps)} poses, last position {np.round(p.t, 4).tolist()} "
                  f"(1-sigma {p.sigma_pos * 1e3:.2f} mm, {np.degrees(p.sigma_rot):.2f} deg)")
        else:
            print(f"  {o.id}: no pose")


def cmd_simulate(args):
    from . import scenarios
    from .inputs import write_drec
    from .objects import load_objects
    from .sim import Simulator, hits_to_words, static, words_to_packets
    objs = load_objects(args.objects) if args.objects else scenarios.bench_objects()
    stations = scenarios.two_stations(calibrated=not args.uncalibrated)
    poses = scenarios.random_poses(len(objs), seed=args.seed)
    # spread several objects apart so they do not overlap
    traj = {o.id: static(R, t + [0.3 * i, 0, 0]) for i, (o, (R, t)) in enumerate(zip(objs, poses))}
    if args.motion != "static":   # moving scenes (docs/darkroom.md): one object
        if len(objs) != 1:
            raise DarkRoomError(f"--motion {args.motion} simulates one object, got {len(objs)}")
        traj = {objs[0].id: scenarios.wander() if args.motion == "wander" else scenarios.circle(args.speed)}
    sim = Simulator(stations, objs, traj, noise_rad=args.noise, seed=args.seed)
    hits = sim.run(0.0, args.duration)
    t_us, words = hits_to_words(hits, objs)
    print(f"simulated {len(hits)} hits, {len(objs)} object(s), {args.duration} s")
    for o, (R, t) in zip(objs, poses):
        print(f"  {o.id}: true position {np.round(traj[o.id](0)[1], 4).tolist()}")
    if args.drec:
        st = {f"lighthouse{s.index}": {"index": s.index, "pose": [*s.t, *_quat(s.R)],
                                        **_cal_json(s.cal)} for s in stations}
        write_drec(args.drec, t_us, words, objs, st)
        print(f"wrote {args.drec}")
    if args.udp:
        import socket
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        pk = words_to_packets(t_us, words, timestamped=not args.plain)
        for p in pk:
            sock.sendto(p, args.udp)
        print(f"sent {len(pk)} datagrams to {args.udp[0]}:{args.udp[1]}")
    return 0


def _quat(R):
    from scipy.spatial.transform import Rotation
    return Rotation.from_matrix(R).as_quat(scalar_first=True).tolist()


def _cal_json(cal):
    from .calibration import ZERO_CAL
    return (cal or ZERO_CAL).libsurvive_dict()


def _load_drec(args):
    """A .drec recording with its objects (``--objects`` or the header's) and stations
    (``--stations`` or the header's): ``(hdr, t_us, words, stats, objects, stations)``."""
    from .inputs import read_drec
    from .objects import assign_channels, load_objects, object_from_dict
    from .recfile import stations_from_config
    hdr, t_us, words, stats = read_drec(args.drec)
    if args.objects:
        objs = load_objects(args.objects)
    elif "objects" in hdr:
        objs = assign_channels([object_from_dict(d, args.drec, i) for i, d in enumerate(hdr["objects"])])
    else:
        raise DarkRoomError(f"{args.drec}: no objects in the header; pass --objects")
    stations = _stations_arg(args.stations) if args.stations else stations_from_config(hdr.get("stations", {}), args.drec)
    return hdr, t_us, words, stats, objs, stations


def cmd_track(args):
    from .inputs import SensorMap, WordDecoder
    from .tracker import Tracker
    if Path(args.drec).suffix.lower() in PLAIN_SUFFIXES:
        objs, stations, samples, _ = _plain(args, args.drec)
        _check_estimator(args.estimator, objs, stations)
        tr = Tracker(objs, stations, model=args.model, estimator=args.estimator, refine=not args.no_refine)
        sinks = _outputs(args, tr.bus)
        tr.feed_many(samples)
        tr.flush()
        for s in sinks:
            s.close()
        _print_poses(tr, objs)
        print(_rejections(tr))
        if not tr.poses:
            print(f"error: {args.drec}: no pose published", file=sys.stderr)
            return 1
        return 0
    hdr, t_us, words, stats, objs, stations = _load_drec(args)
    dec = WordDecoder(SensorMap.from_objects(objs))
    _check_estimator(args.estimator, objs, stations)
    tr = Tracker(objs, stations, model=args.model, estimator=args.estimator, refine=not args.no_refine)
    sinks = _outputs(args, tr.bus)
    tr.feed_many(dec.decode(t_us * 1e-6, words))
    tr.flush()
    for s in sinks:
        s.close()
    print(f"{args.drec}: {len(words)} words; rejected lines {dict(stats)}; rejected words "
          f"{ {k: v for k, v in dec.stats.items() if k != 'words_ok'} }")
    for o in objs:
        ps = [p for p in tr.poses if p.object == o.id]
        if ps:
            print(f"  {o.id}: {len(ps)} poses, last position {np.round(ps[-1].pose.t, 4).tolist()}")
        else:
            print(f"  {o.id}: no pose")
    print(_rejections(tr))
    if not tr.poses:
        print(f"error: {args.drec}: no pose published", file=sys.stderr)
        return 1
    return 0


def cmd_listen(args):
    from .inputs import SensorMap, UdpReceiver, WordDecoder
    from .objects import load_objects
    from .tracker import Tracker
    objs = load_objects(args.objects)
    stations = _stations_arg(args.stations)
    _check_estimator(args.estimator, objs, stations)
    tr = Tracker(objs, stations, model=args.model, estimator=args.estimator, refine=not args.no_refine)
    sinks = _outputs(args, tr.bus)
    rx = UdpReceiver(WordDecoder(SensorMap.from_objects(objs)), args.bind[0], args.bind[1])
    print(f"listening on {args.bind[0]}:{rx.port} for {args.duration} s")
    end = time.monotonic() + args.duration
    while time.monotonic() < end:
        tr.feed_many(rx.poll(0.1))
    rx.close()
    for s in sinks:
        s.close()
    print(f"poses {len(tr.poses)}; packets {dict(rx.parser.stats)}; words {dict(rx.decoder.stats)}")
    print(_rejections(tr))
    return 0


def cmd_plot(args):
    from .agreement import compare_poses, load_libsurvive_session, track_session
    from .plots import plot_comparison
    sess = load_libsurvive_session(args.recording, args.json)
    dev = args.device
    if dev not in sess.samples:
        raise DarkRoomError(f"{args.recording}: no device {dev!r} (have {sorted(sess.samples)})")
    ref = sess.reference(dev)
    series = {}
    for e in sorted(ESTIMATORS):
        for m in (args.model, "none"):
            series[f"{e} {m}"] = compare_poses(track_session(sess, dev, e, m), ref)
    plot_comparison(args.out, ref[:, :4], series, title=f"{dev}: DarkRoom vs libsurvive POSE")
    print(f"wrote {args.out}")
    return 0


def cmd_import_config(args):
    from .objects import object_from_steamvr, save_objects
    from .recfile import read_recording
    rec = read_recording(args.recording, types=("CONFIG",))
    if not rec.configs:
        raise DarkRoomError(f"{args.recording}: no CONFIG lines")
    objs = [object_from_steamvr(c, d, frame=args.frame) for d, c in sorted(rec.configs.items())]
    save_objects(objs, args.out)
    print(f"wrote {len(objs)} object(s) {[o.id for o in objs]} to {args.out}")
    return 0


def cmd_motion(args):
    from .agreement import compare_poses, load_libsurvive_session
    from .motion import MotionTracker
    if args.angles:
        objs, stations, samples, _ = _plain(args, args.angles)
        _check_estimator(args.init, objs, stations, what="--init")
        mt = MotionTracker(objs, stations, model=args.model, init=args.init, window=args.window, at=args.at)
        sinks = _outputs(args, mt.bus)
        mt.feed_many(samples)
        for s in sinks:
            s.close()
        _print_poses(mt, objs)
        print(f"{_rejections(mt)}; motion resets {mt.resets}")
        if not mt.poses:
            print(f"error: {args.angles}: no pose published", file=sys.stderr)
            return 1
        return 0
    sess = load_libsurvive_session(args.recording, args.json)
    devs = args.device or sorted(sess.samples)
    for d in devs:
        if d not in sess.samples:
            raise DarkRoomError(f"{args.recording}: no device {d!r} (have {sorted(sess.samples)})")
        _check_estimator(args.init, [sess.objects[d]], sess.stations, what="--init")
    print("device  poses  n_matched  pos_med_mm pos_rmse_mm rot_med_deg rot_rmse_deg  |v| median m/s")
    total = 0
    for d in devs:
        mt = MotionTracker([sess.objects[d]], sess.stations, model=args.model, init=args.init,
                           window=args.window, at=args.at)
        sinks = _outputs(args, mt.bus)
        mt.feed_many((float(r.t), d, int(r.sensor), int(r.station), int(r.axis), float(r.angle))
                     for r in sess.samples[d])
        for s in sinks:
            s.close()
        c = compare_poses(mt.poses, sess.reference(d))
        total += len(mt.poses)
        print(f"{d}: {_rejections(mt)}; motion resets {mt.resets}")
        v = np.median([np.linalg.norm(vv) for *_, vv in mt.velocities]) if mt.velocities else float("nan")
        if not c["n"]:
            print(f"{d:6s} {len(mt.poses):6d}  0 (no POSE records matched)")
            continue
        print(f"{d:6s} {len(mt.poses):6d} {c['n']:9d} {c['pos_median_mm']:11.2f} {c['pos_rmse_mm']:11.2f}"
              f" {c['rot_median_deg']:11.3f} {c['rot_rmse_deg']:12.3f}  {v:8.4f}")
    if not total:
        print(f"error: {args.recording}: no pose published", file=sys.stderr)
        return 1
    return 0


def cmd_station_poses(args):
    from .agreement import load_libsurvive_session, static_part
    from .stationpose import compare_stations, merge_objects
    if args.angles:
        return _station_poses_plain(args)
    sess = load_libsurvive_session(args.recording, args.json)
    parts = []
    for d in args.device or sorted(sess.samples):
        if d not in sess.samples:
            raise DarkRoomError(f"{args.recording}: no device {d!r} (have {sorted(sess.samples)})")
        try:
            parts.append(static_part(sess, d))
        except DarkRoomError as e:
            raise DarkRoomError(f"{args.recording}: {e}") from None
    P, O = merge_objects(parts)
    est, rms = _locate_stations(args, args.recording, P, O, sess.stations)
    d = compare_stations(est, sess.stations)
    print(f"station poses from static {[p for p in (args.device or sorted(sess.samples))]} at libsurvive's POSE:")
    _print_stations(est, rms, d, "libsurvive")
    if "relative" in d:
        r = d["relative"]
        print(f"  B seen from A vs libsurvive: {r['pos_mm']:.1f} mm, {r['rot_deg']:.3f} deg, baseline {r['baseline_mm']:+.1f} mm")
    return _save_stations(args, est)


def _locate_stations(args, source, P, O, ref):
    """Station poses from merged static observations; says which station could not be located
    and why, and refuses when none could."""
    from .calibration import get_model
    from .stationpose import locate_stations
    est, rms, why = locate_stations(P, O, ref, get_model(args.model), str(source))
    for k, r in sorted(why.items()):
        print(f"  {'AB'[k]}: not located: {r}")
    return est, rms


def _print_stations(est, rms, d, against):
    """One line per located station: position, quaternion (w first), residual, and its error
    against the reference stations ``d`` (compare_stations) when given."""
    from scipy.spatial.transform import Rotation
    for s in est:
        q = Rotation.from_matrix(s.R).as_quat(scalar_first=True)
        vs = (f"  vs {against}: {d[s.index]['pos_mm']:.1f} mm, {d[s.index]['rot_deg']:.3f} deg"
              if s.index in d else "")
        print(f"  {'AB'[s.index]}: t {np.round(s.t, 4).tolist()} q {np.round(q, 5).tolist()}  "
              f"rms {rms[s.index] * 1e6:.0f} urad{vs}")


def _save_stations(args, est):
    from .stationpose import save_stations
    if args.out:
        save_stations(args.out, est)
        print(f"wrote {args.out} (load with: track --stations {args.out})")
    return 0


def _known_parts(args):
    """Plain angles + known object poses -> (stations or None, [(points, Obs, (R, t))])."""
    from .angles import load_known_poses
    from .bundle import object_obs
    if not args.known:
        raise DarkRoomError(f"{args.angles}: needs --known (the objects' world poses, e.g. from motion capture)")
    objs, stations, samples, _ = _plain(args, args.angles, need_stations=False)
    known = load_known_poses(args.known)
    parts = []
    for o in objs:
        obs, times = object_obs(samples, o.id)
        if not len(times):
            continue
        if o.id not in known:
            raise DarkRoomError(f"{args.known}: no pose for object {o.id!r} (have {sorted(known)})")
        parts.append((o.points, obs, known[o.id]))
    if not parts:
        raise DarkRoomError(f"{args.angles}: no angles of the configured objects")
    return stations, parts


def _station_poses_plain(args):
    from .lighthouse import Station
    from .stationpose import compare_stations, merge_objects
    stations, parts = _known_parts(args)
    P, O = merge_objects(parts)
    ref = stations or [Station(k, np.eye(3), np.zeros(3)) for k in sorted(set(O.station.tolist()))]
    est, rms = _locate_stations(args, args.angles, P, O, ref)
    _print_stations(est, rms, compare_stations(est, stations) if stations else {}, "--stations")
    return _save_stations(args, est)


def _calib_fit_plain(args):
    from .calibfit import angle_error, fit_known_points
    from .calibration import get_model
    if not args.stations:
        raise DarkRoomError(f"{args.angles}: calib-fit needs --stations (station poses)")
    stations, parts = _known_parts(args)
    model = get_model(args.model)
    for st in stations:
        P, ax, an = [], [], []
        for pts, o, (R, t) in parts:
            m = o.station == st.index
            P.append(st.to_station(pts[o.sensor[m]] @ np.asarray(R).T + t))
            ax.append(o.axis[m]), an.append(o.angle[m])
        P, ax, an = np.vstack(P), np.concatenate(ax), np.concatenate(an)
        if len(an) < 20:
            print(f"station {'AB'[st.index]}: only {len(an)} angles, not fitted")
            continue
        f = fit_known_points(P, ax, an, model, station=st.index)
        print(f.table(st.cal))
        if st.cal is not None:
            print(f"angle difference to the --stations calibration over +-60 x 45 deg: "
                  f"{angle_error(f.cal, st.cal, model) * 1e6:.1f} urad\n")
    return 0


def _sim_motion(args, obj, stations):
    from . import scenarios
    from .bundle import samples_to_obs
    from .sim import Simulator
    traj = scenarios.wander() if args.motion == "wander" else scenarios.circle(args.speed)
    hits = Simulator(stations, [obj], {obj.id: traj}, noise_rad=args.noise, seed=args.seed).run(0.0, args.duration)
    return samples_to_obs([(h.t, h.sensor, h.station, h.axis, h.angle) for h in hits])


def cmd_calib_fit(args):
    if args.angles:
        return _calib_fit_plain(args)
    from . import scenarios
    from .calibfit import angle_error, board_object, board_poses, fit_from_motion, fit_known_points
    from .calibration import get_model
    from .sim import Simulator, static
    model = get_model(args.model)
    truth = scenarios.two_stations()
    series = {}
    if args.method == "board":
        board = board_object()
        fits = {}
        for st in truth:
            P, ax, an, tt = [], [], [], []
            for i, (R, t) in enumerate(board_poses(st)):
                hits = Simulator([st], [board], {board.id: static(R, t)}, noise_rad=args.noise,
                                 seed=args.seed + i).run(0.0, args.cycles * 4 / 120)
                P.append(st.to_station(board.points[[h.sensor for h in hits]] @ R.T + t))
                ax += [h.axis for h in hits]
                an += [h.angle for h in hits]
                tt += [h.t + i * args.cycles / 30 for h in hits]
            P, ax, an = np.vstack(P), np.array(ax), np.array(an)
            fits[st.index] = f = fit_known_points(P, ax, an, model, station=st.index)
            series[f"station {'AB'[st.index]}"] = (np.array(tt), model.project(P, f.cal)[np.arange(len(P)), ax] - an)
    else:
        obj = scenarios.box_object(size=(0.5, 0.4, 0.3))
        obs, times = _sim_motion(args, obj, truth)
        fits, res = fit_from_motion(obj.points, obs, times, scenarios.two_stations(calibrated=False), model,
                                    iterations=1)
        for k in fits:
            m = res.inliers & (obs.station == k)
            series[f"station {'AB'[k]}"] = (times[m], res.residuals[m])
    for st in truth:
        f = fits[st.index]
        print(f.table(st.cal))
        print(f"angle error over +-60 x 45 deg: {angle_error(f.cal, st.cal, model) * 1e6:.1f} urad "
              f"(uncalibrated {angle_error(None, st.cal, model) * 1e6:.0f} urad)\n")
    if args.plot:
        from .plots import plot_residuals
        plot_residuals(args.plot, series, f"calibration fit ({args.method}): angle residuals")
        print(f"wrote {args.plot}")
    return 0


def cmd_selfcal(args):
    from .calibration import get_model
    from .inputs import SensorMap, WordDecoder
    from .objects import save_objects
    from .selfcal import MIN_ANGLES, self_calibrate_samples
    hdr, t_us, words, _, objs, stations = _load_drec(args)
    samples = list(WordDecoder(SensorMap.from_objects(objs)).decode(t_us * 1e-6, words))
    out = []
    for o in objs:
        r = self_calibrate_samples(o, samples, stations, get_model(args.model), args.drec)
        print(f"{o.id}: {int((r.n_angles >= MIN_ANGLES).sum())}/{len(o)} sensors calibrated, rms {r.rms * 1e6:.0f} urad, "
              f"{r.outliers} outlier angles rejected; moved (mm): {np.round(r.moved * 1e3, 2).tolist()}")
        out.append(r.object)
    save_objects(out, args.out)
    print(f"wrote {args.out}")
    return 0


class _Parser(argparse.ArgumentParser):
    """Option errors as one ``error: ...`` line (no usage block), exit 2."""

    def error(self, message):
        self.exit(2, f"error: {self.prog}: {message}\n")


def build_parser():
    p = _Parser(prog="python -m software.darkroom",
                                description="DarkRoom lighthouse tracking on the host (see docs/darkroom.md)")
    sub = p.add_subparsers(dest="cmd", required=True)

    s = sub.add_parser("replay", help="track the A angles of a libsurvive recording, write poses")
    _common(s)
    s.add_argument("--device", action="append", help="device(s) to track (default: all)")
    s.add_argument("--csv"), s.add_argument("--jsonl")
    s.add_argument("--udp-out", type=_hostport, metavar="HOST:PORT", help="send poses as JSON datagrams")
    s.set_defaults(fn=cmd_replay)

    s = sub.add_parser("compare", help="agreement of our poses with libsurvive's POSE records")
    _common(s)
    s.set_defaults(fn=cmd_compare)
    s.set_defaults(estimator="all")
    for a in s._actions:
        if a.dest == "estimator":
            a.choices = CHOICES + ["all"]

    s = sub.add_parser("models", help="reprojection residuals of each calibration model (model decision)")
    s.add_argument("recording", nargs="?", default=str(DEFAULT_REC))
    s.add_argument("--json")
    s.set_defaults(fn=cmd_models)

    s = sub.add_parser("simulate", help="simulate the bench scene: FPGA words to UDP and/or a .drec file")
    s.add_argument("--objects", help="object config (JSON/YAML); default: the bench sphere")
    s.add_argument("--duration", type=_positive(float), default=1.0, help="seconds of sweeps")
    s.add_argument("--noise", type=_nonneg, default=65e-6, help="angle noise 1-sigma, rad")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--uncalibrated", action="store_true", help="ideal stations (zero OOTX values)")
    s.add_argument("--motion", default="static", choices=("static", "wander", "circle"),
                   help="object motion: static random pose, slow Lissajous tumble, or a 0.4 m circle")
    s.add_argument("--speed", type=_positive(float), default=1.0, help="circle speed, m/s")
    s.add_argument("--drec", help="write the project's recording format")
    s.add_argument("--udp", type=_hostport, metavar="HOST:PORT", help="send datagrams")
    s.add_argument("--plain", action="store_true", help="plain 8-word ESP8266 datagrams (no timestamps)")
    s.set_defaults(fn=cmd_simulate)

    s = sub.add_parser("track", help="track a .drec recording (FPGA words) or plain angles (.csv/.jsonl)")
    s.add_argument("drec", help=".drec, or plain angles .csv/.jsonl (needs --objects, --stations)")
    s.add_argument("--objects", help="object config (default: from the header)")
    s.add_argument("--stations", help="libsurvive-style .json with station poses (default: header)")
    _common(s, rec=False)
    s.add_argument("--csv"), s.add_argument("--jsonl")
    s.add_argument("--udp-out", type=_hostport, metavar="HOST:PORT")
    s.set_defaults(fn=cmd_track)

    s = sub.add_parser("listen", help="track FPGA words arriving over UDP")
    s.add_argument("--objects", required=True)
    s.add_argument("--stations", required=True, help="libsurvive-style .json with station poses")
    s.add_argument("--bind", type=_hostport, default=("127.0.0.1", 7777), metavar="HOST:PORT")
    s.add_argument("--duration", type=_positive(float), default=10.0)
    _common(s, rec=False)
    s.add_argument("--csv"), s.add_argument("--jsonl")
    s.add_argument("--udp-out", type=_hostport, metavar="HOST:PORT")
    s.set_defaults(fn=cmd_listen)

    s = sub.add_parser("plot", help="plot estimator trajectories and errors vs libsurvive (thesis Fig. 4.3)")
    s.add_argument("recording", nargs="?", default=str(DEFAULT_REC))
    s.add_argument("--json")
    s.add_argument("--device", default="T20")
    s.add_argument("--model", default=DEFAULT_MODEL, choices=sorted(MODELS))
    s.add_argument("--out", default="darkroom_compare.png")
    s.set_defaults(fn=cmd_plot)

    s = sub.add_parser("import-config", help="export a recording's SteamVR CONFIGs as object config")
    s.add_argument("recording")
    s.add_argument("--out", required=True, help=".json or .yaml")
    s.add_argument("--frame", default="head", choices=("head", "trackref"))
    s.set_defaults(fn=cmd_import_config)

    s = sub.add_parser("motion", help="motion-aware (constant-velocity window) tracking of a recording vs libsurvive")
    _common(s)
    s.add_argument("--device", action="append", help="device(s) (default: all)")
    s.add_argument("--init", default="auto", choices=CHOICES, help="estimator for the first pose")
    s.add_argument("--angles", help="plain angles .csv/.jsonl instead of a recording (needs --objects, --stations)")
    s.add_argument("--objects", help="object config (with --angles)")
    s.add_argument("--stations", help="stations file (with --angles; plain or libsurvive schema)")
    s.add_argument("--window", type=_positive(float), default=1.5 * 4 / 120 + 2e-3, help="fit window, s")
    s.add_argument("--at", default="mid", choices=("end", "mid"),
                   help="report the pose at the window middle (default, 26 ms latency) or end (causal)")
    s.add_argument("--csv"), s.add_argument("--jsonl")
    s.add_argument("--udp-out", type=_hostport, metavar="HOST:PORT")
    s.set_defaults(fn=cmd_motion)

    s = sub.add_parser("station-poses", help="station poses from static devices at libsurvive's POSE; compare, write")
    s.add_argument("recording", nargs="?", default=str(DEFAULT_REC))
    s.add_argument("--json", help="libsurvive .rec.json (reference stations + OOTX)")
    s.add_argument("--device", action="append", help="static device(s) to use (default: all)")
    s.add_argument("--model", default=DEFAULT_MODEL, choices=sorted(MODELS))
    s.add_argument("--out", help="write the stations file (libsurvive-style JSON) the tracker loads")
    s.add_argument("--angles", help="plain angles .csv/.jsonl of static objects at --known poses")
    s.add_argument("--objects", help="object config (with --angles)")
    s.add_argument("--known", help="known object poses (with --angles), e.g. from motion capture")
    s.add_argument("--stations", help="reference stations to compare with (with --angles; optional)")
    s.set_defaults(fn=cmd_station_poses)

    s = sub.add_parser("calib-fit", help="fit the ten calibration parameters per station on the simulated scene")
    s.add_argument("--method", default="board", choices=("board", "motion"),
                   help="board: planar object at known poses (thesis Fig. 3.8); motion: moving 0.5 m box")
    s.add_argument("--cycles", type=_positive(int), default=4, help="board: cycles per board pose")
    s.add_argument("--duration", type=_positive(float), default=4.0, help="motion: seconds of sweeps")
    s.add_argument("--motion", default="wander", choices=("wander", "circle"))
    s.add_argument("--speed", type=_positive(float), default=0.3, help="circle speed, m/s")
    s.add_argument("--noise", type=_nonneg, default=65e-6, help="angle noise 1-sigma, rad")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--model", default=DEFAULT_MODEL, choices=sorted(MODELS))
    s.add_argument("--plot", help="write a residual plot (PNG)")
    s.add_argument("--angles", help="recorded plain angles .csv/.jsonl instead of the simulator")
    s.add_argument("--objects", help="object config (with --angles)")
    s.add_argument("--known", help="known object poses (with --angles), e.g. from motion capture")
    s.add_argument("--stations", help="station poses (with --angles)")
    s.set_defaults(fn=cmd_calib_fit)

    s = sub.add_parser("selfcal", help="sensor-position self-calibration from a .drec of a moving object")
    s.add_argument("drec")
    s.add_argument("--objects", help="object config (default: from the header)")
    s.add_argument("--stations", help="libsurvive-style .json with station poses (default: header)")
    s.add_argument("--model", default=DEFAULT_MODEL, choices=sorted(MODELS))
    s.add_argument("--out", required=True, help="calibrated object config (.json/.yaml)")
    s.set_defaults(fn=cmd_selfcal)
    return p


def main(argv=None):
    args = build_parser().parse_args(argv)
    try:
        return args.fn(args)
    except (DarkRoomError, ValueError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except Exception as e:   # a bug, but the user still gets one line, not a traceback
        print(f"error: {args.cmd}: internal error {type(e).__name__}: {e}", file=sys.stderr)
        return 3
