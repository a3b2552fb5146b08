"""The whole system in one run (`make sim` = `python -m soc demo`): one Verilator SoC with
MyoControl on virtual motor boards and the lighthouse decoders lit by the virtual lighthouse
pair from a scene (sim/scene.py); the gateware's ESP8266 bridge feeds a virtual ESP8266
(sim/modules/espudp: UDP datagrams to 127.0.0.1) and its OOTX UART bridge a UART-to-TCP
adapter (sim/modules/uartpin); the host tracker (software/darkroom/session.py) runs live on
those two streams only, and the console drives a motor step. The scene scores the poses.
"""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import threading
import time

import numpy as np
import serial

from sim.scene import load_scene
from soc.base import SYS_CLK_HZ
from software.darkroom.inputs import SensorMap, UdpReceiver, WordDecoder
from software.darkroom.quality import rot_angle_deg
from software.darkroom.session import LiveSession

__all__ = ["run_system", "SystemError_", "check_port"]

SCHEDULE = "scene.lhps"
LIVE_EVERY_S = 5.0                       # wall seconds between two live lines
STEP = ("step 0 9000 300 10", 9000)       # console command, target


class SystemError_(RuntimeError):
    """A user-facing problem (port in use, no light, a model that stopped): one line."""


def check_port(port, kind):
    """Refuse a port that something on 127.0.0.1 already uses (the sim would fail later)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM if kind == "udp" else socket.SOCK_STREAM)
    if kind == "tcp":     # as the sim's listeners do: a closed port still in TIME_WAIT is free
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        s.bind(("127.0.0.1", port))
    except OSError as e:
        raise SystemError_(f"{kind.upper()} port {port} on 127.0.0.1 is in use ({e.strerror})")
    finally:
        s.close()


class _Console(threading.Thread):
    """Runs the motor commands on the firmware console; keeps their answers."""

    def __init__(self, port, interactive):
        super().__init__(daemon=True)
        self.port, self.interactive = port, interactive
        self.answers, self.error, self.booted = {}, None, threading.Event()
        self.motor_line = ""
        self.stop = threading.Event()
        self.con = None
        self.lock = threading.Lock()     # one command at a time (the dashboard shares it)

    def cmd(self, line, timeout):
        with self.lock:
            return self.con.command(line, timeout=timeout)

    def run(self):
        from soc.console import Console, ConsoleError
        try:
            self.con = Console(f"socket://127.0.0.1:{self.port}", timeout=60)
            self.con.wait_prompt(timeout=300)
            self.booted.set()
            if self.interactive:
                return self.con.port.close()
            for cmd in ("motor 0 gains 192 0 0", "motor 0 on", STEP[0]):
                self.answers[cmd] = self.cmd(cmd, timeout=600)
            while not self.stop.wait(2.0):
                out = self.cmd("motors", timeout=120)
                rows = [l for l in out.splitlines() if l.split()[:1] == ["0"]]
                self.motor_line = rows[0] if rows else self.motor_line
        except (ConsoleError, serial.SerialException, OSError) as e:   # the model went away
            self.error = str(e)

    def final(self):
        """Gateware counters at the end (the thread's loop must have stopped)."""
        for cmd in ("lh ootx", "lh rejects", "motors"):
            self.answers[cmd] = self.cmd(cmd, timeout=120)


def _ootx_reader(port, session, lock, stop):
    """The OOTX UART bridge's bytes, through pyserial as from a board's USB-serial adapter."""
    url = f"socket://127.0.0.1:{port}"
    while not stop.is_set():
        try:
            ser = serial.serial_for_url(url, timeout=0.2)
            break
        except serial.SerialException:
            time.sleep(0.2)
    else:
        return
    while not stop.is_set():
        try:
            data = ser.read(256)
        except serial.SerialException:
            return
        if data:
            with lock:
                session.feed_ootx(data)


def run_system(out, scene_path, duration=None, sensors=None, boards=2, results=None,
               port=2345, esp_port=5005, ootx_port=2346, interactive=False, prebuilt=False,
               dashboard=None, log=print):
    """Build (unless ``prebuilt``), run and score one whole-system simulation; returns the
    summary dict (also written to ``results``/summary.json with the plots). ``dashboard``: a
    TCP port on 127.0.0.1 for the browser dashboard (software/dashboard) of this run."""
    from targets import sim
    scene = load_scene(scene_path, sensors=sensors)
    duration = duration or scene.duration_s
    n_in = len(scene.vlh.points)
    results = os.path.abspath(results or os.path.join(out, "demo"))
    t0 = time.time()
    if prebuilt:
        feat = sim._features(out)
        if not os.path.exists(os.path.join(out, "gateware", "obj_dir", "Vsim")):
            raise SystemError_(f"--prebuilt: no Verilator model in {out}/gateware/obj_dir; "
                               f"run without --prebuilt once")
        if feat.get("sensors") != n_in or feat.get("boards_per_bus") != boards:
            raise SystemError_(f"--prebuilt: {out} was built for {feat.get('sensors')} sensors x "
                               f"{feat.get('boards_per_bus')} boards, the run needs {n_in} x {boards}")
    ports = [(port, "tcp"), (esp_port, "udp"), (ootx_port, "tcp")]
    for p, kind in ports + ([(dashboard, "tcp")] if dashboard else []):
        check_port(p, kind)
    if dashboard:        # its prerequisites (the vendored JS) before anything starts
        from software.dashboard import Dashboard
        from software.darkroom.live import Bus
        Dashboard(Bus(), port=dashboard)
    os.makedirs(results, exist_ok=True)
    if not prebuilt:
        sim.build(out, spi_buses=1, boards_per_bus=boards, sensors=n_in,
                  log=lambda m: log(f"{m}  [{time.time() - t0:.0f} s]"))
    from sim.lighthouse.vlh import generate
    log(f"[demo] light of {scene.path}: {duration:.2f} s, {len(scene.obj)} sensors on "
        f"'{scene.obj.id}', stations {', '.join('AB'[s.mode] for s in scene.vlh.stations)}")
    sched, _ = generate(scene.vlh, duration, clk_hz=SYS_CLK_HZ)
    run_dir = os.path.join(results, "run")     # private: the build may be running elsewhere
    os.makedirs(run_dir, exist_ok=True)
    sched.save(os.path.join(run_dir, SCHEDULE))

    session = LiveSession(scene.obj)
    lock, stop = threading.Lock(), threading.Event()
    rx = UdpReceiver(WordDecoder(SensorMap.from_objects([scene.obj])), "127.0.0.1", esp_port)
    logf = open(os.path.join(results, "vsim.log"), "w")
    proc = sim.run(out, uart_port=port, lh={"lh_schedule": SCHEDULE, "lh_loop": interactive,
                                            "esp_port": esp_port, "ootx_port": ootx_port},
                   workdir=run_dir, stdout=logf, stderr=subprocess.STDOUT)
    con = _Console(port, interactive)
    con.start()
    reader = threading.Thread(target=_ootx_reader, args=(ootx_port, session, lock, stop), daemon=True)
    reader.start()
    rec = {"poses": [], "samples": np.zeros(n_in, int), "first_track": None}
    t_wall0, t_sim, last_line, last_sim, last_wall = time.time(), 0.0, 0.0, 0.0, time.time()
    events_seen = 0
    dash = None
    log(f"[demo] t= 0.000 s  {session.state}")
    try:
        con.booted.wait(timeout=300)
        if con.error or not con.booted.is_set():
            raise SystemError_(f"firmware console: {con.error or 'no prompt in 300 s'} "
                               f"(model log: {results}/vsim.log)")
        if interactive:
            log(f"[demo] console free: litex_term socket://127.0.0.1:{port}  (Ctrl-C ends)")
        if dashboard:
            dash = _dashboard(dashboard, session, scene, None if interactive else con)
            log(f"[demo] dashboard: {dash.url}")
        t_data = time.time()
        # the light ends at `duration`: its last burst leaves within one sweep before that
        while interactive or t_sim < duration - 0.02:
            if proc.poll() is not None:
                raise SystemError_(f"the model stopped (exit {proc.returncode}); see {results}/vsim.log")
            if con.error:
                raise SystemError_(f"firmware console: {con.error}")
            pk = rx.poll_packets(0.2)
            if pk:
                t_data = time.time()
            elif time.time() - t_data > 120:
                raise SystemError_(f"no ESP datagram on UDP 127.0.0.1:{esp_port} for 120 s")
            for t_pub, samples in pk:
                t_sim = max(t_sim, t_pub)
                with lock:
                    poses = session.feed(t_pub, samples)
                if session.tracker is not None:
                    for s in samples:
                        rec["samples"][scene.obj.channels[s[2]]] += 1
                    rec["first_track"] = rec["first_track"] or t_pub
                for p in poses:
                    R, pt = scene.pose(p.t)
                    rec["poses"].append((p.t, p.t_pub, *p.pose.t, *(p.pose.t - pt) * 1e3,
                                         rot_angle_deg(p.pose.R, R), *pt))
            for t_ev, text in session.events[events_seen:]:
                log(f"[demo] t={t_ev:6.3f} s  {text}")
            events_seen = len(session.events)
            now = time.time()
            if now - last_line >= LIVE_EVERY_S:
                speed = (t_sim - last_sim) * SYS_CLK_HZ / max(now - last_wall, 1e-9) / 1e6
                last_line, last_sim, last_wall = now, t_sim, now
                log(_live_line(t_sim, speed, session, rec, con.motor_line))
        con.stop.set()
        con.join(timeout=600)
        if not interactive:
            con.final()
    except KeyboardInterrupt:
        # a second Ctrl-C (or the one a wrapper forwards) must not cut the summary short
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        log("[demo] stopped by Ctrl-C")
    finally:
        stop.set()
        if dash is not None:
            dash.stop()
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
        rx.close()
        logf.close()
    wall = time.time() - t_wall0
    from sim.report import summarise
    return summarise(scene, session, rec, rx, con.answers, results, wall, duration,
                     STEP[0], STEP[1], log)


def _dashboard(port, session, scene, con):
    """The browser dashboard on this run's session bus; the motor panel uses the demo's own
    console connection (the firmware console takes one client) under its lock."""
    from software.dashboard import Dashboard, MotorConsole, SessionSource

    def truth(oid, t):
        return scene.pose(t)        # (R, position): the scene scores the page's poses too
    motors = MotorConsole(con.con, lock=con.lock) if con is not None else None
    return Dashboard(session.bus, SessionSource(session, truth=truth), motors, port=port).start()


def _live_line(t_sim, speed, session, rec, motor):
    oo = " ".join(f"{'AB'[s]}:" + (f"{session.cal[s].id:08X}" if s in session.cal else "--")
                  for s in (0, 1))
    rate = ""
    if rec["first_track"] is not None and t_sim > rec["first_track"]:
        r = rec["samples"] / (t_sim - rec["first_track"])
        rate = f"  angles/s/sensor {r.min():.0f}..{r.max():.0f}"
    pose = ""
    if rec["poses"]:
        p = rec["poses"][-1]
        pose = (f"  pose [{p[2]:+.3f} {p[3]:+.3f} {p[4]:+.3f}] m err {np.linalg.norm(p[5:8]):.2f} mm "
                f"{p[8]:.2f} deg")
    f = motor.split()     # `motors` row: m bus.brd mode en setpoint position ...
    m = f"  motor0 {f[2]} setpoint {f[4]} position {f[5]}" if len(f) > 5 else ""
    return f"[demo] t={t_sim:6.3f} s  {speed:.2f} M cycles/s  OOTX {oo}{rate}{pose}{m}"
