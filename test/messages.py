"""Messages of one step for the node tests, built with the typed encoders (``typed_encoders.py``)
(tested against the interface contract in ``src/wmr_common/test/test_codec.py``), and what they
carry read back field by field here (not through the nodes' own decoders), so that expectations
come from the messages.

To import this module from a test anywhere in the tree (pytest runs with ``--import-mode=importlib``)::

    sys.path.insert(0, str(Path(__file__).resolve().parents[N] / 'test'))
"""
from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from typed_encoders import encode_odom, encode_reference, encode_wheel_states, time_of
from wmr_common.codec import encode_handover, stamp_ns
from wmr_common.conventions import (Measurement, Reference, Sample, reference_from_fields,
                                    yaw_to_quaternion)

NS = 1_000_000_000
stamp_of = time_of
ns_of = stamp_ns


def seconds(stamp) -> float:
    """Float seconds as the offline runner computes them for a step: integer ns times 1e-9."""
    return ns_of(stamp) * 1e-9


def odom_msg(ns, x, y, yaw, v=0.0, omega=0.0) -> Odometry:
    return encode_odom(ns, (x, y, *yaw_to_quaternion(yaw), v, omega))


def wheels_msg(ns, omega_r=0.0, omega_l=0.0, applied=(0.0, 0.0)) -> JointState:
    return encode_wheel_states(ns, (0.0, 0.0), (omega_r, omega_l), applied)


def hand_over_msg(ns, controller, mode='') -> DiagnosticArray:
    """A /supervisor/handover of step ``ns``: it hands the steps after it to ``controller``."""
    return encode_handover(ns, mode, controller)


def reference_msg(ns, x, y, yaw, progress=0.0, vx=0.0, vy=0.0, yaw_rate=0.0, ax=0.0, ay=0.0,
                  yaw_accel=0.0) -> MultiDOFJointTrajectory:
    sample = Sample(x, y, yaw, vx, vy, yaw_rate, ax, ay, yaw_accel)
    ref = Reference.from_sample(sample, stamp=ns * 1e-9, progress=progress)
    return encode_reference(ns, round(progress * 1e9), ref)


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
