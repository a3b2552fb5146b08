"""What the dashboard knows, fed by the tracker's bus (publisher threads) and read as
snapshots by the server's event loop: the latest poses with their error against the truth,
trails, lit sensors, angle batches, rates, OOTX events, and the recording file."""
from __future__ import annotations

import json
import math
import threading
import time
from collections import defaultdict, deque

import numpy as np

from software.darkroom.estimators import CHOICES
from software.darkroom.live import TOPICS
from software.darkroom.quality import rot_angle_deg

from .calib import FITS as CALIB_FITS

__all__ = ["LiveState", "dumps"]

SWEEPS_PER_S = 120.0 / 4      # each (station, axis) sweeps 30 times a second
LIT_S = 0.1                   # a sensor hit within this long is drawn lit


class LiveState:
    """``push(msg)`` sends a message to every page at once (poses); the rest is read by
    :meth:`status` and :meth:`angles_msg`. ``source``/``motors`` as in ``Dashboard``."""

    def __init__(self, bus, source=None, motors=None, push=lambda msg: None):
        self.bus, self.source, self.motors, self._push = bus, source, motors, push
        self._lock = threading.Lock()
        self._angles = []                               # batch since the last push
        self._lit = {}                                  # (obj, sensor, station) -> wall time
        self._last_pose = {}                            # obj -> pose message (+ error)
        self._trail = defaultdict(lambda: deque(maxlen=60))
        self._rates = {}                                # obj -> rates_hz
        self._stats = {}
        self._ootx_bus = {}
        self._pose_times = deque(maxlen=200)
        self._record = None
        self._rec_lock = threading.Lock()
        self._unsub = []

    def attach(self):
        self._unsub = [self.bus.subscribe(t, self._on(t)) for t in TOPICS]

    def detach(self):
        for u in self._unsub:
            u()
        self._unsub = []
        self.stop_recording()

    # ---- recording
    @property
    def recording(self):
        return self._record.name if self._record else None

    def start_recording(self, path):
        with self._rec_lock:
            self._record = open(path, "w", buffering=1)

    def stop_recording(self):
        """Close the recording; returns its file name (None when none was open)."""
        with self._rec_lock:
            f, self._record = self._record, None
            if f is not None:
                f.close()
                return f.name
        return None

    # ---- bus side (publisher threads)
    def _on(self, topic):
        def cb(payload):
            now = time.time()
            if self._record is not None:
                line = dumps({"wall": now, "topic": topic, "payload": payload}) + "\n"
                with self._rec_lock:   # publishers in several threads; the button closes it
                    if self._record is not None:
                        self._record.write(line)
            if topic == "angles":
                with self._lock:
                    self._angles.append((payload["t"], payload["object"], payload["sensor"],
                                         payload["station"], payload["axis"], payload["angle"]))
                    self._lit[(payload["object"], payload["sensor"], payload["station"])] = now
            elif topic == "pose":
                self._on_pose(payload, now)
            elif topic == "rates":
                with self._lock:
                    self._rates[payload["object"]] = payload["rates_hz"]
            elif topic == "stats":
                with self._lock:
                    self._stats[payload.get("source", "?")] = payload.get("counts", {})
            elif topic == "ootx":
                with self._lock:
                    self._ootx_bus[payload["station"]] = payload
        return cb

    def _on_pose(self, p, now):
        msg = {"type": "pose", "object": p["object"], "t": p["t"], "position": p["position"],
               "quaternion": p["quaternion"], "method": p.get("method"), "n": p.get("n"),
               "rms_rad": p.get("rms_rad"), "sigma_pos_m": p.get("sigma_pos_m"),
               "t_wall": now, "error_mm": None, "error_deg": None}
        truth = self.source.truth(p["object"], p["t"]) if self.source is not None else None
        if truth is not None:
            R, pt = truth
            msg["error_mm"] = float(np.linalg.norm(np.asarray(p["position"]) - pt) * 1e3)
            msg["error_deg"] = rot_angle_deg(_quat_R(p["quaternion"]), R)
        with self._lock:
            self._last_pose[p["object"]] = msg
            self._trail[p["object"]].append(p["position"])
            self._pose_times.append(now)
            msg["rate_hz"] = self.pose_rate(now)
        self._push(msg)

    def pose_rate(self, now):
        ts = [t for t in self._pose_times if t > now - 2.0]
        return len(ts) / 2.0

    # ---- snapshots (event loop)
    def angles_msg(self):
        with self._lock:
            batch, self._angles = self._angles, []
        if not batch:
            return None
        series = defaultdict(lambda: defaultdict(list))
        for t, obj, s, k, a, ang in batch[-4000:]:
            series[f"{obj}:{'AB'[k]}{a}"][s].append([t, ang])
        return {"type": "angles", "series": series}

    def scene(self, now):
        src = self.source
        st = []
        for s in (src.stations or []) if src else []:
            st.append({"name": "AB"[s.index], "index": s.index, "t": s.t.tolist(), "R": s.R.tolist()})
        objs = []
        for o in (src.objects if src else []):
            pose = self._last_pose.get(o.id)
            if pose is None:
                continue
            R, t = _quat_R(pose["quaternion"]), np.asarray(pose["position"])
            pw = o.points @ R.T + t
            lit = {k: [i for i in range(len(o)) if now - self._lit.get((o.id, i, k), -1e9) < LIT_S]
                   for k in (0, 1)}
            objs.append({"id": o.id, "sensors": pw.tolist(), "lit": lit,
                         "trail": list(self._trail[o.id]), "position": t.tolist(),
                         "quaternion": [float(q) for q in pose["quaternion"]]})
        return {"stations": st, "objects": objs}

    def _rates_table(self):
        out = {}
        for obj, rates in self._rates.items():
            per = defaultdict(float)
            for key, hz in rates.items():
                per[int(key.split("/")[0])] += hz
            n = max(per) + 1 if per else 0
            for o in (self.source.objects if self.source else []):
                if o.id == obj:
                    n = len(o)
            rows = []
            for s in range(n):
                hz = per.get(s, 0.0)
                seen = sum(1 for key in rates if int(key.split("/")[0]) == s)
                # a sensor seen by a station/axis should be hit on each of its 30 sweeps/s
                lost = max(0.0, seen * SWEEPS_PER_S - hz)
                rows.append({"sensor": s, "hz": round(hz, 1), "lost_per_s": round(lost, 1)})
            out[obj] = rows
        return out

    def status(self):
        """The status snapshot the page gets (also handy for tests and the demo)."""
        now = time.time()
        src = self.source
        # the source's own locks are taken outside ours (its threads publish into ours)
        ootx, counters = (src.ootx(), src.counters()) if src else ({}, {})
        with self._lock:
            msg = {"type": "status", "wall": now, "source": src.name if src else "bus",
                   "state": getattr(src, "state", ""), "source_error": getattr(src, "error", None),
                   "ootx": ootx, "ootx_bus": dict(self._ootx_bus),
                   "counters": counters, "stats": dict(self._stats),
                   "rates": self._rates_table(), "estimator": getattr(src, "estimator", None),
                   "estimators": list(CHOICES), "calib_fits": CALIB_FITS,
                   "objects": [{"id": o.id, "sensors": len(o),
                                "pose": self._last_pose.get(o.id)} for o in (src.objects if src else [])],
                   "scene": self.scene(now), "pose_rate_hz": self.pose_rate(now),
                   "recording": self.recording,
                   "bus_errors": self.bus.errors}
        if self.motors is not None:
            m = self.motors
            hist = list(m.history)[-300:]
            msg["motors"] = {"rows": m.rows, "error": m.error, "busy": m.busy,
                             "history": [[t, {str(k): v for k, v in d.items()}] for t, d in hist]}
        return msg


def _quat_R(q):
    from scipy.spatial.transform import Rotation
    return Rotation.from_quat(q, scalar_first=True).as_matrix()


def _clean(o):
    """NaN/inf -> None: JavaScript's JSON.parse refuses them (e.g. an infinite sigma)."""
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, dict):
        return {k: _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    return o


def dumps(msg):
    try:
        return json.dumps(msg, allow_nan=False, default=_jsonable)
    except ValueError:
        return json.dumps(_clean(json.loads(json.dumps(msg, default=_jsonable))), allow_nan=False)


def _jsonable(o):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        v = float(o)
        return v if math.isfinite(v) else None
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (set, tuple, deque)):
        return list(o)
    return str(o)
