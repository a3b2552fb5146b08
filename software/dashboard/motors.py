"""The motor source: a SoC's firmware console (``soc.console.Console``), polled by the server
for the ``motors`` table and driven for a step response (the firmware's ``step`` command)."""
from __future__ import annotations

import threading
import time
from collections import deque

__all__ = ["MotorConsole", "parse_motors", "parse_step"]

COLUMNS = ("m", "bus.brd", "mode", "en", "setpoint", "position", "vel", "cur", "disp", "pwm",
           "absent", "bad", "plugs", "why", "lost")


def parse_motors(text):
    """``motors`` output -> list of row dicts (column names of the firmware's header)."""
    rows = []
    for line in text.splitlines():
        f = line.split()
        if len(f) != len(COLUMNS) or not f[0].isdigit():
            continue   # the header, or a line the firmware printed between commands
        rows.append(dict(zip(COLUMNS, f)))
    return rows


def parse_step(text):
    """``step`` output (a header line, then ``<ms> <position>`` lines) -> [(ms, position)]."""
    out = []
    for line in text.splitlines():
        f = line.split()
        if len(f) == 2 and all(x.lstrip("-").isdigit() for x in f):
            out.append((int(f[0]), int(f[1])))
    return out


class MotorConsole:
    """Motors through a firmware console: ``console`` is a ``soc.console.Console`` (shared
    with its owner: every command holds ``lock``) or a pyserial URL such as
    ``socket://127.0.0.1:2345``. ``poll_s``: how often the server reads the table (wall s)."""

    def __init__(self, console, poll_s=1.0, lock=None, history=600):
        if isinstance(console, str):
            from soc.console import Console
            console = Console(console, timeout=5)
            console.wait_prompt(timeout=60)
        self.con, self.poll_s = console, poll_s
        self.lock = lock or threading.Lock()
        self.rows, self.error = [], None
        self.history = deque(maxlen=history)      # (wall s, {motor: (setpoint, position)})
        self.busy = None
        self._stop = threading.Event()
        self._thread = None

    def command(self, line, timeout=60.0):
        from soc.console import ConsoleError
        with self.lock:
            try:
                return self.con.command(line, timeout=timeout)
            except (ConsoleError, OSError) as e:
                self.error = f"console {getattr(self.con, 'url', '')}: {e}"
                raise

    def poll(self):
        rows = parse_motors(self.command("motors"))
        self.rows, self.error = rows, None
        self.history.append((time.time(), {int(r["m"]): (int(r["setpoint"]), int(r["position"]))
                                           for r in rows}))
        return rows

    def step(self, motor, target, duration_ms=100, every_ms=10, kp=192):
        """A position step on ``motor`` (P gain ``kp``, motor enabled); [(ms, position)]."""
        for name, v, lo, hi in (("motor", motor, 0, 255), ("duration_ms", duration_ms, 1, 10000),
                                ("every_ms", every_ms, 1, 10000)):
            if not isinstance(v, int) or not lo <= v <= hi:
                raise ValueError(f"{name} must be an integer in {lo}..{hi}, got {v!r}")
        if not isinstance(target, int):
            raise ValueError(f"target must be an integer, got {target!r}")
        self.busy = f"step motor {motor} to {target}"
        try:
            for cmd in (f"motor {motor} gains {kp} 0 0", f"motor {motor} mode position",
                        f"motor {motor} on"):
                out = self.command(cmd)
                if "error" in out or "usage" in out:
                    raise ValueError(f"{cmd}: {out.strip()}")
            out = self.command(f"step {motor} {target} {duration_ms} {every_ms}", timeout=900)
            samples = parse_step(out)
            if not samples:
                raise ValueError(f"step {motor}: {out.strip() or 'no samples'}")
            return samples
        finally:
            self.busy = None

    def start(self, on_update=None):
        def loop():
            while not self._stop.is_set():
                try:
                    self.poll()
                    if on_update:
                        on_update()
                except Exception as e:   # shown in the page; keep trying
                    self.error = self.error or f"motors: {e}"
                self._stop.wait(self.poll_s)
        self._thread = threading.Thread(target=loop, name="dashboard-motors", daemon=True)
        self._thread.start()
        return self

    def stop(self):
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=10)
