"""Scene files of the whole-system simulation (`python -m soc demo --scene FILE`): the room
(two lighthouse v1 stations with their OOTX data), one tracked object and its trajectory.

The scene is the simulation's truth: it makes the virtual light (sim/lighthouse/vlh.py) and
the OOTX frames the stations send, and it scores the live tracker's poses. The host tracker
never reads it: it gets the object's geometry from its own object config (written from the
scene's ``object`` section, as a user writes one for a real object) and the calibration only
from the OOTX frames the gateware decodes. Format (YAML, units m, s, degrees) in
docs/simulation.md; the default scene is sim/scenes/default.yaml.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from scipy.spatial.transform import Rotation, Slerp

from software.darkroom.errors import ConfigError
from software.darkroom.objects import TrackedObject, object_from_dict
from sim.lighthouse.ootx import _NAMES as OOTX_FIELDS, encode_payload, frame_bits
from sim.lighthouse.vlh import Scene, Station, look_at

__all__ = ["SimScene", "load_scene", "hemisphere_object", "DEFAULT_SCENE"]

DEFAULT_SCENE = Path(__file__).resolve().parent / "scenes" / "default.yaml"
BITS_PER_S = 120           # one OOTX bit per sync, a sync every half rotor turn
_TOP = {"duration_s", "stations", "object", "trajectory", "seed"}
_STATION = {"position", "look_at", "ootx", "ootx_start_s", "corrupt_frames", "corrupt_kind"}
_KEY = {"t", "position", "rotation_deg"}
_INT_FIELDS = {"fw_version", "id", "unlock_count", "hw_version", "accel_x", "accel_y",
               "accel_z", "mode", "faults"}


@dataclass
class SimScene:
    """A loaded scene: ``vlh`` (the virtual lighthouse pair's Scene), ``obj`` (the object the
    host tracker is given), ``duration_s``, ``path``; ``pose(t)`` -> (R, p) object to world;
    ``ootx_ids`` {0: id of A, 1: id of B}; ``corrupt`` {station: corrupted frames first};
    ``ootx_done_s`` {station: simulated time at which its first good frame has been sent}."""
    path: str
    duration_s: float
    vlh: Scene
    obj: TrackedObject
    ootx_ids: dict
    corrupt: dict
    ootx_done_s: dict
    rest_until_s: float

    def pose(self, t):
        return self.vlh.pose(t)


def _num(path, field, v, lo=-math.inf, hi=math.inf):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not lo <= v <= hi \
            or not math.isfinite(v):
        raise ConfigError(path, field, f"must be a number in [{lo}, {hi}], got {v!r}")
    return float(v)


def _vec(path, field, v):
    if not isinstance(v, list) or len(v) != 3:
        raise ConfigError(path, field, f"must be [x, y, z], got {v!r}")
    return np.array([_num(path, f"{field}[{i}]", x) for i, x in enumerate(v)])


def _unknown(path, pre, d, allowed):
    if not isinstance(d, dict):
        raise ConfigError(path, pre, "must be a mapping")
    bad = sorted(set(d) - allowed)
    if bad:   # a misspelled key must not be ignored silently
        raise ConfigError(path, f"{pre}.{bad[0]}" if pre else bad[0],
                          f"unknown key; allowed: {sorted(allowed)}")


def _ootx(path, pre, d, mode):
    _unknown(path, pre, d, set(OOTX_FIELDS))
    if "id" not in d:
        raise ConfigError(path, f"{pre}.id", "missing (the station's 32-bit id)")
    out = {}
    for k, v in d.items():
        if k in _INT_FIELDS:
            lo, hi = ((-128, 127) if k.startswith("accel") else
                      (0, 0xFFFFFFFF) if k == "id" else (0, 0xFFFF) if k == "fw_version" else (0, 255))
            if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
                raise ConfigError(path, f"{pre}.{k}", f"must be an integer {lo}..{hi}, got {v!r}")
            out[k] = v
        else:   # float16 on the wire: |x| < 65504
            out[k] = _num(path, f"{pre}.{k}", v, -65504, 65504)
    out.setdefault("fw_version", 0x6D06)
    if out.setdefault("mode", mode) != mode:
        raise ConfigError(path, f"{pre}.mode", f"station {'AB'[mode]} must send mode {mode}")
    return out


def _corrupted(payload, kind):
    """A bad frame of ``payload``: ``crc`` = the whole frame with one CRC bit flipped (a data
    bit: the last bit is stuffing; found at the frame's end, ~3 s); ``stuffing`` = the frame
    cut after its first stuffing bit, sent as 0 (framing lost, found after 35 bits, 0.3 s)."""
    bits = frame_bits(payload)
    if kind == "crc":
        bits[-2] ^= 1
        return bits
    first_stuffing = 18 + 16
    assert bits[first_stuffing] == 1
    return bits[:first_stuffing] + [0]


def _trajectory(path, keys):
    if not isinstance(keys, list) or len(keys) < 1:
        raise ConfigError(path, "trajectory", "must be a non-empty list of keyframes")
    ts, ps, rs = [], [], []
    for i, k in enumerate(keys):
        pre = f"trajectory[{i}]"
        _unknown(path, pre, k, _KEY)
        for f in ("t", "position"):
            if f not in k:
                raise ConfigError(path, f"{pre}.{f}", "missing")
        t = _num(path, f"{pre}.t", k["t"], 0)
        if ts and t <= ts[-1]:
            raise ConfigError(path, f"{pre}.t", f"must be after the previous keyframe ({ts[-1]} s)")
        ts.append(t)
        ps.append(_vec(path, f"{pre}.position", k["position"]))
        rs.append(_vec(path, f"{pre}.rotation_deg", k.get("rotation_deg", [0, 0, 0])))
    ts, ps = np.array(ts), np.array(ps)
    rots = Rotation.from_euler("xyz", np.array(rs), degrees=True)
    slerp = Slerp(ts, rots) if len(ts) > 1 else None

    def pose(t):
        """Eased (smoothstep) interpolation between keyframes: zero velocity at each keyframe,
        so a rest segment stays exactly at rest (a spline would overshoot into it)."""
        if t <= ts[0] or slerp is None:
            return rots[0].as_matrix(), ps[0].copy()
        if t >= ts[-1]:
            return rots[-1].as_matrix(), ps[-1].copy()
        j = int(np.searchsorted(ts, t, side="right")) - 1
        u = (t - ts[j]) / (ts[j + 1] - ts[j])
        u = u * u * (3 - 2 * u)
        te = ts[j] + u * (ts[j + 1] - ts[j])
        return slerp([te]).as_matrix()[0], ps[j] + u * (ps[j + 1] - ps[j])

    # the object rests until the first keyframe that moves it
    moving = [i for i in range(1, len(ts)) if np.any(ps[i] != ps[i - 1])
              or (rots[i] * rots[i - 1].inv()).magnitude() > 0]
    rest_until = ts[moving[0] - 1] if moving else math.inf
    return pose, rest_until


def hemisphere_object(n, radius=0.1, oid="demo"):
    """``n`` sensors spread evenly (golden spiral) over a hemisphere of ``radius`` m facing +Z,
    normals outwards, channels 0..n-1: a generic tracked object for ``--sensors N``."""
    k = np.arange(n) + 0.5
    z = 1 - k / n * 0.85                      # down to ~30 degrees above the equator
    r = np.sqrt(1 - z * z)
    phi = k * math.pi * (3 - math.sqrt(5))
    d = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    return TrackedObject(oid, radius * d, d, np.arange(n))


def load_scene(path=DEFAULT_SCENE, sensors=None):
    """Scene file -> SimScene; ``sensors`` replaces the scene's object by hemisphere_object.
    ConfigError (file, field, problem) on anything wrong."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as e:
        raise ConfigError(path, None, f"cannot read: {e.strerror}") from None
    except yaml.YAMLError as e:
        raise ConfigError(path, None, f"syntax error: {e}") from None
    _unknown(path, "", data, _TOP)
    for f in ("stations", "trajectory", "duration_s"):
        if f not in data:
            raise ConfigError(path, f, "missing")
    duration = _num(path, "duration_s", data["duration_s"], 0.01, 3600)
    st = data["stations"]
    _unknown(path, "stations", st, {"A", "B"})
    if not st:
        raise ConfigError(path, "stations", "needs station A and/or B")
    stations, ids, corrupt, done = [], {}, {}, {}
    for name, d in st.items():
        mode, pre = "AB".index(name), f"stations.{name}"
        _unknown(path, pre, d, _STATION)
        for f in ("position", "ootx"):
            if f not in d:
                raise ConfigError(path, f"{pre}.{f}", "missing")
        pos = _vec(path, f"{pre}.position", d["position"])
        target = _vec(path, f"{pre}.look_at", d.get("look_at", [0, 0, 0]))
        if np.linalg.norm(target - pos) < 1e-6:
            raise ConfigError(path, f"{pre}.look_at", "is the station's own position")
        ootx = _ootx(path, f"{pre}.ootx", d["ootx"], mode)
        start = _num(path, f"{pre}.ootx_start_s", d.get("ootx_start_s", 0.1), 0, 60)
        nbad = d.get("corrupt_frames", 0)
        if isinstance(nbad, bool) or not isinstance(nbad, int) or not 0 <= nbad <= 10:
            raise ConfigError(path, f"{pre}.corrupt_frames", f"must be an integer 0..10, got {nbad!r}")
        kind = d.get("corrupt_kind", "crc")
        if kind not in ("crc", "stuffing"):
            raise ConfigError(path, f"{pre}.corrupt_kind", f"must be crc or stuffing, got {kind!r}")
        payload = encode_payload(**ootx)
        # Before its first frame a station's bits are the end of an earlier frame: ones.
        prefix = [1] * int(round(start * BITS_PER_S))
        for _ in range(nbad):
            prefix += _corrupted(payload, kind)
        stations.append(Station(mode, pos, look_at(pos, target), ootx, prefix_bits=prefix))
        ids[mode], corrupt[mode] = ootx["id"], nbad
        done[mode] = (len(prefix) + len(frame_bits(payload))) / BITS_PER_S
    if sensors is not None:
        obj = hemisphere_object(sensors)
    elif "object" in data:
        obj = object_from_dict(data["object"], path)
        if obj.channels is None:
            obj.channels = np.arange(len(obj))
    else:
        raise ConfigError(path, "object", "missing (or give --sensors N)")
    if np.any(obj.channels >= 64):
        raise ConfigError(path, "object.channels", "the sim has at most 64 sensor inputs (0..63)")
    pose, rest = _trajectory(path, data["trajectory"])
    seed = data.get("seed", 1)
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ConfigError(path, "seed", f"must be an integer, got {seed!r}")
    # the light model indexes sensors by input pin: order the object's sensors by channel
    n_in = int(obj.channels.max()) + 1
    pts, nrm = np.zeros((n_in, 3)), np.tile([0.0, 0.0, -1.0], (n_in, 1))
    pts[obj.channels], nrm[obj.channels] = obj.points, obj.normals
    unused = sorted(set(range(n_in)) - set(obj.channels.tolist()))
    vlh = Scene(stations, pts, nrm, pose, seed=seed,
                occlusions=[(i, None, 0, math.inf) for i in unused])
    return SimScene(str(path), duration, vlh, obj, ids, corrupt, done, rest)
