"""ROS 1 node of the PC side (``python -m software.host ros``), on Debian's ROS 1 packages.

Topics (standard message types only):

- ``joint_states`` (sensor_msgs/JointState, at ``--rate`` Hz while feedback comes in;
  nothing while the MN is silent): every motor of the MN's feedback as joint
  ``cn<node>_m<motor>``; position, velocity, effort = the motor's
  current (MyoControl units); header.stamp = when the newest feedback datagram arrived.
- ``motor_command`` (sensor_msgs/JointState, subscribed): ``name`` lists joints
  (``cn1_m3``), ``position`` their setpoints in the mode's unit; the mode is the private
  parameter ``~mode`` (position, velocity, displacement, pwm, disable; read at every message,
  so ``rosparam set /roboy_mn/mode velocity`` switches it). A message is sent to the MN whole
  or not at all (a bad name or value: nothing is sent, a warning is logged).
- DarkRoom (with ``--darkroom REC``): tf ``world`` -> ``lighthouse_A``/``_B`` (static) and
  ``world`` -> ``<object id>`` per tracked pose, and the same as geometry_msgs/PoseStamped on
  ``darkroom/lighthouse_A`` (latched) and ``darkroom/<object id>``. Poses come from
  :mod:`software.darkroom`'s Tracker fed with a libsurvive recording at recorded speed
  (``--darkroom-speed``), looping.

rospy and the message packages live in Debian's /usr/lib/python3/dist-packages, outside the
project's venv: :func:`import_rospy` appends that directory to *this process's* sys.path (after
the venv's own site-packages, so the venv's pinned numpy/yaml win and nothing in the venv
changes). ``ROS_DIST_PACKAGES`` overrides the directory.
"""
from __future__ import annotations

import os
import re
import sys
import threading
import time

from .client import Client, HostError, entry, mode_number

DIST_PACKAGES = "/usr/lib/python3/dist-packages"
JOINT = re.compile(r"^cn(\d+)_m(\d+)$")


def import_rospy():
    """rospy, from the venv if it has one, else from Debian's dist-packages (appended)."""
    try:
        import rospy
        return rospy
    except ImportError:
        pass
    d = os.environ.get("ROS_DIST_PACKAGES", DIST_PACKAGES)
    if os.path.isdir(d) and d not in sys.path:
        sys.path.append(d)
    try:
        import rospy
    except ImportError as e:
        raise HostError(f"rospy not found ({e}): install Debian's ROS 1 packages "
                        f"(scripts/setup.sh)") from None
    return rospy


def joint_name(node, motor):
    return f"cn{node}_m{motor}"


def parse_command(names, setpoints, mode):
    """A JointState command -> checked protocol entries (ValueError naming the bad one)."""
    if len(names) != len(setpoints):
        raise ValueError(f"{len(names)} names but {len(setpoints)} positions")
    out = []
    for name, sp in zip(names, setpoints):
        m = JOINT.match(name)
        if not m:
            raise ValueError(f"joint {name!r}: not cn<node>_m<motor>")
        if sp != sp or abs(sp) > 2 ** 31:
            raise ValueError(f"joint {name}: setpoint {sp} not an int32")
        out.append(entry(int(m[1]), int(m[2]), mode, int(round(sp))))
    return out


class MotorBridge:
    """Feedback -> joint_states, motor_command -> the MN (client: a started Client)."""

    def __init__(self, rospy, client, rate_hz=100.0, mode="position"):
        from sensor_msgs.msg import JointState
        self.rospy, self.client, self.JointState = rospy, client, JointState
        mode_number(mode)
        self.default_mode = mode
        self.latest = {}            # (node, motor) -> protocol.Motor
        self.t_rx, self._fresh = None, False
        self.commands = self.bad_commands = 0
        self._lock = threading.Lock()
        self.pub = rospy.Publisher("joint_states", JointState, queue_size=10)
        self.sub = rospy.Subscriber("motor_command", JointState, self.on_command, queue_size=10)
        threading.Thread(target=self._receive, name="feedback", daemon=True).start()
        self.timer = rospy.Timer(rospy.Duration(1.0 / rate_hz), self._publish)

    def _receive(self):
        while not self.rospy.is_shutdown():
            try:
                s = self.client.recv(0.5)
            except HostError:
                return                # socket closed at shutdown
            if s is None:
                continue
            with self._lock:
                self.latest.update(s.motors())
                self.t_rx, self._fresh = s.t_rx, True

    def _publish(self, _event):
        with self._lock:
            if not self._fresh:       # MN silent: no new message rather than old values anew
                return
            self._fresh = False
            keys = sorted(self.latest)
            ms = [self.latest[k] for k in keys]
            t = self.t_rx
        msg = self.JointState()
        msg.header.stamp = self.rospy.Time.from_sec(t)
        msg.name = [joint_name(*k) for k in keys]
        msg.position = [float(m.position) for m in ms]
        msg.velocity = [float(m.velocity) for m in ms]
        msg.effort = [float(m.current) for m in ms]
        self.pub.publish(msg)

    def on_command(self, msg):
        mode = self.rospy.get_param("~mode", self.default_mode)
        try:
            es = parse_command(list(msg.name), list(msg.position), mode)
            if es:
                self.client.set_many(es)
            self.commands += 1
        except (ValueError, HostError) as e:
            self.bad_commands += 1
            self.rospy.logwarn(f"motor_command not sent: {e}")


def _topic(name):
    return re.sub(r"\W", "_", name)


class DarkroomBridge:
    """A libsurvive recording replayed through software.darkroom's Tracker -> tf + PoseStamped."""

    def __init__(self, rospy, rec, json_path=None, speed=1.0, frame="world"):
        import tf2_ros
        from geometry_msgs.msg import PoseStamped, TransformStamped

        from software.darkroom.agreement import load_libsurvive_session
        self.rospy, self.frame, self.speed = rospy, frame, speed
        self.PoseStamped, self.TransformStamped = PoseStamped, TransformStamped
        self.sess = load_libsurvive_session(rec, json_path)
        self.tf = tf2_ros.TransformBroadcaster()
        self.static_tf = tf2_ros.StaticTransformBroadcaster()
        self.pubs = {}
        self.published = 0
        from scipy.spatial.transform import Rotation
        statics = []
        for st in self.sess.stations:
            x, y, z, w = Rotation.from_matrix(st.R).as_quat()
            child = f"lighthouse_{st.name}"
            statics.append(self._transform(child, st.t, (w, x, y, z)))
            self._pub(child, latch=True).publish(self._pose(st.t, (w, x, y, z)))
        self.static_tf.sendTransform(statics)
        threading.Thread(target=self._replay, name="darkroom", daemon=True).start()

    def _pub(self, name, latch=False):
        if name not in self.pubs:
            self.pubs[name] = self.rospy.Publisher(f"darkroom/{_topic(name)}", self.PoseStamped,
                                                   queue_size=10, latch=latch)
        return self.pubs[name]

    def _pose(self, p, q):
        msg = self.PoseStamped()
        msg.header.stamp, msg.header.frame_id = self.rospy.Time.now(), self.frame
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = map(float, p)
        o = msg.pose.orientation
        o.w, o.x, o.y, o.z = map(float, q)
        return msg

    def _transform(self, child, p, q):
        t = self.TransformStamped()
        t.header.stamp, t.header.frame_id = self.rospy.Time.now(), self.frame
        t.child_frame_id = child
        t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = \
            map(float, p)
        r = t.transform.rotation
        r.w, r.x, r.y, r.z = map(float, q)
        return t

    def on_pose(self, payload):
        obj, p, q = payload["object"], payload["position"], payload["quaternion"]
        self.tf.sendTransform(self._transform(_topic(obj), p, q))
        self._pub(obj).publish(self._pose(p, q))
        self.published += 1

    def _replay(self):
        from software.darkroom.tracker import Tracker
        devs = sorted(self.sess.samples)
        merged = sorted((float(r.t), d, int(r.sensor), int(r.station), int(r.axis),
                         float(r.angle)) for d in devs for r in self.sess.samples[d])
        while not self.rospy.is_shutdown():       # loop the recording, a fresh track each time
            tr = Tracker([self.sess.objects[d] for d in devs], self.sess.stations,
                         estimator="auto")
            tr.bus.subscribe("pose", self.on_pose)
            t0, w0, i = merged[0][0], time.monotonic(), 0
            while i < len(merged) and not self.rospy.is_shutdown():
                now = t0 + (time.monotonic() - w0) * self.speed
                j = i
                while j < len(merged) and merged[j][0] <= now:
                    j += 1
                if j > i:
                    tr.feed_many(merged[i:j])
                    i = j
                else:
                    time.sleep(0.002)


def add_arguments(p):
    p.add_argument("--rate", type=float, default=100.0,
                   help="joint_states publish rate in Hz (default 100)")
    p.add_argument("--mode", default="position",
                   help="default of the ~mode parameter: the mode of motor_command setpoints "
                        "(default position)")
    p.add_argument("--darkroom", default=None, metavar="REC",
                   help="libsurvive recording (.rec/.rec.gz) to replay through the DarkRoom "
                        "tracker as tf + PoseStamped (default: none)")
    p.add_argument("--darkroom-json", default=None,
                   help="its .json (stations; default: found beside REC)")
    p.add_argument("--darkroom-speed", type=float, default=1.0,
                   help="replay speed (default 1.0: recorded time)")
    p.add_argument("--frame", default="world", help="tf parent frame (default world)")
    p.add_argument("--name", default="roboy_mn", help="ROS node name (default roboy_mn)")


def main(a):
    if a.rate <= 0 or a.darkroom_speed <= 0:
        raise ValueError(f"--rate {a.rate} / --darkroom-speed {a.darkroom_speed}: must be > 0")
    mode_number(a.mode)
    rospy = import_rospy()
    import rosgraph
    if not rosgraph.is_master_online():
        raise HostError(f"no ROS master at {rosgraph.get_master_uri()} (start roscore, or set "
                        f"ROS_MASTER_URI)")
    from .cli import _hostport
    c = Client(a.mn, a.port, bind=_hostport(a.bind, "--bind"), watchdog_ms=a.watchdog_ms,
               feedback_every=a.every)
    rospy.init_node(a.name, argv=sys.argv[:1])
    c.wait_ack(c.keepalive(), a.timeout)       # the MN answers before we advertise anything
    c.start_keepalive()
    rospy.on_shutdown(c.close)
    MotorBridge(rospy, c, a.rate, a.mode)
    if a.darkroom:
        DarkroomBridge(rospy, a.darkroom, a.darkroom_json, a.darkroom_speed, a.frame)
    rospy.loginfo(f"{a.name}: MN {c.mn[0]}:{c.mn[1]}" +
                  (f", DarkRoom replay of {a.darkroom}" if a.darkroom else ""))
    rospy.spin()
    return 0
