"""The dashboard server: aiohttp in a thread of its own, one websocket per page.

The page never polls: the server pushes ``pose`` messages as the tracker publishes them,
``angles`` batches and a ``status`` snapshot (OOTX, rates, counters, objects, 3D scene,
motors) every ``status_s``; the page's buttons are POSTs whose answers are pushed too.
"""
from __future__ import annotations

import asyncio
import ipaddress
import json
import os
import tempfile
import threading
import time
from collections import deque
from pathlib import Path

from aiohttp import WSMsgType, web

from software.darkroom.errors import DarkRoomError

from .state import LiveState, dumps

__all__ = ["Dashboard", "is_loopback"]

STATIC = Path(__file__).parent / "static"
VENDOR_FILES = ("vendor/uPlot.iife.min.js", "vendor/uPlot.min.css", "vendor/three/three.module.js",
                "vendor/three/three.core.js", "vendor/three/OrbitControls.js")


def is_loopback(host):
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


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
                                f"(it fetches the pinned uPlot and three.js from the npm registry)")
        self.bus, self.source, self.motors = bus, source, motors
        self.host, self.port, self.status_s = host, int(port), status_s
        self.record_dir = Path(record_dir)
        self.state = LiveState(bus, source, motors, push=self._push)
        self._step = None            # the last step capture / calibration fit, for late pages
        self._calib_result = None
        self.errors = deque(maxlen=20)
        self._clients = set()
        self._loop = None
        self._ready = threading.Event()
        self._thread = None
        self.url = None

    def _push(self, msg):
        loop = self._loop
        if loop is not None and self._clients:
            text = dumps(msg)
            loop.call_soon_threadsafe(self._send_all, text)

    def _send_all(self, text):
        for ws in list(self._clients):
            if not ws.closed:
                asyncio.ensure_future(_send(ws, text))

    def error(self, text):
        """Show ``text`` in the page's error bar (and keep it for a page that connects later)."""
        self.errors.append((time.time(), text))
        self._push({"type": "error", "text": text})

    def status(self):
        """The status snapshot the page gets (also handy for tests and the demo)."""
        return self.state.status()

    async def _ticker(self):
        while True:
            await asyncio.sleep(self.status_s)
            if not self._clients:
                continue
            for msg in (self.state.angles_msg(), self.status()):
                if msg is not None:
                    text = dumps(msg)
                    for ws in list(self._clients):
                        if not ws.closed:
                            await _send(ws, text)

    # ---- HTTP
    async def _index(self, request):
        return web.FileResponse(STATIC / "index.html")

    async def _ws(self, request):
        ws = web.WebSocketResponse(heartbeat=20)
        await ws.prepare(request)
        self._clients.add(ws)
        await ws.send_str(dumps(self.status()))
        for _, text in list(self.errors):
            await ws.send_str(json.dumps({"type": "error", "text": text}))
        for last in (self._step, self._calib_result):
            if last is not None:
                await ws.send_str(dumps(last))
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
        name = self.state.stop_recording()
        if name is not None:
            self._push({"type": "info", "text": f"recording stopped: {name}"})
            return web.json_response({"ok": True, "recording": None, "file": name})
        if body.get("on") is False:
            return web.json_response({"ok": True, "recording": None})
        try:
            self.record_dir.mkdir(parents=True, exist_ok=True)
            path = self.record_dir / time.strftime("dashboard-%Y%m%d-%H%M%S.jsonl")
            self.state.start_recording(path)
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
        """Run a calibration fit (``{"fit": calib.FITS key, "window_s": s, "object": id}``): its
        input gathered in a thread, the fit in the worker process (_fit_pool); the result (or
        the error) is pushed to the page."""
        from .calib import FITS, compute, prepare
        from .sources import HISTORY_S
        if self.source is None:
            return self._fail("calibration fit: no source")
        body = await self._json(request) or {}
        name, oid = body.get("fit") or "board", body.get("object") or None
        if name not in FITS:
            return self._fail(f"calibration fit {name!r}: not one of {', '.join(FITS)}")
        try:
            window_s = float(body.get("window_s", 2.0))
        except (TypeError, ValueError):
            window_s = -1.0
        if not 0 < window_s <= HISTORY_S:
            return self._fail(f"calibration fit: window_s {body.get('window_s')!r}: not in (0, {HISTORY_S:g}] s")
        if self._calib_busy:
            return self._fail(f"calibration fit: busy ({self._calib_busy})")
        self._calib_busy = name
        loop = asyncio.get_running_loop()
        self._push({"type": "info", "text": f"calibration fit {name} running"})

        async def run():
            try:   # the input from the source in a thread, the fit in the worker process
                job = await loop.run_in_executor(None, prepare, name, self.source, window_s, oid)
                res = await loop.run_in_executor(self._fit_pool(), compute, *job)
            except Exception as e:   # too little data, no stations, a fit failure: shown
                from concurrent.futures.process import BrokenProcessPool
                if isinstance(e, BrokenProcessPool):   # the worker died (killed, out of memory)
                    self._pool = None
                self.error(str(e) if isinstance(e, DarkRoomError) else f"calibration fit {name}: "
                                                                       f"{type(e).__name__}: {e}")
                return
            finally:
                self._calib_busy = None
            self._calib_result = res
            self._push(res)
            self._push({"type": "info", "text": f"calibration fit {name} done"})
        asyncio.ensure_future(run())
        return web.json_response({"ok": True, "started": True})

    _calib_busy = None
    _pool = None

    def _fit_pool(self):
        """One worker process for the fits, started at the first: in a thread of this process
        the bundle fits ran 4x (idle machine) to 25x (loaded) slower, taking turns at the GIL
        with the source's tracker thread (and slowing the tracker in turn)."""
        if self._pool is None:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor
            self._pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"))
        return self._pool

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
        self.state.attach()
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
        if self._pool is not None:   # a fit still running is of no use to anyone: ended
            procs = list(getattr(self._pool, "_processes", {}).values())
            self._pool.shutdown(wait=False, cancel_futures=True)
            for p in procs:
                p.terminate()
        self.state.detach()
        if self.motors is not None:
            self.motors.stop()
        if self._loop is not None:
            self._loop.call_soon_threadsafe(self._stopped.set)
            self._thread.join(timeout=10)


async def _send(ws, text):
    """A page that closes while a message is on its way is no error."""
    try:
        await ws.send_str(text)
    except (ConnectionError, RuntimeError):
        pass
