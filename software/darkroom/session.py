"""A live tracking session on a board's (or the simulation's) two streams, with nothing known
beforehand but the tracked object's geometry:

1. OOTX: the UART bridge's frames give each station's id and factory calibration
   (:class:`software.darkroom.ootx.UartFrameParser`); until both stations' frames are in,
   the session says so (``state``) and publishes no pose.
2. Station poses: the object rests at the world origin (its frame *is* the world frame, the
   libsurvive convention), and the stations are located from the last ``locate_s`` seconds of
   its angles (:func:`software.darkroom.stationpose.from_static_object`) with the decoded
   calibration. If the object moved in that window (any angle spread > ``still_rad``), the
   session waits for a still window instead of locating from a moving object.
3. Tracking: every sample after that goes to :class:`software.darkroom.tracker.Tracker`.

Each published pose carries ``t_pub`` (the send time of the datagram after which it was
solved): ``t_pub - t`` is the light-to-pose latency in the source's time base.
"""
from __future__ import annotations

from collections import Counter, deque

import numpy as np

from .estimators import Obs
from .lighthouse import Station
from .live import Bus
from .ootx import UartFrameParser
from .stationpose import from_static_object
from .tracker import Tracker

__all__ = ["LiveSession", "angle_spread", "STILL_RAD"]

STILL_RAD = 2e-4    # an object whose angles spread more than this (rad) in a window moved


def angle_spread(sensor, station, axis, angle, trim=0.0):
    """The largest spread (rad) of the angles of any (sensor, station, axis) among the samples:
    an object at rest spreads by its noise only. ``trim`` 0: peak to peak; e.g. 0.05: the
    5th to 95th percentile (a real recording's reflections spike a few angles by ~1 mrad)."""
    sensor, station, axis = (np.asarray(v, int) for v in (sensor, station, axis))
    angle = np.asarray(angle, float)
    key = (sensor * 2 + station) * 2 + axis

    def spread(a):
        return float(np.ptp(a)) if trim <= 0 else float(np.subtract(*np.quantile(a, [1 - trim, trim])))
    return max((spread(angle[key == k]) for k in np.unique(key)), default=0.0)


class LiveSession:
    def __init__(self, obj, model="libsurvive", estimator="auto", locate_s=0.5,
                 still_rad=STILL_RAD, bus=None):
        self.obj, self.model, self.estimator = obj, model, estimator
        self.locate_s, self.still_rad = locate_s, still_rad
        self.bus = bus or Bus()
        self.ootx = UartFrameParser()
        self.cal = {}                 # station -> OotxInfo (the first good frame)
        self.ootx_frames = Counter()  # station -> good frames seen
        self.stations = None
        self.tracker = None
        self.located_at = None
        self.locate_rms = {}
        self.events = []              # (t, text) of state changes
        self._window = deque()
        self._t = 0.0
        self.state = "waiting for OOTX of A and B"

    def _event(self, text):
        self.state = text
        self.events.append((self._t, text))

    def feed_ootx(self, data):
        """Bytes from the OOTX UART bridge."""
        for station, info in self.ootx.feed(data):
            self.ootx_frames[station] += 1
            if station not in self.cal:
                self.cal[station] = info
                self.bus.publish("ootx", {"station": station, "state": "locked", "id": info.id,
                                          "fw_version": info.fw_version, "mode": info.mode})
                missing = [s for s in (0, 1) if s not in self.cal]
                self._event(f"OOTX {'AB'[station]} id 0x{info.id:08X} in; " +
                            (f"waiting for {'AB'[missing[0]]}" if missing else "locating stations"))

    def feed(self, t_pub, samples):
        """One datagram's samples (t, obj, sensor, station, axis, angle); returns new poses."""
        self._t = t_pub
        if self.tracker is not None:
            poses = self.tracker.feed_many(samples)
            for p in poses:
                p.t_pub = t_pub
            return poses
        self._window.extend(samples)
        while self._window and self._window[0][0] < t_pub - self.locate_s:
            self._window.popleft()
        if len(self.cal) == 2 and self._window and \
                t_pub - self._window[0][0] >= 0.9 * self.locate_s:
            self._locate(t_pub)
        return []

    def _locate(self, t):
        a = np.array([(s[2], s[3], s[4], s[5]) for s in self._window])
        sensor, station, axis, angle = a[:, 0].astype(int), a[:, 1].astype(int), a[:, 2].astype(int), a[:, 3]
        spread = angle_spread(sensor, station, axis, angle)
        if spread > self.still_rad:
            if "moving" not in self.state:
                self._event(f"object moving ({spread * 1e3:.2f} mrad): waiting for it to rest "
                            f"at the origin to locate the stations")
            return
        known = [Station(s, np.eye(3), np.zeros(3), self.cal[s].cal, ootx_id=self.cal[s].id)
                 for s in (0, 1)]
        reasons = {}
        st, rms = from_static_object(self.obj.points, Obs(station, axis, sensor, angle), known,
                                     _model(self.model), reasons=reasons)
        if len(st) < 2:
            self._event(f"stations not located ({reasons}): retrying")
            self._window.clear()
            return
        self.stations, self.locate_rms, self.located_at = st, rms, t
        self.tracker = Tracker([self.obj], st, model=self.model, estimator=self.estimator,
                               bus=self.bus)
        self._event("tracking (stations located, rms " +
                    ", ".join(f"{'AB'[k]} {v * 1e6:.0f} urad" for k, v in sorted(rms.items())) + ")")


def _model(name):
    from .calibration import get_model
    return get_model(name) if isinstance(name, str) else name
