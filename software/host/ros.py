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
- DarkRoom (with ``--darkroom KIND``): tf ``world`` -> ``lighthouse_A``/``_B`` (static) and
  ``world`` -> ``<object id>`` per tracked pose, and the same as geometry_msgs/PoseStamped on
  ``darkroom/lighthouse_A`` (latched) and ``darkroom/<object id>``. The source is one of the
  dashboard's (software/dashboard/sources.py): a libsurvive recording or a .drec replayed
  through :mod:`software.darkroom`'s Tracker (looping, ``--darkroom-speed``), the host
  simulator, or a board's live streams (LiveSession: OOTX, stations located, tracking).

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

from .client import Client, HostError, entry, mode_number

DIST_PACKAGES = "/usr/lib/python3/dist-packages"
JOINT = re.compile(r"^cn(\d+)_m(\d+)$")
DARKROOM_SOURCES = ("recording", "drec", "sim", "live")   # the dashboard's kinds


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
    """A DarkRoom source (software/dashboard/sources.py: a recording replayed through the
    tracker, the host simulator, or a board's live streams) -> tf + PoseStamped. Stations are
    published (static tf, latched poses) once the source knows them (a live session locates
    them first) and again if they change."""

    def __init__(self, rospy, source, frame="world"):
        import tf2_ros
        from geometry_msgs.msg import PoseStamped, TransformStamped
        self.rospy, self.src, self.frame = rospy, source, frame
        self.PoseStamped, self.TransformStamped = PoseStamped, TransformStamped
        self.tf = tf2_ros.TransformBroadcaster()
        self.static_tf = tf2_ros.StaticTransformBroadcaster()
        self.pubs = {}
        self.published = 0
        self._stations = None
        source.bus.subscribe("pose", self.on_pose)
        source.start()
        self.timer = rospy.Timer(rospy.Duration(0.5), self._watch)
        self._watch(None)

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

    def _watch(self, _event):
        if self.src.error:                 # the source thread died: say it once
            self.rospy.logerr(f"DarkRoom source: {self.src.error}")
            self.src.error = None
        st = self.src.stations
        if not st or st is self._stations:
            return
        from scipy.spatial.transform import Rotation
        self._stations, statics = st, []
        for s in st:
            x, y, z, w = Rotation.from_matrix(s.R).as_quat()
            child = f"lighthouse_{s.name}"
            statics.append(self._transform(child, s.t, (w, x, y, z)))
            self._pub(child, latch=True).publish(self._pose(s.t, (w, x, y, z)))
        self.static_tf.sendTransform(statics)

    def on_pose(self, payload):
        obj, p, q = payload["object"], payload["position"], payload["quaternion"]
        self.tf.sendTransform(self._transform(_topic(obj), p, q))
        self._pub(obj).publish(self._pose(p, q))
        self.published += 1


def darkroom_source(a):
    """The dashboard's source for the ``--darkroom*`` options (one definition of the kinds)."""
    import argparse

    from software.dashboard.__main__ import make_source
    from software.darkroom.errors import DarkRoomError
    from .cli import _hostport
    try:
        src = make_source(argparse.Namespace(
            source=a.darkroom, file=a.darkroom_file, json=a.darkroom_json,
            objects=a.darkroom_objects, stations=a.darkroom_stations, motion="wander",
            udp=_hostport(a.darkroom_udp, "--darkroom-udp"), ootx=a.darkroom_ootx))
    except (DarkRoomError, OSError) as e:
        # the dashboard's messages name its own options: say ours
        msg = re.sub(r"--(source|file|objects|stations|json)\b",
                     lambda m: "--darkroom" if m[1] == "source" else f"--darkroom-{m[1]}",
                     str(e))
        raise HostError(f"--darkroom {a.darkroom}: {msg}") from None
    src.speed = a.darkroom_speed       # replays only; the others run in real time
    return src


def add_arguments(p):
    p.add_argument("--rate", type=float, default=100.0,
                   help="joint_states publish rate in Hz (default 100)")
    p.add_argument("--mode", default="position",
                   help="default of the ~mode parameter: the mode of motor_command setpoints "
                        "(default position)")
    p.add_argument("--darkroom", default=None, choices=DARKROOM_SOURCES,
                   help="publish DarkRoom poses from: recording (a libsurvive .rec.gz replayed "
                        "through the tracker), drec (a .drec), sim (the host simulator), live "
                        "(a board's UDP words + OOTX UART) (default: none)")
    p.add_argument("--darkroom-file", default=None,
                   help="recording/drec: the file (default for recording: the shared one)")
    p.add_argument("--darkroom-json", default=None,
                   help="recording: its .rec.json (default: found beside it)")
    p.add_argument("--darkroom-objects", default=None,
                   help="drec/sim/live: object config (default: the source's own; live needs it)")
    p.add_argument("--darkroom-stations", default=None,
                   help="drec: stations file (default: the .drec header's)")
    p.add_argument("--darkroom-udp", default="127.0.0.1:5005",
                   help="live: where the words arrive (default 127.0.0.1:5005, the virtual "
                        "ESP8266's; the MN model on the same PC then needs another --port)")
    p.add_argument("--darkroom-ootx", default=None,
                   help="live: OOTX UART bridge URL (default: none)")
    p.add_argument("--darkroom-speed", type=float, default=1.0,
                   help="recording/drec replay speed (default 1.0: recorded time)")
    p.add_argument("--frame", default="world", help="tf parent frame (default world)")
    p.add_argument("--name", default="roboy_mn", help="ROS node name (default roboy_mn)")


def main(a):
    if a.rate <= 0 or a.darkroom_speed <= 0:
        raise ValueError(f"--rate {a.rate} / --darkroom-speed {a.darkroom_speed}: must be > 0")
    mode_number(a.mode)
    src = darkroom_source(a) if a.darkroom else None    # a bad file: said before ROS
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
    if src is not None:
        DarkroomBridge(rospy, src, a.frame)
        rospy.on_shutdown(src.stop)
    rospy.loginfo(f"{a.name}: MN {c.mn[0]}:{c.mn[1]}" +
                  (f", DarkRoom {src.name}" if src is not None else ""))
    rospy.spin()
    return 0
