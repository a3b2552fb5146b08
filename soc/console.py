"""Scripted access to a simulated SoC's console over TCP, through pyserial's ``socket://``
URL handler - the same transport ``litex_term socket://127.0.0.1:PORT`` uses."""
import os
import re
import shutil
import subprocess
import tempfile
import time

import serial

from targets import sim

__all__ = ["Console", "SimConsole", "ConsoleError", "PROMPT"]

PROMPT = b"roboy> "
_ANSI = re.compile(rb"\x1b\[[0-9;]*[A-Za-z]")


class ConsoleError(RuntimeError):
    pass


class Console:
    """Line-level access to the firmware shell on ``url``."""

    def __init__(self, url, timeout=10.0):
        self.url = url
        deadline = time.time() + timeout
        while True:
            try:
                self.port = serial.serial_for_url(url, timeout=0.05)
                break
            except serial.SerialException as e:
                if time.time() > deadline:
                    raise ConsoleError(f"cannot connect to {url}: {e}")
                time.sleep(0.1)
        self.transcript = b""

    def read_until_prompt(self, timeout=10.0):
        buf = b""
        deadline = time.time() + timeout
        while PROMPT not in buf:
            if time.time() > deadline:
                raise ConsoleError(f"no '{PROMPT.decode()}' prompt within {timeout} s; got "
                                   f"{buf[-300:]!r}")
            buf += self.port.read(4096)
        self.transcript += buf
        return buf

    def wait_prompt(self, timeout=20.0):
        """Send newlines until the prompt answers (output before a client connects is lost)."""
        deadline = time.time() + timeout
        while True:
            self.port.write(b"\n")
            try:
                return self.read_until_prompt(timeout=1.0)
            except ConsoleError:
                if time.time() > deadline:
                    raise ConsoleError(f"firmware prompt not reached on {self.url} in {timeout} s")

    def command(self, line, timeout=10.0):
        """Run one shell command; returns its output (text between the echo and the prompt).

        The reply is located by the firmware's echo of ``line``: prompts still queued from
        earlier newlines (e.g. those sent while waiting for the boot prompt) are skipped."""
        self.port.reset_input_buffer()
        self.port.write(line.encode() + b"\r")
        echo = line.encode() + b"\n"          # the shell echoes the line, then "\n\r"
        buf = b""
        deadline = time.time() + timeout
        while True:
            clean = _ANSI.sub(b"", buf)
            at = clean.find(echo) if line else clean.rfind(PROMPT)
            if at >= 0:
                start = at + (len(echo) if line else 0)
                end = clean.find(PROMPT, start)
                if end >= 0:
                    self.transcript += buf
                    # libbase sends "\n\r" line ends: drop the CRs so callers see plain lines.
                    return clean[start:end].replace(b"\r", b"").decode(
                        errors="replace")
            if time.time() > deadline:
                raise ConsoleError(f"no reply to {line!r} within {timeout} s; got {buf[-300:]!r}")
            buf += self.port.read(4096)

    def close(self):
        self.port.close()


class SimConsole(Console):
    """Start the Verilator model of a build folder and attach to its console."""

    def __init__(self, out_dir, port=2345, max_cycles=0, timeout=30.0):
        # a private run folder: other consoles of the same build may start at the same time
        runs = os.path.join(out_dir, "runs")
        os.makedirs(runs, exist_ok=True)
        self.workdir = tempfile.mkdtemp(prefix="console-", dir=runs)
        self.proc = sim.run(out_dir, uart_port=port, max_cycles=max_cycles, workdir=self.workdir,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        try:
            super().__init__(f"socket://127.0.0.1:{port}", timeout=timeout)
            self.wait_prompt(timeout)
        except Exception:
            self.stop()
            raise

    def stop(self):
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()

    def close(self):
        if hasattr(self, "port"):
            super().close()
        self.stop()
        shutil.rmtree(self.workdir, ignore_errors=True)   # symlinks and a config only

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
