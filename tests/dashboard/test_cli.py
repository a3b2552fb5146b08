"""Command line: anything a user can type is one `error:` line, never a traceback; the server
never listens on a non-loopback address unless told to."""
import subprocess
import sys

import pytest

from software.dashboard.server import Dashboard, is_loopback
from software.darkroom.errors import DarkRoomError
from software.darkroom.live import Bus


def _run(*args):
    r = subprocess.run([sys.executable, "-m", "software.dashboard", *args], capture_output=True,
                       text=True, timeout=60)
    return r.returncode, r.stdout + r.stderr


@pytest.mark.parametrize("args, text", [
    (["--host", "0.0.0.0"], "--host 0.0.0.0: not a loopback address"),
    (["--port", "99999"], "--port: must be in 0..65535, got 99999"),
    (["--source", "drec"], "--source drec needs --file"),
    (["--source", "drec", "--file", "/nope.drec"], "/nope.drec: cannot read"),
    (["--source", "live"], "--source live needs --objects"),
    (["--source", "sim", "--objects", "/nope.yaml"], "/nope.yaml: cannot read"),
    (["--source", "bogus"], "invalid choice: 'bogus'"),
    (["--udp", "x"], "expected HOST:PORT"),
])
def test_user_errors_are_one_line(args, text):
    rc, out = _run(*args)
    assert rc == 2 and text in out and "Traceback" not in out and len(out.strip().splitlines()) == 1, out


def test_loopback_only_by_default():
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.2")
    with pytest.raises(DarkRoomError, match="--allow-remote"):
        Dashboard(Bus(), host="0.0.0.0")
    assert Dashboard(Bus(), host="0.0.0.0", allow_remote=True).host == "0.0.0.0"


def test_port_in_use_is_one_error():
    d = Dashboard(Bus(), port=0).start()
    try:
        with pytest.raises(DarkRoomError, match=f"cannot serve on 127.0.0.1:{d.port}"):
            Dashboard(Bus(), port=d.port).start()
    finally:
        d.stop()


def test_other_origins_are_refused():
    import json
    import urllib.error
    import urllib.request
    d = Dashboard(Bus(), port=0).start()
    try:
        req = urllib.request.Request(d.url + "api/record", data=b"{}", method="POST",
                                     headers={"Origin": "http://evil.example", "Content-Type": "application/json"})
        with pytest.raises(urllib.error.HTTPError) as e:
            urllib.request.urlopen(req, timeout=5)
        assert e.value.code == 403
        req = urllib.request.Request(d.url + "api/record", data=json.dumps({"on": False}).encode(),
                                     method="POST", headers={"Origin": d.url.rstrip("/")})
        assert json.load(urllib.request.urlopen(req, timeout=5))["ok"]
    finally:
        d.stop()
