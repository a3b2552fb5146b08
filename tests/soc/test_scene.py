"""Scene files of `make sim` (sim/scene.py) and the demo CLI's input errors: a wrong field is
one line naming the file and field, a port in use names the port, never a traceback."""
import socket
import subprocess
import sys

import pytest
import yaml

from sim.scene import DEFAULT_SCENE, hemisphere_object, load_scene
from soc.base import REPO
from software.darkroom.errors import ConfigError


def _scene(tmp_path, edit):
    d = yaml.safe_load(DEFAULT_SCENE.read_text())
    edit(d)
    p = tmp_path / "scene.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


def test_default_scene_rests_then_moves():
    s = load_scene(DEFAULT_SCENE)
    assert s.ootx_ids == {0: 0x0AA54F65, 1: 0xF77E21F3}
    # both first frames are complete before the object moves (the stations are located then)
    assert max(s.ootx_done_s.values()) + 0.2 < s.rest_until_s < s.duration_s
    R0, p0 = s.pose(0.0)
    R1, p1 = s.pose(s.rest_until_s)
    assert (R0 == R1).all() and (p0 == p1).all()
    assert abs(s.pose(4.0)[1] - [0.06, 0.03, 0.02]).max() < 1e-12


def test_corrupt_frames_come_first():
    from sim.lighthouse.ootx import frame_bits, encode_payload
    s = load_scene(DEFAULT_SCENE)
    good = len(frame_bits(encode_payload(**s.vlh.stations[1].ootx)))
    for kind, extra in (("crc", good), ("stuffing", 35)):
        d = yaml.safe_load(DEFAULT_SCENE.read_text())
        d["stations"]["B"].update(corrupt_frames=1, corrupt_kind=kind)
        t = d
        import tempfile, pathlib
        with tempfile.TemporaryDirectory() as tmp:
            p = pathlib.Path(tmp) / "s.yaml"
            p.write_text(yaml.safe_dump(t))
            c = load_scene(p)
        assert abs(c.ootx_done_s[1] - s.ootx_done_s[1] - extra / 120) < 1e-9


@pytest.mark.parametrize("edit,field", [
    (lambda d: d.update(durationn_s=3), "durationn_s"),
    (lambda d: d["stations"]["A"]["ootx"].update(id=-1), "stations.A.ootx.id"),
    (lambda d: d["stations"]["A"]["ootx"].update(phase9=1.0), "stations.A.ootx.phase9"),
    (lambda d: d["stations"]["B"].update(corrupt_kind="bits"), "stations.B.corrupt_kind"),
    (lambda d: d["stations"].update(C={}), "stations.C"),
    (lambda d: d["trajectory"][2].update(t=1.0), "trajectory[2].t"),
    (lambda d: d["trajectory"][1].update(position=[0, 0]), "trajectory[1].position"),
    (lambda d: d["object"].update(channels=[0, 1, 2, 3, 4, 5, 6, 64]), "object.channels"),
    (lambda d: d.update(duration_s="long"), "duration_s"),
])
def test_bad_fields_are_named(tmp_path, edit, field):
    with pytest.raises(ConfigError) as e:
        load_scene(_scene(tmp_path, edit))
    assert e.value.field.startswith(field) or field in str(e.value), str(e.value)


def test_hemisphere_object_faces_up():
    o = hemisphere_object(12)
    assert len(o) == 12 and (o.normals[:, 2] > 0.1).all()
    assert abs(abs(o.points).max() - 0.1) < 0.02


def _demo(*args):
    return subprocess.run([sys.executable, "-m", "soc", "demo", *args], cwd=REPO,
                          capture_output=True, text=True, timeout=120)


def test_cli_bad_scene_is_one_line(tmp_path):
    p = _scene(tmp_path, lambda d: d["stations"]["A"].update(look_at=[-1.5, 0.5, 2.5]))
    r = _demo("--scene", str(p), "--out", str(tmp_path / "b"))
    assert r.returncode == 1 and "Traceback" not in r.stderr
    assert r.stderr.strip().splitlines() == [
        f"error: {p}: field 'stations.A.look_at': is the station's own position"]


def test_cli_port_in_use_and_missing_build(tmp_path):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        port = s.getsockname()[1]
        r = _demo("--port", str(port), "--out", str(tmp_path / "none"))   # before any build
    assert r.returncode == 1 and "Traceback" not in r.stderr
    assert f"TCP port {port} on 127.0.0.1 is in use" in r.stderr
    r = _demo("--prebuilt", "--out", str(tmp_path / "none"), "--port", "0x10000")
    assert r.returncode == 2 and "--port" in r.stderr
    r = _demo("--prebuilt", "--out", str(tmp_path / "none"), "--port", str(port))
    assert r.returncode == 1 and "--prebuilt: no Verilator model" in r.stderr
