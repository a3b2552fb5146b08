"""The dashboard server: aiohttp in a thread of its own, one websocket per page.

The page never polls: the server pushes ``pose`` messages as the tracker publishes them,
``angles`` batches and a ``status`` snapshot (OOTX, rates, counters, objects, 3D scene,
motors) every ``status_s``; the page's buttons are POSTs whose answers are pushed too.
"""
from __future__ import annotations

import asyncio
import ipaddress
import json
import math
import os
import tempfile
import threading
import time
from collections import defaultdict, deque
from pathlib import Path

import numpy as np
from aiohttp import WSMsgType, web

from software.darkroom.errors import DarkRoomError
from software.darkroom.estimators import CHOICES
from software.darkroom.live import TOPICS

__all__ = ["Dashboard", "is_loopback"]

STATIC = Path(__file__).parent / "static"
VENDOR_FILES = ("vendor/uPlot.iife.min.js", "vendor/uPlot.min.css")
SWEEPS_PER_S = 120.0 / 4      # each (station, axis) sweeps 30 times a second
LIT_S = 0.1                   # a sensor hit within this long is drawn lit


def is_loopback(host):
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _err_deg(Ra, Rb):
    c = (np.trace(np.asarray(Ra).T @ np.asarray(Rb)) - 1) / 2
    return float(np.degrees(np.arccos(np.clip(c, -1, 1))))


def _quat_R(q):
    from scipy.spatial.transform import Rotation
    return Rotation.from_quat(q, scalar_first=True).as_matrix()


class Dashboard:
    """Serve the dashboard for ``bus`` (a ``software.darkroom.live.Bus``).

    ``source``: a :class:`software.dashboard.sources.Source` for what the bus does not carry
    (stations, objects, OOTX fields, counters, truth, estimator/config changes); without one
    the page shows what the bus carries. ``motors``: a
    :class:`software.dashboard.motors.MotorConsole` or None. ``record_dir``: where the
    recording button writes JSONL files. ``start()`` returns once the port is bound.
    """

    def __init__(self, bus, source=None, motors=None, host="127.0.0.1", port=8050,
                 allow_remote=False, record_dir="build/dashboard", status_s=0.25):
        if not is_loopback(host) and not allow_remote:
            raise DarkRoomError(f"--host {host}: not a loopback address; the dashboard has no "
                                f"authentication, pass --allow-remote to serve it there anyway")
        if not (0 <= int(port) <= 65535):
            raise DarkRoomError(f"--port {port}: not in 0..65535")
        missing = [f for f in VENDOR_FILES if not (STATIC / f).exists()]
        if missing:
            raise DarkRoomError(f"{STATIC}: {', '.join(missing)} missing; run scripts/setup.sh "
                                f"(it fetches the pinned uPlot from the npm registry)")
        self.bus, self.source, self.motors = bus, source, motors
        self.host, self.port, self.status_s = host, int(port), status_s
        self.record_dir = Path(record_dir)
        self._lock = threading.Lock()
        self._angles = []                               # batch since the last push
        self._lit = {}                                  # (obj, sensor, station) -> wall time
        self._last_pose = {}                            # obj -> payload (+ error)
        self._trail = defaultdict(lambda: deque(maxlen=60))
        self._rates = {}                                # obj -> rates_hz
        self._stats = {}
        self._ootx_bus = {}
        self._pose_times = deque(maxlen=200)
        self._record = None
        self._rec_lock = threading.Lock()
        self._step = None
        self._calib_result = None
        self.errors = deque(maxlen=20)
        self._clients = set()
        self._loop = None
        self._unsub = [bus.subscribe(t, self._on(t)) for t in TOPICS]
        self._ready = threading.Event()
        self._thread = None
        self.url = None

    # ---- bus side (publisher threads)
    def _on(self, topic):
        def cb(payload):
            now = time.time()
            if self._record is not None:
                line = _dumps({"wall": now, "topic": topic, "payload": payload}) + "\n"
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
            msg["error_deg"] = _err_deg(_quat_R(p["quaternion"]), R)
        with self._lock:
            self._last_pose[p["object"]] = msg
            self._trail[p["object"]].append(p["position"])
            self._pose_times.append(now)
            msg["rate_hz"] = self._pose_rate(now)
        self._push(msg)

    def _pose_rate(self, now):
        ts = [t for t in self._pose_times if t > now - 2.0]
        return len(ts) / 2.0

    def _push(self, msg):
        loop = self._loop
        if loop is not None and self._clients:
            text = _dumps(msg)
            loop.call_soon_threadsafe(self._send_all, text)

    def _send_all(self, text):
        for ws in list(self._clients):
            if not ws.closed:
                asyncio.ensure_future(ws.send_str(text))

    def error(self, text):
        """Show ``text`` in the page's error bar (and keep it for a page that connects later)."""
        self.errors.append((time.time(), text))
        self._push({"type": "error", "text": text})

    # ---- snapshots (event loop)
    def _angles_msg(self):
        with self._lock:
            batch, self._angles = self._angles, []
        if not batch:
            return None
        series = defaultdict(lambda: defaultdict(list))
        for t, obj, s, k, a, ang in batch[-4000:]:
            series[f"{obj}:{'AB'[k]}{a}"][s].append([t, ang])
        return {"type": "angles", "series": series}

    def _scene(self, now):
        src = self.source
        st = []
        for s in (src.stations or []) if src else []:
            st.append({"name": "AB"[s.index], "t": s.t.tolist(), "R": s.R.tolist()})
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
                         "trail": list(self._trail[o.id]), "position": t.tolist()})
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
                   "estimators": list(CHOICES),
                   "objects": [{"id": o.id, "sensors": len(o),
                                "pose": self._last_pose.get(o.id)} for o in (src.objects if src else [])],
                   "scene": self._scene(now), "pose_rate_hz": self._pose_rate(now),
                   "recording": self._record.name if self._record else None,
                   "bus_errors": self.bus.errors}
        if self.motors is not None:
            m = self.motors
            hist = list(m.history)[-300:]
            msg["motors"] = {"rows": m.rows, "error": m.error, "busy": m.busy,
                             "history": [[t, {str(k): v for k, v in d.items()}] for t, d in hist]}
        return msg

    async def _ticker(self):
        while True:
            await asyncio.sleep(self.status_s)
            if not self._clients:
                continue
            for msg in (self._angles_msg(), self.status()):
                if msg is not None:
                    text = _dumps(msg)
                    for ws in list(self._clients):
                        if not ws.closed:
                            await ws.send_str(text)

    # ---- HTTP
    async def _index(self, request):
        return web.FileResponse(STATIC / "index.html")

    async def _ws(self, request):
        ws = web.WebSocketResponse(heartbeat=20)
        await ws.prepare(request)
        self._clients.add(ws)
        await ws.send_str(_dumps(self.status()))
        for _, text in list(self.errors):
            await ws.send_str(json.dumps({"type": "error", "text": text}))
        for last in (self._step, self._calib_result):
            if last is not None:
                await ws.send_str(_dumps(last))
        try:
            async for msg in ws:
                if msg.type == WSMsgType.ERROR:
                    break
        finally:
            self._clients.discard(ws)
        return ws

    def _fail(self, text, status=400):
        self.error(text)
        return web.json_response({"ok": False, "error": text}, status=status)

    async def _objects(self, request):
        """Upload an object config (multipart field ``file``); errors go to the page."""
        if self.source is None:
            return self._fail("object config: this dashboard has no source to apply it to")
        try:
            reader = await request.multipart()
            field = await reader.next()
            while field is not None and field.name != "file":
                field = await reader.next()
            if field is None:
                return self._fail("object config: no file in the upload")
            name = os.path.basename(field.filename or "config.json")
            data = await field.read(decode=False)
        except (ValueError, AssertionError) as e:
            return self._fail(f"object config: bad upload ({e})")
        suffix = Path(name).suffix.lower()
        if suffix not in (".json", ".yaml", ".yml"):
            return self._fail(f"{name}: object configs are .json, .yaml or .yml")
        from software.darkroom.objects import load_objects
        with tempfile.TemporaryDirectory() as d:
            path = Path(d) / name
            path.write_bytes(bytes(data))
            try:
                objs = load_objects(path)
                text = self.source.load_objects(objs, name)
            except (DarkRoomError, ValueError) as e:
                return self._fail(str(e).replace(str(path), name))
        self._push({"type": "info", "text": text})
        return web.json_response({"ok": True, "message": text})

    async def _json(self, request):
        try:
            body = await request.json()
            if not isinstance(body, dict):
                raise ValueError
            return body
        except (ValueError, json.JSONDecodeError):
            return None

    async def _estimator(self, request):
        body = await self._json(request)
        if body is None or self.source is None:
            return self._fail("estimator: expected {\"name\": ...} and a source")
        try:
            self.source.set_estimator(body.get("name"))
        except DarkRoomError as e:
            return self._fail(str(e))
        self._push({"type": "info", "text": f"estimator {body['name']}"})
        return web.json_response({"ok": True})

    async def _record_toggle(self, request):
        body = await self._json(request) or {}
        if self._record is not None:
            with self._rec_lock:
                f, self._record = self._record, None
                f.close()
            self._push({"type": "info", "text": f"recording stopped: {f.name}"})
            return web.json_response({"ok": True, "recording": None, "file": f.name})
        if body.get("on") is False:
            return web.json_response({"ok": True, "recording": None})
        try:
            self.record_dir.mkdir(parents=True, exist_ok=True)
            path = self.record_dir / time.strftime("dashboard-%Y%m%d-%H%M%S.jsonl")
            self._record = open(path, "w", buffering=1)
        except OSError as e:
            return self._fail(f"recording: {self.record_dir}: {e.strerror}")
        self._push({"type": "info", "text": f"recording to {path}"})
        return web.json_response({"ok": True, "recording": str(path)})

    async def _step_req(self, request):
        if self.motors is None:
            return self._fail("step: no motor source (start with --console socket://127.0.0.1:PORT)")
        if self.motors.busy:
            return self._fail(f"step: busy ({self.motors.busy})")
        body = await self._json(request) or {}
        try:
            motor, target = int(body.get("motor", 0)), int(body.get("target", 9000))
            dur, every = int(body.get("duration_ms", 100)), int(body.get("every_ms", 10))
        except (TypeError, ValueError):
            return self._fail(f"step: motor, target, duration_ms, every_ms must be integers, got {body}")
        loop = asyncio.get_running_loop()
        self._push({"type": "info", "text": f"step motor {motor} to {target} ({dur} ms) running"})

        async def run():
            try:
                samples = await loop.run_in_executor(None, self.motors.step, motor, target, dur, every)
            except Exception as e:   # console errors, firmware refusals: shown, server lives on
                self.error(f"step: {e}")
                return
            self._step = {"type": "step", "motor": motor, "target": target, "samples": samples}
            self._push(self._step)
            self._push({"type": "info", "text": f"step motor {motor} to {target}: {len(samples)} samples, "
                                                f"last position {samples[-1][1]}"})
        asyncio.ensure_future(run())
        return web.json_response({"ok": True, "started": True})

    async def _calib(self, request):
        if self.source is None:
            return self._fail("calibration fit: no source")
        from .calib import board_fit
        loop = asyncio.get_running_loop()
        self._push({"type": "info", "text": "calibration fit (simulated board) running"})

        async def run():
            try:
                res = await loop.run_in_executor(None, board_fit, self.source.stations)
            except Exception as e:   # no calibrated station yet, a fit failure: shown
                self.error(f"calibration fit: {e}" if not isinstance(e, DarkRoomError) else str(e))
                return
            self._calib_result = {"type": "calib", "stations": res}
            self._push(self._calib_result)
        asyncio.ensure_future(run())
        return web.json_response({"ok": True, "started": True})

    @web.middleware
    async def _same_origin(self, request, handler):
        """Refuse websockets and POSTs from other origins: any web page the operator has open
        could otherwise reach 127.0.0.1 and, say, step a motor (browsers send Origin)."""
        origin = request.headers.get("Origin")
        if origin is not None and request.method != "GET" or (origin and request.path == "/ws"):
            if origin != f"http://{request.host}":
                return web.json_response({"ok": False, "error": f"origin {origin} refused"}, status=403)
        return await handler(request)

    def app(self):
        app = web.Application(client_max_size=4 * 1024 * 1024, middlewares=[self._same_origin])
        app.router.add_get("/", self._index)
        app.router.add_get("/ws", self._ws)
        app.router.add_post("/api/objects", self._objects)
        app.router.add_post("/api/estimator", self._estimator)
        app.router.add_post("/api/record", self._record_toggle)
        app.router.add_post("/api/step", self._step_req)
        app.router.add_post("/api/calibration", self._calib)
        app.router.add_static("/static/", STATIC)
        return app

    # ---- life cycle
    def start(self):
        """Serve in a background thread; returns self once listening (``url`` is set)."""
        self._thread = threading.Thread(target=self._serve, name="dashboard-http", daemon=True)
        self._thread.start()
        self._ready.wait(15)
        if self._start_error:
            raise DarkRoomError(self._start_error)
        if self.motors is not None:
            self.motors.start()
        return self

    _start_error = None

    def _serve(self):
        loop = asyncio.new_event_loop()
        asyncio.set_event_loop(loop)
        runner = web.AppRunner(self.app(), access_log=None)
        try:
            loop.run_until_complete(runner.setup())
            site = web.TCPSite(runner, self.host, self.port)
            loop.run_until_complete(site.start())
        except OSError as e:
            self._start_error = f"cannot serve on {self.host}:{self.port}: {e.strerror or e}"
            self._ready.set()
            return
        self.port = runner.addresses[0][1]
        self.url = f"http://{self.host}:{self.port}/"
        self._loop = loop
        self._stopped = asyncio.Event()
        ticker = loop.create_task(self._ticker())
        self._ready.set()
        loop.run_until_complete(self._stopped.wait())
        ticker.cancel()
        for ws in list(self._clients):
            loop.run_until_complete(ws.close())
        loop.run_until_complete(runner.cleanup())
        loop.close()

    def stop(self):
        for u in self._unsub:
            u()
        if self.motors is not None:
            self.motors.stop()
        with self._rec_lock:
            if self._record is not None:
                self._record.close()
                self._record = None
        if self._loop is not None:
            self._loop.call_soon_threadsafe(self._stopped.set)
            self._thread.join(timeout=10)


def _clean(o):
    """NaN/inf -> None: JavaScript's JSON.parse refuses them (e.g. an infinite sigma)."""
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, dict):
        return {k: _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    return o


def _dumps(msg):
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
