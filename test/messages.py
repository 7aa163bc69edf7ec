"""Hand-made messages of one step for the node tests, and what they carry read back field by field
(not through the nodes' own conversions), so that expectations come from the messages.

To import this module from a test anywhere in the tree (pytest runs with ``--import-mode=importlib``)::

    sys.path.insert(0, str(Path(__file__).resolve().parents[N] / 'test'))
"""
from __future__ import annotations

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Transform, Twist
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from wmr_common.conventions import Measurement, reference_from_fields, yaw_to_quaternion

NS = 1_000_000_000


def stamp_of(ns: int) -> Time:
    return Time(sec=ns // NS, nanosec=ns % NS)


def ns_of(stamp) -> int:
    return stamp.sec * NS + stamp.nanosec


def seconds(stamp) -> float:
    """Float seconds as the offline runner computes them for a step: integer ns times 1e-9."""
    return ns_of(stamp) * 1e-9


def odom_msg(ns, x, y, yaw, v=0.0, omega=0.0) -> Odometry:
    msg = Odometry()
    msg.header.stamp = stamp_of(ns)
    msg.header.frame_id, msg.child_frame_id = 'odom', 'base_link'
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    q = msg.pose.pose.orientation
    q.x, q.y, q.z, q.w = yaw_to_quaternion(yaw)
    msg.twist.twist.linear.x, msg.twist.twist.angular.z = v, omega
    return msg


def wheels_msg(ns, omega_r=0.0, omega_l=0.0, applied=(0.0, 0.0)) -> JointState:
    msg = JointState(name=['right_wheel_joint', 'left_wheel_joint'], position=[0.0, 0.0],
                     velocity=[omega_r, omega_l], effort=list(applied))
    msg.header.stamp = stamp_of(ns)
    return msg


def hand_over_msg(ns, controller) -> DiagnosticArray:
    """A /supervisor/state of step ``ns`` with only ``next_controller``: it hands the next step
    to ``controller``."""
    msg = DiagnosticArray()
    msg.header.stamp = stamp_of(ns)
    msg.status = [DiagnosticStatus(name='supervisor', values=[
        KeyValue(key='next_controller', value=controller)])]
    return msg


def reference_msg(ns, x, y, yaw, progress=0.0, vx=0.0, vy=0.0, yaw_rate=0.0, ax=0.0, ay=0.0,
                  yaw_accel=0.0) -> MultiDOFJointTrajectory:
    msg = MultiDOFJointTrajectory()
    msg.header.stamp = stamp_of(ns)
    msg.header.frame_id = 'odom'
    msg.joint_names = ['reference']
    point = MultiDOFJointTrajectoryPoint()
    pose = Transform()
    pose.translation.x, pose.translation.y = x, y
    r = pose.rotation
    r.x, r.y, r.z, r.w = yaw_to_quaternion(yaw)
    vel, acc = Twist(), Twist()
    vel.linear.x, vel.linear.y, vel.angular.z = vx, vy, yaw_rate
    acc.linear.x, acc.linear.y, acc.angular.z = ax, ay, yaw_accel
    point.transforms, point.velocities, point.accelerations = [pose], [vel], [acc]
    point.time_from_start.sec = int(progress)
    point.time_from_start.nanosec = round((progress - int(progress)) * 1e9)
    msg.points = [point]
    return msg


def inputs(odom: Odometry, ref: MultiDOFJointTrajectory):
    """The (Measurement, Reference) the two messages carry, read field by field here."""
    stamp = seconds(odom.header.stamp)
    p, q = odom.pose.pose.position, odom.pose.pose.orientation
    m = Measurement.from_odom_fields(stamp, p.x, p.y, q.x, q.y, q.z, q.w,
                                     odom.twist.twist.linear.x, odom.twist.twist.angular.z)
    pt = ref.points[0]
    t, r = pt.transforms[0].translation, pt.transforms[0].rotation
    v, a = pt.velocities[0], pt.accelerations[0]
    return m, reference_from_fields(stamp, seconds(pt.time_from_start), False, t.x, t.y,
                                    r.x, r.y, r.z, r.w, v.linear.x, v.linear.y, v.angular.z,
                                    a.linear.x, a.linear.y, a.angular.z)
