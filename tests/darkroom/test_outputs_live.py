import json
import socket

import numpy as np
import pytest

from software.darkroom.estimators import Pose
from software.darkroom.live import Bus
from software.darkroom.outputs import CsvWriter, JsonlWriter, UdpPoseSender, read_pose_csv
from software.darkroom.scenarios import random_poses, sphere_object, two_stations
from software.darkroom.sim import Simulator, hits_to_samples, static
from software.darkroom.tracker import TrackedPose, Tracker

R, T = random_poses(1, seed=9)[0]
TP = TrackedPose(1.5, "obj", Pose(R, T, 1e-4, 20, "mlpe+refine"))


def test_csv_jsonl(tmp_path):
    c, j = CsvWriter(tmp_path / "p.csv"), JsonlWriter(tmp_path / "p.jsonl")
    c(TP), j(TP)
    c.close(), j.close()
    row = read_pose_csv(tmp_path / "p.csv")[0]
    assert row["object"] == "obj" and row["x"] == pytest.approx(T[0])
    d = json.loads((tmp_path / "p.jsonl").read_text())
    np.testing.assert_allclose(d["position"], T)
    assert d["quaternion"][0] >= 0 and np.linalg.norm(d["quaternion"]) == pytest.approx(1)


def test_udp_pose_stream():
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(2)
    tx = UdpPoseSender("127.0.0.1", rx.getsockname()[1])
    try:
        tx(TP)
        d = json.loads(rx.recv(4096))
        assert d["object"] == "obj" and d["method"] == "mlpe+refine"
    finally:
        tx.close(), rx.close()


def test_bus_topics_from_tracker():
    obj = sphere_object()
    st = two_stations()
    sim = Simulator(st, [obj], {obj.id: static(R, T)})
    tr = Tracker([obj], st, estimator="mlpe", rate_interval=0.1)
    got = {k: [] for k in ("pose", "angles", "rates")}
    for k in got:
        tr.bus.subscribe(k, got[k].append)
    tr.feed_many(hits_to_samples(sim.run(0.0, 0.25)))
    assert len(got["pose"]) >= 5 and len(got["angles"]) > 50 and got["rates"]
    np.testing.assert_allclose(got["pose"][-1]["position"], T, atol=1e-6)
    # each seen sensor/station/axis is swept at 30 Hz
    rates = list(got["rates"][-1]["rates_hz"].values())
    assert np.median(rates) == pytest.approx(30, rel=0.2)


def test_bus_unsubscribe_and_faulty_subscriber():
    b = Bus()
    got = []
    un = b.subscribe("ootx", got.append)
    b.subscribe("ootx", lambda p: 1 / 0)
    b.publish("ootx", {"state": "locked"})
    un()
    b.publish("ootx", {"state": "locked"})
    assert len(got) == 1 and b.errors == 2
    with pytest.raises(ValueError, match="unknown topic"):
        b.subscribe("nope", print)


def test_plot(tmp_path, session):
    from software.darkroom.agreement import compare_poses, track_session
    from software.darkroom.plots import plot_comparison
    ref = session.reference("T20")
    c = compare_poses(track_session(session, "T20", "epnp"), ref)
    out = plot_comparison(tmp_path / "f.png", ref[:, :4], {"epnp": c})
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
