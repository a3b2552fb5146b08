"""``python -m software.host``: every subcommand against the behavioural model; everything a
user can type wrong is one ``error:`` line, exit 2, no traceback."""
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from software.host.cli import parser
from software.host.client import read_record
from software.host.mnmodel import MNModel

ROOT = Path(__file__).resolve().parents[2]


def run(*args, timeout=30):
    return subprocess.run([sys.executable, "-m", "software.host", *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})


@pytest.fixture(scope="module")
def mn():
    with MNModel(port=0, nodes=(1, 2, 3), period_s=0.001, tau_s=0.005) as m:
        yield m


def free_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def one_error(r):
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    return lines[0]


def test_every_option_has_help_with_its_default():
    p = parser()
    sub = next(a for a in p._actions if a.dest == "cmd")
    assert set(sub.choices) == {"status", "set", "stream", "record", "sdo", "model", "ros"}
    ops = next(a for a in sub.choices["sdo"]._actions if a.dest == "op")
    assert set(ops.choices) == {"read", "write"}
    for name, sp in [*sub.choices.items(), *(("sdo " + k, v) for k, v in ops.choices.items())]:
        for a in sp._actions:
            if a.option_strings and a.dest != "help":
                assert a.help and "default" in a.help, (name, a.option_strings)
    r = run("set", "--help")
    assert r.returncode == 0 and "--watchdog-ms" in r.stdout


def test_status(mn):
    r = run("status", "--port", mn.address[1])
    assert r.returncode == 0, r.stderr
    assert "cycle" in r.stdout and "CN 3: NMT 0xFD" in r.stdout


def test_set_hold_moves_the_motor(mn):
    r = run("set", "--port", mn.address[1], "2", "5", "position", "800", "--also", "3", "0",
            "velocity", "-10", "--hold", "0.3")
    assert r.returncode == 0, r.stderr
    line = next(ln for ln in r.stdout.splitlines() if "cn2_m5" in ln)
    assert abs(int(line.split()[2]) - 800) <= 1, line
    assert mn.state(3, 0)[:2] == (1, -10)


def test_eight_cns_come_in_two_parts():
    with MNModel(port=0, nodes=tuple(range(1, 9))) as m:
        r = run("status", "--port", m.address[1])
        assert r.returncode == 0, r.stderr
        assert [ln.split(":")[0].strip() for ln in r.stdout.splitlines()[1:]] == \
            [f"CN {n}" for n in range(1, 9)]
        r = run("set", "--port", m.address[1], "8", "11", "position", "5", "--also", "1", "0",
                "position", "3")
        assert r.returncode == 0, r.stderr
        assert "cn8_m11" in r.stdout and "cn1_m0" in r.stdout and "not in" not in r.stdout


def test_stream_and_record(mn, tmp_path):
    r = run("stream", "--port", mn.address[1], "--duration", "0.2", "--motors", "1:0,2:5")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert len(lines) > 20 and all("cn1_m0=" in ln and "cn2_m5=" in ln for ln in lines)
    f = tmp_path / "rec.jsonl"
    r = run("record", f, "--port", mn.address[1], "--duration", "0.2", "--every", "2")
    assert r.returncode == 0, r.stderr
    cycles = [s.feedback.cycle for s in read_record(f)]
    assert len(cycles) > 10 and all(c % 2 == 0 for c in cycles)


def test_model_runs_and_stops():
    r = run("model", "--port", 0, "--duration", "0.3", "--nodes", "4,5")
    assert r.returncode == 0, r.stderr
    assert "CNs [4, 5]" in r.stdout and "stopped" in r.stdout


@pytest.mark.parametrize("args, says", [
    (("set", "0", "1", "position", "5"), "node 0"),
    (("set", "1", "12", "position", "5"), "motor 12"),
    (("set", "1", "1", "turbo", "5"), "mode 'turbo'"),
    (("set", "1", "1", "position", "5e9"), "integers"),
    (("set", "1", "1", "position", str(2 ** 31)), f"setpoint {2 ** 31}"),
    (("set", "1", "1", "position"), "setpoint"),
    (("stream", "--motors", "x"), "--motors 'x'"),
    (("status", "--watchdog-ms", "5"), "watchdog_ms 5"),
    (("status", "--bind", "nonsense"), "--bind 'nonsense'"),
    (("status", "--timeout", "-1"), "--timeout -1"),
    (("status", "--mn", "no.such.host.invalid"), "no.such.host.invalid"),
    (("model", "--nodes", "1,x"), "--nodes '1,x'"),
    (("model", "--nodes", "0"), "nodes (0,)"),
    (("frobnicate",), "invalid choice"),
    ((), "required"),
])
def test_user_errors_are_one_line(mn, args, says):
    extra = ("--port", mn.address[1]) if args and args[0] in ("set", "stream", "status") else ()
    assert says in one_error(run(*args, *extra))


def test_unreachable_mn():
    msg = one_error(run("status", "--port", free_port(), "--timeout", "0.3"))
    assert "no feedback from the MN at 127.0.0.1" in msg


def test_mn_falling_silent_mid_stream():
    m = MNModel(port=0).start()
    p = subprocess.Popen([sys.executable, "-m", "software.host", "stream", "--port",
                          str(m.address[1]), "--timeout", "0.3"], cwd=ROOT, text=True,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        assert p.stdout.readline().split()[1] == "cycle"
        m.stop()
        out, err = p.communicate(timeout=20)
    finally:
        p.kill() if p.poll() is None else None
        m.stop()
    assert p.returncode == 2 and err.strip().splitlines() == [
        f"error: feedback from the MN at 127.0.0.1:{m.address[1]} stopped (none for 0.3 s)"]


def test_ros_without_a_master(mn):
    env_port = free_port()
    r = subprocess.run([sys.executable, "-m", "software.host", "ros", "--port",
                        str(mn.address[1])], cwd=ROOT, capture_output=True, text=True,
                       timeout=60, env={**os.environ, "PYTHONPATH": str(ROOT),
                                        "ROS_MASTER_URI": f"http://127.0.0.1:{env_port}"})
    assert "no ROS master at" in one_error(r) or "rospy not found" in one_error(r)


@pytest.mark.parametrize("args, says", [
    (("--darkroom", "recording", "--darkroom-file", "/nonexistent.rec.gz"), "nonexistent"),
    (("--darkroom", "live"), "needs --darkroom-objects"),
    (("--darkroom", "moon"), "invalid choice"),
    (("--mode", "turbo"), "mode 'turbo'"),
    (("--rate", "0"), "--rate 0"),
])
def test_ros_option_errors(args, says):
    assert says in one_error(run("ros", *args, timeout=60))


def test_port_in_use(mn):
    assert "already in use" in one_error(run("model", "--port", mn.address[1],
                                                     "--duration", "0.1"))
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    try:
        msg = one_error(run("status", "--port", mn.address[1], "--bind",
                            f"127.0.0.1:{s.getsockname()[1]}"))
    finally:
        s.close()
    assert "cannot bind" in msg and "in use" in msg


def test_sdo_read_write(mn):
    from software.powerlink import od
    vendor = next(s.default for o, s in od.entries() if (o.index, s.sub) == (0x1018, 1))
    r = run("sdo", "read", "1", "0x1018", "1", "--port", mn.address[1])
    assert r.returncode == 0, r.stderr
    assert r.stdout == f"CN 1 0x1018/1 = {vendor} (0x{vendor:x})\n"
    r = run("sdo", "write", "3", "0x1F98", "7", "0x2a", "--width", "1", "--port", mn.address[1])
    assert r.returncode == 0 and r.stdout == "CN 3 0x1f98/7 := 42 (1 bytes): ok\n", r.stderr
    r = run("sdo", "read", "3", str(0x1F98), "7", "--port", mn.address[1])
    assert r.stdout == "CN 3 0x1f98/7 = 42 (0x2a)\n"
    r = run("sdo", "write", "2", "0x1600", "1", "-2", "--width", "8", "--port", mn.address[1])
    assert r.returncode == 0, r.stderr
    r = run("sdo", "read", "2", "0x1600", "1", "--signed", "--port", mn.address[1])
    assert r.stdout == f"CN 2 0x1600/1 = -2 (0x{2 ** 64 - 2:x})\n"


@pytest.mark.parametrize("args, says", [
    (("sdo", "read", "1", "0x2000", "0"), "aborted: 0x06020000 (object does not exist"),
    (("sdo", "read", "1", "0x1018", "5"), "aborted: 0x06090011 (sub-index does not exist)"),
    (("sdo", "write", "1", "0x1018", "1", "5"), "0x06010002 (attempt to write a read-only"),
    (("sdo", "write", "1", "0x1006", "0", "5", "--width", "2"), "0x06070010 (data type"),
    (("sdo", "read", "9", "0x1018", "1", "--timeout", "0.3"), "rejected the request: see its "
                                                              "console `pl host`"),
    (("sdo", "write", "1", "0x6000", "1", "5"), "index 0x6000: a motor object"),
    (("sdo", "write", "1", "0x1006", "0", "300", "--width", "1"), "value (width 1) 300"),
    (("sdo", "write", "1", "0x1006", "0", "5", "--width", "3"), "invalid choice: 3"),
    (("sdo", "read", "0", "0x1018", "1"), "node 0"),
    (("sdo", "read", "1", "0x1g18", "1"), "INDEX '0x1g18'"),
    (("sdo", "read", "1", "0x1018", "256"), "sub 256"),
    (("sdo", "write", "1", "0x1006", "0", "five"), "VALUE 'five'"),
    (("sdo", "read", "1", "0x1018"), "required: sub"),
    (("sdo", "read", "1", "0x1018", "1", "--timeout", "0"), "--timeout 0"),
    (("sdo", "erase", "1"), "invalid choice"),
    (("sdo", "--port", "5005"), "invalid choice: '5005'"),
])
def test_sdo_errors_are_one_line(mn, args, says):
    assert says in one_error(run(*args, "--port", mn.address[1]))


def test_sdo_unreachable_mn():
    msg = one_error(run("sdo", "read", "1", "0x1018", "1", "--port", free_port(), "--timeout",
                        "0.3"))
    assert "no result within 0.3 s" in msg
    assert "required: read|write" in one_error(run("sdo"))
