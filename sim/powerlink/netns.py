"""A private network for simulated POWERLINK nodes: a network namespace with a Linux bridge,
one persistent TAP per node, each node a separate Vsim process run with `ip netns exec`.

NETWORK RULE: nothing here touches the machine's own namespace. Taps, the bridge, captures and
raw sockets all live in the namespace `roboy-pl-<random>`, deleted by close() (also after a
failure: use PlNet as a context manager). The consoles (uart_tcp on 127.0.0.1 inside the
namespace) and the raw frame socket are opened from inside the namespace with setns(2) on the
calling thread, so the test process itself stays in its own namespace.
"""
import ctypes
import os
import secrets
import shutil
import signal
import socket
import subprocess
import threading
import time

from soc.console import Console, ConsoleError
from targets import sim

__all__ = ["PlNet", "Node", "ns_socket"]

CLONE_NEWNET = 0x40000000
_libc = ctypes.CDLL(None, use_errno=True)
_setns_lock = threading.Lock()


def _ip(*args, ns=None, check=True):
    cmd = (["ip", "netns", "exec", ns] if ns else []) + list(args)
    r = subprocess.run(cmd, capture_output=True, text=True)
    if check and r.returncode:
        raise RuntimeError(f"{' '.join(cmd)}: {r.stderr.strip()}")
    return r


def ns_socket(ns, *args, connect=None, bind=None):
    """A socket created inside namespace ``ns`` (the caller's thread returns to its own)."""
    with _setns_lock:
        own = os.open("/proc/thread-self/ns/net", os.O_RDONLY)
        target = os.open(f"/var/run/netns/{ns}", os.O_RDONLY)
        try:
            if _libc.setns(target, CLONE_NEWNET):
                raise OSError(ctypes.get_errno(), "setns to " + ns)
            try:
                s = socket.socket(*args)
                if bind is not None:
                    s.bind(bind)
                if connect is not None:
                    s.connect(connect)
            finally:
                if _libc.setns(own, CLONE_NEWNET):
                    raise OSError(ctypes.get_errno(), "setns back")
        finally:
            os.close(own)
            os.close(target)
    return s


class _SockPort:
    """The part of pyserial's interface soc.console.Console uses, over a plain socket."""

    def __init__(self, sock):
        self.sock = sock
        sock.settimeout(0.05)

    def read(self, n):
        try:
            return self.sock.recv(n)
        except socket.timeout:
            return b""

    def write(self, data):
        self.sock.sendall(data)

    def reset_input_buffer(self):
        while self.read(65536):
            pass

    def close(self):
        self.sock.close()


class NsConsole(Console):
    def __init__(self, ns, port, timeout=30.0):
        self.url = f"netns {ns} 127.0.0.1:{port}"
        deadline = time.time() + timeout
        while True:
            try:
                s = ns_socket(ns, socket.AF_INET, socket.SOCK_STREAM, connect=("127.0.0.1", port))
                break
            except OSError as e:
                if time.time() > deadline:
                    raise ConsoleError(f"cannot connect to {self.url}: {e}")
                time.sleep(0.2)
        self.port = _SockPort(s)
        self.transcript = b""


class Node:
    """One simulated SoC: its own working dir (sim_config.js with its TAP and UART port)."""

    def __init__(self, net, name, tap, port, ip):
        self.net, self.name, self.tap, self.port, self.ip = net, name, tap, port, ip
        self.dir = os.path.join(net.workdir, name)
        self.proc = None
        self.con = None
        gw = sim.gateware_dir(net.build)
        sim.run_folder(gw, self.dir, sim._sim_config(port, 0, tap, ip).get_json())

    def start(self, timeout=60.0):
        log = open(os.path.join(self.dir, "vsim.log"), "ab")
        self.proc = subprocess.Popen(["ip", "netns", "exec", self.net.ns,
                                      os.path.join(self.dir, "obj_dir", "Vsim")],
                                     cwd=self.dir, stdout=log, stderr=subprocess.STDOUT,
                                     start_new_session=True)
        self.con = NsConsole(self.net.ns, self.port, timeout)
        self.con.wait_prompt(timeout)
        return self

    def cmd(self, line, timeout=30.0):
        return self.con.command(line, timeout)

    def kill(self):
        """Hard stop (a CN that disappears from the network)."""
        if self.con:
            self.con.close()
            self.con = None
        if self.proc and self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(10)
        self.proc = None

    def alive(self):
        return self.proc is not None and self.proc.poll() is None


class PlNet:
    """Namespace + bridge br0 + taps; ``nodes(n)`` creates Node objects (not started)."""

    def __init__(self, build, workdir, ntaps, base_port=23450):
        self.build = os.path.abspath(build)
        self.workdir = workdir
        self.ns = "roboy-pl-" + secrets.token_hex(4)
        self.nodes = []
        self.capture = None
        shutil.rmtree(workdir, ignore_errors=True)
        os.makedirs(workdir)
        _ip("ip", "netns", "add", self.ns)
        try:
            for key in ("all", "default"):
                _ip("sysctl", "-qw", f"net.ipv6.conf.{key}.disable_ipv6=1", ns=self.ns)
            _ip("ip", "link", "set", "lo", "up", ns=self.ns)
            _ip("ip", "link", "add", "br0", "type", "bridge", "stp_state", "0",
                "mcast_snooping", "0", ns=self.ns)
            _ip("ip", "link", "set", "br0", "mtu", "1600", "up", ns=self.ns)
            for i in range(ntaps):
                tap = f"tap{i}"
                _ip("ip", "tuntap", "add", "dev", tap, "mode", "tap", ns=self.ns)
                _ip("ip", "link", "set", tap, "mtu", "1600", "master", "br0", "up", ns=self.ns)
                self.nodes.append(Node(self, f"node{i}", tap, base_port + i, f"10.77.0.{i + 1}"))
        except Exception:
            self.close()
            raise

    def start_capture(self, path):
        self.capture_path = path
        self.capture = subprocess.Popen(["ip", "netns", "exec", self.ns, "dumpcap", "-q", "-P",
                                         "-i", "br0", "-w", path],
                                        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        deadline = time.time() + 20
        while not (os.path.exists(path) and os.path.getsize(path) > 0):
            if self.capture.poll() is not None or time.time() > deadline:
                raise RuntimeError("dumpcap did not start: " +
                                   self.capture.stderr.read().decode(errors="replace"))
            time.sleep(0.1)

    def stop_capture(self):
        if self.capture and self.capture.poll() is None:
            self.capture.send_signal(signal.SIGINT)
            try:
                self.capture.wait(10)
            except subprocess.TimeoutExpired:
                self.capture.kill()
                self.capture.wait()
        self.capture = None

    def raw_socket(self):
        """AF_PACKET socket on br0 inside the namespace (frame injection)."""
        return ns_socket(self.ns, socket.AF_PACKET, socket.SOCK_RAW, socket.htons(0x88AB),
                         bind=("br0", 0))

    def close(self):
        for n in self.nodes:
            try:
                n.kill()
            except Exception:
                pass
        self.stop_capture()
        _ip("ip", "netns", "delete", self.ns, check=False)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
