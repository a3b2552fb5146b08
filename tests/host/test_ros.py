"""The ROS 1 node with a REAL roscore (Debian's ROS 1, started here on a free port on
127.0.0.1 and killed at the end) against the behavioural MN model: joint_states carries the
model's values, motor_command moves a model motor, the DarkRoom replay's tracked object
appears as a tf frame and a PoseStamped."""
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from software.darkroom.data import DEFAULT_JSON, DEFAULT_REC
from software.host.mnmodel import MNModel

ROOT = Path(__file__).resolve().parents[2]
# Debian's rospy (Python 3.11 era) uses notifyAll / logger.warn: not this project's to fix
pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning:rospy")

if not shutil.which("roscore"):
    pytest.skip("roscore not installed (scripts/setup.sh installs Debian's ROS 1)",
                allow_module_level=True)
if not DEFAULT_REC.exists():
    pytest.skip(f"no DarkRoom recording at {DEFAULT_REC}", allow_module_level=True)


def _free_tcp_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def _stop(proc, sig=signal.SIGINT, group=False):
    if proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, sig) if group else proc.send_signal(sig)
        proc.wait(timeout=15)
    except (subprocess.TimeoutExpired, ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL) if group else proc.kill()
        proc.wait(timeout=5)


@pytest.fixture(scope="module")
def ros(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ros")
    port = _free_tcp_port()
    env = {"ROS_MASTER_URI": f"http://127.0.0.1:{port}", "ROS_IP": "127.0.0.1",
           "ROS_HOME": str(tmp), "ROS_LOG_DIR": str(tmp)}
    os.environ.update(env)            # for this process's own rospy node
    env = {**os.environ, **env, "PYTHONPATH": str(ROOT)}
    core = subprocess.Popen(["roscore", "-p", str(port)], env=env, cwd=tmp,
                            stdout=open(tmp / "roscore.log", "w"), stderr=subprocess.STDOUT,
                            start_new_session=True)     # its own group: rosmaster, rosout too
    node = mn = None
    path_before = list(sys.path)
    try:
        from software.host.ros import import_rospy
        rospy = import_rospy()
        import rosgraph
        end = time.monotonic() + 60
        while not rosgraph.is_master_online():
            assert core.poll() is None and time.monotonic() < end, \
                (tmp / "roscore.log").read_text()[-2000:]
            time.sleep(0.2)
        mn = MNModel(port=0, nodes=(1, 2, 3, 4, 5), period_s=0.001, tau_s=0.005).start()
        node = subprocess.Popen(
            [sys.executable, "-m", "software.host", "ros", "--port", str(mn.address[1]),
             "--darkroom", "recording", "--darkroom-file", str(DEFAULT_REC),
             "--darkroom-json", str(DEFAULT_JSON), "--watchdog-ms", "1000",  # busy CI
             "--darkroom-speed", "2"], env=env, cwd=ROOT,
            stdout=open(tmp / "node.log", "w"), stderr=subprocess.STDOUT)
        rospy.init_node("test_host_ros", anonymous=True, disable_signals=True)
        yield rospy, mn, node, tmp
    finally:
        if node is not None:
            _stop(node)
        if mn is not None:
            mn.stop()
        if "rospy" in sys.modules:     # before the master goes: it unregisters cleanly
            sys.modules["rospy"].signal_shutdown("tests done")
        _stop(core, group=True)
        sys.path[:] = path_before      # later test modules do not see Debian's packages


def _joint_states(rospy, timeout=30):
    from sensor_msgs.msg import JointState
    return rospy.wait_for_message("/joint_states", JointState, timeout=timeout)


def test_joint_states_carry_the_model(ros):
    rospy, mn, node, tmp = ros
    msg = _joint_states(rospy)
    assert msg.name == [f"cn{n}_m{m}" for n in range(1, 6) for m in range(12)]
    assert len(msg.position) == len(msg.velocity) == len(msg.effort) == 60
    assert abs(msg.header.stamp.to_sec() - time.time()) < 5


def _publish_command(rospy, names, positions):
    from sensor_msgs.msg import JointState
    pub = rospy.Publisher("/motor_command", JointState, queue_size=1)
    end = time.monotonic() + 20
    while pub.get_num_connections() == 0:
        assert time.monotonic() < end, "the node never subscribed to /motor_command"
        time.sleep(0.05)
    msg = JointState()
    msg.name, msg.position = names, positions
    pub.publish(msg)


def _until(pred, timeout=10):
    end = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > end:
            return False
        time.sleep(0.02)
    return True


def test_command_moves_a_model_motor(ros):
    rospy, mn, node, tmp = ros
    _publish_command(rospy, ["cn2_m5", "cn4_m11"], [700.0, -300.0])
    assert _until(lambda: mn.state(2, 5)[:2] == (0, 700) and mn.state(4, 11)[:2] == (0, -300)), \
        (tmp / "node.log").read_text()[-2000:]
    # the motor moved in the model, and the node reports where the model has it
    assert _until(lambda: abs(mn.state(2, 5)[2] - 700) < 1)

    def reported():
        msg = _joint_states(rospy)
        k = msg.name.index("cn2_m5")
        return abs(msg.position[k] - 700) <= 1 and abs(msg.position[msg.name.index("cn4_m11")]
                                                       + 300) <= 1
    assert _until(reported)


def test_mode_parameter_and_bad_command(ros):
    rospy, mn, node, tmp = ros
    rospy.set_param("/roboy_mn/mode", "velocity")
    try:
        _publish_command(rospy, ["cn1_m1"], [50.0])
        assert _until(lambda: mn.state(1, 1)[:2] == (1, 50))
        before = mn.accepted
        _publish_command(rospy, ["cn1_m2", "elbow"], [1.0, 2.0])   # whole or nothing
        time.sleep(0.5)
        assert mn.state(1, 2)[:2] == (255, 0) and node.poll() is None
        assert mn.accepted > before      # keep-alives still flow
    finally:
        rospy.set_param("/roboy_mn/mode", "position")


def test_darkroom_tf_and_pose(ros):
    rospy, mn, node, tmp = ros
    import tf2_ros
    from geometry_msgs.msg import PoseStamped

    from software.darkroom.agreement import load_libsurvive_session
    buf = tf2_ros.Buffer()
    tf2_ros.TransformListener(buf)
    tf = buf.lookup_transform("world", "HMD", rospy.Time(0), rospy.Duration(40))
    p = tf.transform.translation
    assert abs(p.x) < 5 and abs(p.y) < 5 and abs(p.z) < 5
    q = tf.transform.rotation
    assert abs(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2 - 1) < 1e-6
    station = buf.lookup_transform("world", "lighthouse_A", rospy.Time(0), rospy.Duration(5))
    a = load_libsurvive_session(DEFAULT_REC, DEFAULT_JSON).stations[0]
    t = station.transform.translation
    assert [t.x, t.y, t.z] == pytest.approx(list(a.t), abs=1e-9)
    pose = rospy.wait_for_message("/darkroom/T20", PoseStamped, timeout=30)
    assert pose.header.frame_id == "world"
    st = rospy.wait_for_message("/darkroom/lighthouse_B", PoseStamped, timeout=5)  # latched
    assert st.header.frame_id == "world"
