"""The graph's per-step messages as typed rclpy messages, for the tests: the nodes write these as
bytes (``wmr_common.codec``'s ``*_bytes`` functions), and ``src/wmr_common/test/test_codec.py``
checks that rclpy serialises each typed message here to exactly those bytes and that the decoders
read both the same. The messages of one step for the node tests (``messages.py``) are built here.

To import this module from a test anywhere in the tree (pytest runs with ``--import-mode=importlib``)::

    sys.path.insert(0, str(Path(__file__).resolve().parents[N] / 'test'))
"""
from __future__ import annotations

from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Transform, Twist
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from wmr_common.codec import HARDWARE_ID, REFERENCE_JOINT, SUPERVISOR_STATUS, SupervisorState, set_stamp
from wmr_common.codec.supervisor_state import _state_message, _state_pairs
from wmr_common.conventions import BASE_FRAME, ODOM_FRAME, WHEEL_JOINTS, Reference, reference_fields


def time_of(ns: int) -> Time:
    """A new builtin_interfaces/Time of ``ns`` nanoseconds."""
    return set_stamp(Time(), ns)


def encode_odom(ns: int, fields, msg: Odometry | None = None) -> Odometry:
    """/odom at ``ns`` for the plant's ``fields`` (x, y, qx, qy, qz, qw, v, omega:
    ``wmr_dynamics_sim.model.odom_fields``): pose of P_o in ``odom``, twist in ``base_link``."""
    if msg is None:
        msg = Odometry()
        msg.header.frame_id = ODOM_FRAME
        msg.child_frame_id = BASE_FRAME
    x, y, qx, qy, qz, qw, v, omega = fields
    set_stamp(msg.header.stamp, ns)
    pose = msg.pose.pose
    pose.position.x, pose.position.y = x, y
    q = pose.orientation
    q.x, q.y, q.z, q.w = qx, qy, qz, qw
    msg.twist.twist.linear.x = v
    msg.twist.twist.angular.z = omega
    return msg


def new_reference_message() -> MultiDOFJointTrajectory:
    """An empty /reference: frame ``odom``, joint ``reference``, one point with one transform,
    velocity and acceleration."""
    msg = MultiDOFJointTrajectory()
    msg.header.frame_id = ODOM_FRAME
    msg.joint_names = [REFERENCE_JOINT]
    point = MultiDOFJointTrajectoryPoint()
    point.transforms = [Transform()]
    point.velocities = [Twist()]
    point.accelerations = [Twist()]
    point.time_from_start = Duration()
    msg.points = [point]
    return msg


def encode_reference(ns: int, progress_ns: int, ref: Reference,
                     msg: MultiDOFJointTrajectory | None = None) -> MultiDOFJointTrajectory:
    """/reference at ``ns``: the point's transform is the reference pose of P_c (yaw = path
    heading), its velocity (linear x, y; angular z = heading rate) and acceleration, and
    ``time_from_start`` the progress ``progress_ns``."""
    if msg is None:
        msg = new_reference_message()
    x, y, qx, qy, qz, qw, vx, vy, yaw_rate, ax, ay, yaw_accel = reference_fields(ref)
    set_stamp(msg.header.stamp, ns)
    point = msg.points[0]
    tr = point.transforms[0]
    tr.translation.x, tr.translation.y = x, y
    r = tr.rotation
    r.x, r.y, r.z, r.w = qx, qy, qz, qw
    vel, acc = point.velocities[0], point.accelerations[0]
    vel.linear.x, vel.linear.y, vel.angular.z = vx, vy, yaw_rate
    acc.linear.x, acc.linear.y, acc.angular.z = ax, ay, yaw_accel
    set_stamp(point.time_from_start, progress_ns)
    return msg


def encode_wheel_states(ns: int, angles, rates, efforts, msg: JointState | None = None) -> JointState:
    """/wheel_states at ``ns``: per joint (right, left) the angle [rad], the rate [rad/s] and the
    torque applied over the period that ended at ``ns`` [N m]."""
    if msg is None:
        msg = JointState()
        msg.name = list(WHEEL_JOINTS)
    set_stamp(msg.header.stamp, ns)
    msg.position = [float(angles[0]), float(angles[1])]
    msg.velocity = [float(rates[0]), float(rates[1])]
    msg.effort = [float(efforts[0]), float(efforts[1])]
    return msg


def encode_torque_command(ns: int, tau_r: float, tau_l: float,
                          msg: JointState | None = None) -> JointState:
    """/wheel_torque_cmd answering the step stamped ``ns``: effort = [tau_r, tau_l] N m."""
    if msg is None:
        msg = JointState()
        msg.name = list(WHEEL_JOINTS)
    set_stamp(msg.header.stamp, ns)
    msg.effort = [float(tau_r), float(tau_l)]
    return msg


def supervisor_state_message(state: SupervisorState) -> DiagnosticArray:
    """The same /supervisor/state as a typed DiagnosticArray (for hand-made messages)."""
    status = DiagnosticStatus()
    status.level = DiagnosticStatus.ERROR if state.fault is not None else DiagnosticStatus.OK
    status.name = SUPERVISOR_STATUS
    status.hardware_id = HARDWARE_ID
    status.message = _state_message(state)
    status.values = [KeyValue(key=key, value=value) for key, value in _state_pairs(state)]
    msg = DiagnosticArray()
    set_stamp(msg.header.stamp, state.stamp_ns)
    msg.status = [status]
    return msg
