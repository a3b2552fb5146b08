"""The whole system (`make sim`, sim/system.py) end to end on the shared sim model: the
virtual lighthouse pair lights the gateware, whose ESP8266 bridge (-> espudp -> UDP) and OOTX
UART bridge (-> uartpin -> TCP) are the host tracker's only inputs, and a motor steps.

One run (~4 s of light, a few minutes) checks everything: both OOTX frames decoded by the
gateware and forwarded with good CRC to the scene's ids, station B's first frame corrupted
in the scene (its stuffing bit broken) and counted bad by the gateware, never forwarded;
every sensor's angles arrive; the live poses stay within tolerance of the scene's truth while
the object moves; the motor reaches its setpoint."""
import json

import pytest
import yaml

from sim.scene import DEFAULT_SCENE
from tests.soc.conftest import BOARDS, free_port

# The default scene, B's first frame corrupted (B's good frame then ends ~0.3 s after A's)
# and the motion moved after that, so the stations are located from the object at rest.
REST_S, DURATION_S = 3.6, 4.2
POSE_RMSE_MM, POSE_MAX_MM = 2.0, 6.0     # the aim: RMSE <= 2 mm with decoded calibration


@pytest.fixture(scope="module")
def run(sim_build, tmp_path_factory):
    from sim.system import run_system
    d = yaml.safe_load(DEFAULT_SCENE.read_text())
    d["stations"]["B"].update(corrupt_frames=1, corrupt_kind="stuffing")
    d["duration_s"] = DURATION_S
    d["trajectory"] = [{"t": 0.0, "position": [0, 0, 0]}, {"t": REST_S, "position": [0, 0, 0]},
                       {"t": 3.9, "position": [0.05, 0.02, 0.02], "rotation_deg": [6, 15, 0]},
                       {"t": DURATION_S, "position": [0.0, 0.03, 0.04], "rotation_deg": [-4, -8, 3]}]
    tmp = tmp_path_factory.mktemp("system")
    scene = tmp / "scene.yaml"
    scene.write_text(yaml.safe_dump(d))
    summ = run_system(sim_build, scene, boards=BOARDS, results=tmp / "out", port=free_port(),
                      esp_port=free_port(), ootx_port=free_port(), prebuilt=True,
                      log=print)
    assert json.loads((tmp / "out" / "summary.json").read_text()) == json.loads(json.dumps(summ))
    return summ, tmp / "out"


def test_ootx_decoded_to_the_scene_ids_and_corrupt_frame_counted(run):
    summ, _ = run
    a, b = summ["ootx"]["A"], summ["ootx"]["B"]
    assert a["decoded_id"] == a["scene_id"] == 0x0AA54F65
    assert b["decoded_id"] == b["scene_id"] == 0xF77E21F3
    assert (a["gateware_good"], a["gateware_bad"]) == (1, 0)
    assert (b["gateware_good"], b["gateware_bad"]) == (1, 1)     # the corrupted one: bad, not used
    assert a["host_frames"] == b["host_frames"] == 1             # only good frames reach the host
    assert summ["udp"].get("bad_length", 0) == summ["udp"].get("bad_magic", 0) == 0


def test_every_sensor_gets_angles(run):
    summ, _ = run
    rates = summ["angle_rate_hz"]
    assert len(rates) == summ["sensors"] == 8
    # 4 sweeps x 30 Hz; a sensor facing away from one station gets only the other's 60 Hz
    assert all(40 <= r <= 121 for r in rates.values()), rates


def test_live_poses_follow_the_truth(run):
    summ, out = run
    assert summ["located_at_s"] is not None and summ["located_at_s"] < REST_S
    assert summ["moving_poses"] >= 10           # 0.6 s of motion at 30 poses/s
    assert summ["pose_rmse_mm"] <= POSE_RMSE_MM, summ
    assert summ["pose_max_mm"] <= POSE_MAX_MM, summ
    assert 0 < summ["light_to_pose_ms_mean"] < 40
    for name in ("trajectory.png", "error.png", "motor_step.png"):
        assert (out / name).stat().st_size > 10_000


def test_motor_reaches_its_setpoint(run):
    step = run[0]["motor_step"]
    assert step is not None
    assert abs(step["final_error"]) <= 0.02 * step["target"], step
    assert step["rise_10_90_ms"] is not None and step["rise_10_90_ms"] < 100
