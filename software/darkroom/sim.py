"""Lighthouse simulator: stations (pose + calibration) and objects moving on trajectories
-> per-hit angle samples with their own timestamps, FPGA words, UDP datagrams.

Sweep schedule (as the real v1 system): a 33.3 ms cycle of four 8.333 ms slots
A axis 0, A axis 1, B axis 0, B axis 1. A sensor is hit at slot_start + sweep time, where
the sweep time follows from its (calibrated) angle at the object's pose *at that instant*,
so moving objects show the real interleaving skew. Visibility: the sensor must face the
station (normal . direction > cos(max_incidence)) - this also removes back-facing sensors
on the far side of the object (self-occlusion) - and its sweep time must be inside the
gateware's valid window. Noise: Gaussian angle noise (rad, 1-sigma) and random drop-outs.
Stations' pose / calibration and objects' trajectories can be changed between calls.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import words as W
from .calibration import get_model
from .inputs import pack_plain, pack_timestamped

SLOT_S = 1 / 120.0
SLOTS = ((0, 0), (0, 1), (1, 0), (1, 1))  # (station, axis) in cycle order


def static(R, t):
    """Trajectory that stays at (R, t)."""
    R, t = np.asarray(R, float), np.asarray(t, float)
    return lambda _t: (R, t)


@dataclass
class Hit:
    """One simulated sweep hit: time (s), station, axis, object id, local sensor, angle (rad)."""

    t: float
    station: int
    axis: int
    object: str
    sensor: int
    angle: float


class Simulator:
    """Scene simulator; ``model`` names the calibration model used to generate angles."""

    def __init__(self, stations, objects, trajectories, model="libsurvive", noise_rad=0.0,
                 dropout=0.0, max_incidence_deg=80.0, seed=0):
        if noise_rad < 0 or not 0 <= dropout < 1:
            raise ValueError(f"noise_rad must be >= 0 and dropout in [0, 1), got {noise_rad}, {dropout}")
        self.stations = {s.index: s for s in stations}
        self.objects = {o.id: o for o in objects}
        self.traj = dict(trajectories)
        missing = set(self.objects) - set(self.traj)
        if missing:
            raise ValueError(f"no trajectory for objects {sorted(missing)}")
        self.model = get_model(model) if isinstance(model, str) else model
        self.noise, self.dropout = noise_rad, dropout
        self.cos_max = np.cos(np.radians(max_incidence_deg))
        self.rng = np.random.default_rng(seed)

    # run-time changes
    def set_calibration(self, station, cal):
        self.stations[station].cal = cal

    def set_station_pose(self, station, R, t):
        self.stations[station].R, self.stations[station].t = np.asarray(R, float), np.asarray(t, float)

    def set_trajectory(self, obj, traj):
        self.traj[obj] = traj

    def sweep(self, t_slot, station, axis):
        """Hits of one sweep starting (sync) at t_slot s."""
        st = self.stations.get(station)
        if st is None:
            return []
        out = []
        for oid, o in self.objects.items():
            R, t = self.traj[oid](t_slot)
            pw = o.points @ R.T + t
            ang = self.model.project(st.to_station(pw), st.cal)[:, axis]
            th = t_slot + (ang + np.pi / 2) / np.pi * SLOT_S
            for _ in range(2):  # re-evaluate at the hit instant (moving objects)
                Rs_ts = [self.traj[oid](x) for x in th]
                pw = np.array([Ri @ p + ti for (Ri, ti), p in zip(Rs_ts, o.points)])
                ang = self.model.project(st.to_station(pw), st.cal)[:, axis]
                th = t_slot + (ang + np.pi / 2) / np.pi * SLOT_S
            nw = np.array([Ri @ n for (Ri, _), n in zip(Rs_ts, o.normals)])
            to_st = st.t - pw
            to_st /= np.linalg.norm(to_st, axis=1, keepdims=True)
            vis = np.sum(nw * to_st, axis=1) > self.cos_max
            vis &= W.in_window(W.angle_to_ticks(ang))
            vis &= st.to_station(pw)[:, 2] < 0  # in front of the station
            if self.dropout:
                vis &= self.rng.random(len(vis)) >= self.dropout
            noisy = ang + self.rng.normal(0.0, self.noise, len(ang)) if self.noise else ang
            for i in np.flatnonzero(vis):
                out.append(Hit(float(th[i]), station, axis, oid, int(i), float(noisy[i])))
        out.sort(key=lambda h: h.t)
        return out

    def run(self, t0, duration):
        """Hits of all sweeps with sync times in [t0, t0 + duration), time ordered."""
        hits = []
        n = int(round(duration / SLOT_S))
        for k in range(n):
            st, ax = SLOTS[k % 4]
            hits += self.sweep(t0 + k * SLOT_S, st, ax)
        return hits


def hits_to_samples(hits):
    """Hits -> tracker samples (t, obj, sensor, station, axis, angle)."""
    return [(h.t, h.object, h.sensor, h.station, h.axis, h.angle) for h in hits]


def hits_to_words(hits, objects):
    """Hits -> (timestamps_us int64, uint32 words) exactly as the FPGA encodes them."""
    ch = {o.id: o.channels for o in objects}
    t_us = np.array([int(round(h.t * 1e6)) for h in hits], dtype=np.int64)
    w = W.encode([W.angle_to_ticks(h.angle) for h in hits], [ch[h.object][h.sensor] for h in hits],
                 [h.axis for h in hits], [h.station for h in hits])
    return t_us, w


def words_to_packets(t_us, words, timestamped=True, per_packet=64):
    """Words -> UDP payloads: DRT1 (timestamped) or plain 8-word ESP8266 datagrams
    (the last plain packet is padded with zero words, which decode as invalid)."""
    out = []
    if timestamped:
        for seq, i in enumerate(range(0, len(words), per_packet)):
            out.append(pack_timestamped(seq, t_us[i:i + per_packet], words[i:i + per_packet]))
    else:
        for i in range(0, len(words), 8):
            w = np.zeros(8, np.uint32)
            chunk = words[i:i + 8]
            w[:len(chunk)] = chunk
            out.append(pack_plain(w))
    return out
