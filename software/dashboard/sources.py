"""Data sources of the dashboard: each feeds a tracker (or a LiveSession) in its own thread and
publishes on a ``software.darkroom.live.Bus``; the dashboard reads the bus plus the small
``Source`` interface below (scene geometry, OOTX, counters, truth, estimator, object config).

- :class:`RecordingSource`: a libsurvive recording (.rec.gz + .rec.json), replayed in real
  time and looped; truth = libsurvive's own POSE records.
- :class:`DrecSource`: a .drec (FPGA words), replayed in real time and looped.
- :class:`SimSource`: the host simulator (two stations, one object on a trajectory), OOTX
  frames decoded from the stations' bit streams at the real rate (one bit per sync).
- :class:`SessionSource`: a ``LiveSession`` (the ``make sim`` or a board's streams), fed by
  :class:`LiveSource` (UDP words + OOTX UART ``socket://`` URL) or by its owner (the demo).
"""
from __future__ import annotations

import threading
import time
from collections import Counter, deque

import numpy as np

from software.darkroom.errors import DarkRoomError
from software.darkroom.estimators import CHOICES, why_not
from software.darkroom.live import Bus
from software.darkroom.tracker import Tracker

__all__ = ["Source", "RecordingSource", "DrecSource", "SimSource", "SessionSource", "LiveSource"]


def _cal_dict(cal):
    if cal is None:
        return None
    return {k: [float(v) for v in getattr(cal, k)] for k in ("phase", "tilt", "curve", "gibphase", "gibmag")}


def _calibrated(cal):
    d = _cal_dict(cal)
    return bool(d) and any(abs(v) > 0 for vs in d.values() for v in vs)


HISTORY_S = 20.0     # seconds of angle samples a source keeps for the calibration panel's fits


class Source:
    """What the dashboard asks a source. Subclasses set ``name``, ``bus``, ``objects``,
    ``stations`` (may stay None until located) and ``tracker`` (None until tracking), and
    pass what they feed the tracker to :meth:`keep` (the calibration panel fits on it)."""

    name = "source"
    estimator = "auto"
    reference_label = None       # what reference_stations() are ("libsurvive", ...), if any

    def __init__(self, bus=None):
        self.bus = bus or Bus()
        self.objects, self.stations, self.tracker = [], None, None
        self.state = "starting"
        self.error = None            # a fatal source error, shown in the page
        self._stop = threading.Event()
        self._thread = None
        self._history = deque()
        self._hist_lock = threading.Lock()

    # -- the samples the tracker got (for the calibration fits)
    def keep(self, samples):
        """Remember tracker samples (t, obj, sensor, station, axis, angle), HISTORY_S long."""
        with self._hist_lock:
            self._history.extend(samples)
            h = self._history
            while h and h[0][0] < h[-1][0] - HISTORY_S:
                h.popleft()

    def forget(self):
        """The source's time restarts (a replay's next pass): drop the history."""
        with self._hist_lock:
            self._history.clear()

    def window(self, seconds):
        """The kept samples of the last ``seconds`` (source time, ending at the newest)."""
        with self._hist_lock:
            if not self._history:
                return []
            t1 = self._history[-1][0]
            return [s for s in self._history if s[0] >= t1 - seconds]

    def reference_stations(self):
        """Station poses the fits are scored against (labelled ``reference_label``), or None."""
        return None

    def static_part(self, oid, rows):
        """(points, Obs, (R, t) object to world) of object ``oid`` at rest, from its ``rows``
        (t, sensor, station, axis, angle): the station-pose fit's input. Default: the
        source's truth at the rows' middle; DarkRoomError when the source has none."""
        from software.darkroom.bundle import samples_to_obs
        obj = next(o for o in self.objects if o.id == oid)
        obs, times = samples_to_obs(rows)
        pose = self.truth(oid, float(np.median(times))) if len(times) else None
        if pose is None:
            raise DarkRoomError(f"object {oid!r}: no known world pose to locate the stations from")
        return obj.points, obs, pose

    # -- what the page shows
    def ootx(self):
        """station index -> {id, fw_version, mode, hw_version, calibrated, cal, good, bad}."""
        out = {}
        for s in self.stations or []:
            out[s.index] = {"id": s.ootx_id, "calibrated": _calibrated(s.cal), "cal": _cal_dict(s.cal),
                            "good": None, "bad": None, "source": "station file"}
        return out

    def counters(self):
        c = {"rejected_poses": dict(self.tracker.rejected) if self.tracker else {}}
        return c

    def truth(self, oid, t):
        """(R, position) of object ``oid`` at time ``t`` when known, else None."""
        return None

    # -- what the page changes
    def set_estimator(self, name):
        if name not in CHOICES:
            raise DarkRoomError(f"estimator {name!r}: not one of {', '.join(CHOICES)}")
        for o in self.objects:
            why = why_not(name, o.points, len(self.stations or [0, 1]))
            if why:
                raise DarkRoomError(f"estimator {name}: object {o.id!r}: {why}")
        self.estimator = name
        if self.tracker is not None:
            self.tracker.estimator = name

    def load_objects(self, objs, path):
        """Objects loaded from an uploaded config; returns a message for the page. An object
        with a known id gets the file's sensor positions (same count, same wiring); a new id
        is added where the source can light it (:meth:`add_objects`)."""
        known = {o.id: o for o in self.objects}
        for o in objs:
            if o.id in known and len(known[o.id]) != len(o):
                raise DarkRoomError(f"{path}: object {o.id!r} has {len(o)} sensors, the source's "
                                    f"has {len(known[o.id])}")
        same = [o for o in objs if o.id in known]
        new = [o for o in objs if o.id not in known]
        if new:      # checked before anything changes: a refused file changes nothing
            self.add_objects(new, path)
        for o in same:   # new sensor positions (e.g. a self-calibrated config), same wiring
            known[o.id].points[:] = o.points
            known[o.id].normals[:] = o.normals
        parts = [f"sensor positions of {', '.join(o.id for o in same)} now from this file"] if same else []
        if new:
            parts.append(f"added {', '.join(o.id for o in new)}")
        return f"{path}: " + "; ".join(parts)

    def add_objects(self, objs, path):
        """Track new objects (a source without their light refuses: nothing would reach them)."""
        raise DarkRoomError(f"{path}: no object of this source ({', '.join(o.id for o in self.objects)}) "
                            f"in the file (it has {', '.join(o.id for o in objs)}); only the simulator "
                            f"source can add objects")

    # -- life cycle
    def start(self):
        self._thread = threading.Thread(target=self._guarded, name=f"dashboard-{self.name}", daemon=True)
        self._thread.start()
        return self

    def _guarded(self):
        try:
            self.run()
        except Exception as e:   # shown in the page; the server keeps running
            self.error = f"{self.name}: {type(e).__name__}: {e}"
            self.state = "stopped"

    def run(self):
        raise NotImplementedError

    def stop(self):
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)


class _Replay(Source):
    """Replays time-ordered samples (t, obj, sensor, station, axis, angle) at wall-clock pace,
    in a loop (a new tracker each pass: the recording's time restarts)."""

    speed = 1.0

    def _new_tracker(self):
        self.tracker = Tracker(self.objects, self.stations, estimator=self.estimator, bus=self.bus)

    def run(self):
        t = np.array([s[0] for s in self.samples])
        if not len(t):
            raise DarkRoomError(f"{self.name}: no angle samples")
        self.loops = 0
        while not self._stop.is_set():
            self._new_tracker()
            self.forget()
            self.state = f"replaying (pass {self.loops + 1})"
            w0, i = time.monotonic(), 0
            while i < len(t) and not self._stop.is_set():
                now = t[0] + (time.monotonic() - w0) * self.speed
                j = int(np.searchsorted(t, now, side="right"))
                if j > i:
                    self.keep(self.samples[i:j])
                    self.tracker.feed_many(self.samples[i:j])
                    i = j
                self._stop.wait(0.01)
            self.loops += 1


class RecordingSource(_Replay):
    """A libsurvive recording (software/darkroom/agreement.py loads it)."""

    def __init__(self, rec, json=None, devices=None, bus=None):
        super().__init__(bus)
        from software.darkroom.agreement import load_libsurvive_session
        self.sess = load_libsurvive_session(rec, json)
        devs = devices or sorted(self.sess.samples)
        for d in devs:
            if d not in self.sess.samples:
                raise DarkRoomError(f"{rec}: no device {d!r} (have {sorted(self.sess.samples)})")
        self.name = f"recording {rec}"
        self.objects = [self.sess.objects[d] for d in devs]
        self.stations = self.sess.stations
        self.samples = sorted((float(r.t), d, int(r.sensor), int(r.station), int(r.axis), float(r.angle))
                              for d in devs for r in self.sess.samples[d])
        self._ref = {d: self.sess.reference(d) for d in devs}

    reference_label = "libsurvive"

    def reference_stations(self):
        return self.sess.stations

    def static_part(self, oid, rows):
        """The device at libsurvive's POSE (the ``station-poses`` subcommand's input)."""
        from software.darkroom.agreement import static_part
        return static_part(self.sess, oid, rows)

    def ootx(self):
        out = super().ootx()
        for v in out.values():
            v["source"] = "recording .json (libsurvive's decoded OOTX)"
        return out

    def counters(self):
        c = super().counters()
        c["malformed_lines"] = {k: v for k, v in self.sess.recording.stats.items() if k.startswith("bad:")}
        return c

    def truth(self, oid, t):
        from scipy.spatial.transform import Rotation
        ref = self._ref.get(oid)
        if ref is None or not len(ref):
            return None
        i = int(np.clip(np.searchsorted(ref[:, 0], t), 1, len(ref) - 1))
        i = i if abs(ref[i, 0] - t) < abs(ref[i - 1, 0] - t) else i - 1
        if abs(ref[i, 0] - t) > 0.05:   # libsurvive had no pose near this instant
            return None
        return Rotation.from_quat(ref[i, 4:8], scalar_first=True).as_matrix(), ref[i, 1:4]


class DrecSource(_Replay):
    """A .drec recording (FPGA words) with the objects/stations of its header (or given)."""

    def __init__(self, path, objects=None, stations=None, bus=None):
        super().__init__(bus)
        from software.darkroom.inputs import SensorMap, WordDecoder, read_drec
        from software.darkroom.objects import assign_channels, load_objects, object_from_dict
        from software.darkroom.recfile import stations_from_config
        hdr, t_us, words, self.line_stats = read_drec(path)
        if objects:
            self.objects = load_objects(objects)
        elif "objects" in hdr:
            self.objects = assign_channels([object_from_dict(d, path, i) for i, d in enumerate(hdr["objects"])])
        else:
            raise DarkRoomError(f"{path}: no objects in the header; pass --objects")
        if stations:
            from software.darkroom.angles import load_stations
            self.stations = load_stations(stations)
        else:
            self.stations = stations_from_config(hdr.get("stations", {}), path)
        self.decoder = WordDecoder(SensorMap.from_objects(self.objects))
        self.samples = sorted(self.decoder.decode(t_us * 1e-6, words))
        self.name = f"drec {path}"

    reference_label = "stations file"

    def reference_stations(self):
        return self.stations

    def counters(self):
        c = super().counters()
        c["rejected_lines"] = dict(self.line_stats)
        c["rejected_words"] = {k: v for k, v in self.decoder.stats.items() if k != "words_ok"}
        return c


OOTX_IDS = (0x0AA54F65, 0xF77E21F3)   # the ids of sim/scenes/default.yaml


class SimSource(Source):
    """The host simulator in real time: one object (default the bench sphere) on a trajectory
    in front of two calibrated stations. Each station's OOTX frame is decoded from its bit
    stream (one bit per sync, 120 syncs/s, ~3 s per frame); B's first frame is corrupted
    (one flipped bit), so the page shows a bad frame as the make-sim scene does."""

    def __init__(self, motion="wander", objects=None, noise_rad=65e-6, seed=0, bus=None):
        super().__init__(bus)
        from software.darkroom import scenarios
        from software.darkroom.objects import load_objects
        self.objects = load_objects(objects) if objects else [scenarios.box_object(size=(0.3, 0.2, 0.15))]
        if objects:
            from software.darkroom.objects import assign_channels
            assign_channels(self.objects)
        self.stations = scenarios.two_stations()
        for s, i in zip(self.stations, OOTX_IDS):
            s.ootx_id = i
        self.traj = scenarios.wander() if motion == "wander" else scenarios.circle(0.3)
        self._trajs = {o.id: self.traj for o in self.objects}
        self._added = threading.Event()     # objects added: the run loop rebuilds sim + tracker
        self.noise, self.seed = noise_rad, seed
        self.name = f"simulator ({motion})"
        self._ootx = {}
        self._lock = threading.Lock()

    reference_label = "simulator truth"

    def reference_stations(self):
        return self.stations

    def truth(self, oid, t):
        return self._trajs[oid](t) if oid in self._trajs else None

    ADD_OFFSET_M = 0.35      # each added object runs the trajectory this much further along y

    def add_objects(self, objs, path):
        for o in objs:            # (repeated ids: load_objects refused the file already)
            why = why_not(self.estimator, o.points, len(self.stations))
            if why:
                raise DarkRoomError(f"{path}: object {o.id!r}: {why}")
        for o in objs:
            shift = np.array([0.0, self.ADD_OFFSET_M * len(self._trajs), 0.0])
            self._trajs[o.id] = lambda t, f=self.traj, d=shift: (f(t)[0], f(t)[1] + d)
            self.objects.append(o)
        self._added.set()

    def _ootx_streams(self):
        from software.darkroom.ootx import OotxDecoder, build_payload, frame_bits
        streams = {}
        for s in self.stations:
            bits = frame_bits(build_payload(s.ootx_id, s.index, s.cal))
            streams[s.index] = {"bits": bits, "i": 0, "dec": OotxDecoder(), "frames": 0,
                                "corrupt": s.index == 1}
        return streams

    def _push_ootx(self, streams, n):
        for k, st in streams.items():
            for _ in range(n):
                bits = st["bits"]
                b = bits[st["i"]]
                if st["corrupt"] and st["i"] == 100:   # a payload bit of B's first frame
                    b ^= 1
                st["i"] += 1
                if st["i"] == len(bits):
                    st["i"], st["corrupt"] = 0, False
                info = st["dec"].push(b)
                with self._lock:
                    d = self._ootx.setdefault(k, {"good": 0, "bad": 0})
                    d["bad"] = st["dec"].stats["crc_error"]
                    if info is not None:
                        d.update(good=d["good"] + 1, id=info.id, fw_version=info.fw_version,
                                 mode=info.mode, hw_version=info.hw_version,
                                 calibrated=_calibrated(info.cal), cal=_cal_dict(info.cal))
                if info is not None:   # outside the lock: subscribers take their own
                    self.bus.publish("ootx", {"station": k, "state": "locked", "id": info.id,
                                              "fw_version": info.fw_version, "mode": info.mode})

    def ootx(self):
        with self._lock:
            out = {}
            for k in (0, 1):
                d = dict(self._ootx.get(k, {"good": 0, "bad": 0}))
                d.setdefault("id", None)
                d["source"] = "decoded from the simulated bit stream"
                out[k] = d
            return out

    def run(self):
        from software.darkroom.sim import SLOT_S, Simulator, hits_to_samples
        streams = self._ootx_streams()
        self.state = "simulating"
        w0, k = time.monotonic(), 0
        cycle = 4 * SLOT_S
        self._added.set()
        while not self._stop.is_set():
            if self._added.is_set():   # start, or an uploaded object: light and track them all
                self._added.clear()
                objs = list(self.objects)
                sim = Simulator(self.stations, objs, {o.id: self._trajs[o.id] for o in objs},
                                noise_rad=self.noise, seed=self.seed + k)
                self.tracker = Tracker(objs, self.stations, estimator=self.estimator, bus=self.bus)
            t0 = k * cycle
            lag = t0 - (time.monotonic() - w0)
            if lag > 0:
                self._stop.wait(lag)
            samples = hits_to_samples(sim.run(t0, cycle))
            self.keep(samples)
            self.tracker.feed_many(samples)
            self._push_ootx(streams, 4)    # 4 syncs per station per cycle
            k += 1


class SessionSource(Source):
    """A ``software.darkroom.session.LiveSession``: its bus, object, stations once located,
    OOTX frames as its UART parser counted them. Whoever owns the session feeds it."""

    def __init__(self, session, truth=None):
        super().__init__(session.bus)
        self.session = session
        self.objects = [session.obj]
        self._truth = truth
        self.name = "live session"
        # whoever feeds the session, its tracker's angles (from the stations' location on)
        self._unkeep = session.bus.subscribe("angles", lambda p: self.keep(
            ((p["t"], p["object"], p["sensor"], p["station"], p["axis"], p["angle"]),)))

    @property
    def stations(self):
        return self.session.stations

    @stations.setter
    def stations(self, v):   # Source.__init__ assigns None; the session owns them
        pass

    @property
    def tracker(self):
        return self.session.tracker

    @tracker.setter
    def tracker(self, v):
        pass

    @property
    def state(self):
        return self.session.state

    @state.setter
    def state(self, v):
        pass

    def set_estimator(self, name):
        super().set_estimator(name)
        self.session.estimator = name

    def truth(self, oid, t):
        return self._truth(oid, t) if self._truth else None

    def static_part(self, oid, rows):
        """At rest where the session located the stations from: its truth, else the object
        frame is the world frame (the session's convention)."""
        from software.darkroom.bundle import samples_to_obs
        obs, times = samples_to_obs(rows)
        pose = self.truth(oid, float(np.median(times))) if len(times) else None
        return self.session.obj.points, obs, pose or (np.eye(3), np.zeros(3))

    def ootx(self):
        s = self.session
        out = {}
        for k in (0, 1):
            info = s.cal.get(k)
            d = {"good": s.ootx_frames.get(k, 0), "id": None, "source": "OOTX UART stream"}
            if info is not None:
                d.update(id=info.id, fw_version=info.fw_version, mode=info.mode,
                         hw_version=info.hw_version, calibrated=_calibrated(info.cal), cal=_cal_dict(info.cal))
            out[k] = d
        bad = s.ootx.stats.get("crc_error", 0) + s.ootx.stats.get("bad_header", 0)
        out["bad_total"] = bad     # the UART parser cannot tell which station a bad frame was from
        return out

    def run(self):   # fed by its owner
        self._stop.wait()

    def start(self):
        return self

    def stop(self):
        self._unkeep()
        super().stop()


class LiveSource(SessionSource):
    """UDP words (a board's ESP8266 or make sim's virtual one) + the OOTX UART bridge at a
    pyserial URL (``socket://127.0.0.1:2346`` for make sim, ``/dev/ttyUSB0`` for a board)."""

    def __init__(self, objects, udp=("127.0.0.1", 5005), ootx_url=None, bus=None):
        from software.darkroom.inputs import SensorMap, UdpReceiver, WordDecoder
        from software.darkroom.objects import load_objects
        from software.darkroom.session import LiveSession
        objs = load_objects(objects)
        if len(objs) != 1:
            raise DarkRoomError(f"{objects}: a live session tracks one object, the file has {len(objs)}")
        super().__init__(LiveSession(objs[0], bus=bus or Bus()))
        try:
            self.rx = UdpReceiver(WordDecoder(SensorMap.from_objects(objs)), *udp)
        except OSError as e:
            raise DarkRoomError(f"UDP {udp[0]}:{udp[1]}: {e.strerror}") from None
        self.ootx_url = ootx_url
        self.name = f"live UDP {udp[0]}:{udp[1]}" + (f" + OOTX {ootx_url}" if ootx_url else "")
        self._lock = threading.Lock()

    def counters(self):
        c = super().counters()
        c["packets"] = dict(self.rx.parser.stats)
        c["words"] = {k: v for k, v in self.rx.decoder.stats.items() if k != "words_ok"}
        return c

    def _ootx_reader(self):
        import serial
        while not self._stop.is_set():
            try:
                ser = serial.serial_for_url(self.ootx_url, timeout=0.2)
                break
            except (serial.SerialException, ValueError) as e:
                self.error = f"OOTX {self.ootx_url}: {e} (retrying)"
                self._stop.wait(1.0)
        else:
            return
        self.error = None
        while not self._stop.is_set():
            try:
                data = ser.read(256)
            except serial.SerialException as e:
                self.error = f"OOTX {self.ootx_url}: {e}"
                return
            if data:
                with self._lock:
                    self.session.feed_ootx(data)

    SILENT_S = 5.0    # no datagram for this long after some arrived: the source went away

    def run(self):
        if self.ootx_url:
            threading.Thread(target=self._ootx_reader, daemon=True).start()
        last = None
        while not self._stop.is_set():
            pk = self.rx.poll_packets(0.1)
            now = time.monotonic()
            if pk:
                if last is not None and now - last > self.SILENT_S:
                    self.error = None
                last = now
            elif last is not None and now - last > self.SILENT_S and not self.error:
                self.error = f"{self.name}: no datagram for {now - last:.0f} s (source gone?)"
            for t_pub, samples in pk:
                with self._lock:
                    self.session.feed(t_pub, samples)

    def start(self):
        return Source.start(self)

    def stop(self):
        super().stop()
        self.rx.close()
