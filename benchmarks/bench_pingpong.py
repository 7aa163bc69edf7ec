"""The floor that cannot be avoided: one middleware round trip between two processes, the control
loop's hot path and nothing else (``scripts/benchmark.sh``).

``ping`` stands for the plant: it publishes a nav_msgs/Odometry stamped t_k on ``odom`` and waits
for the sensor_msgs/JointState answering that stamp on ``wheel_torque_cmd``, then the next step;
``pong`` stands for the controller: it answers each ``odom`` with a ``wheel_torque_cmd`` of the same
stamp. The same message types and QoS (``STEP_QOS``) as the graph, the EventsExecutor, nodes
without parameter services, and, as the graph's nodes do, messages published as the codec's bytes
and taken raw (the answer reads the stamp from the bytes); with ``--typed`` (both roles), as
rclpy's typed messages instead (built, serialised and deserialised by rclpy: what a plain rclpy
node pays). The mean round trip over ``--steps`` steps is printed as JSON:
``{"round_trip_ms": ..., "steps": ...}``.

    python benchmarks/bench_pingpong.py --role pong [--typed] &
    python benchmarks/bench_pingpong.py --role ping --steps 5000 [--typed]
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import rclpy
from nav_msgs.msg import Odometry
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.task import Future
from sensor_msgs.msg import JointState

from wmr_common.codec import leading_stamp_ns, odom_bytes, torque_command_bytes
from wmr_common.node_support import STEP_QOS

PERIOD_NS = 1_000_000
_FIELDS = (0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0)


def _stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class Ping(Node):
    def __init__(self, steps: int, typed: bool = False):
        super().__init__('pingpong_ping', start_parameter_services=False, enable_rosout=False)
        self.steps, self.k, self.started, self.finished = steps, 0, None, None
        self.typed = typed
        self.odom = self.create_publisher(Odometry, 'odom', STEP_QOS)
        self.create_subscription(JointState, 'wheel_torque_cmd', self.on_answer, STEP_QOS,
                                 raw=not typed)

    def ready(self) -> bool:
        return self.odom.get_subscription_count() > 0 and self.count_publishers('wheel_torque_cmd') > 0

    def send(self):
        ns = self.k * PERIOD_NS
        if self.typed:
            msg = Odometry()
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
            msg.header.frame_id, msg.child_frame_id = 'odom', 'base_link'
            msg.pose.pose.orientation.w = 1.0
            self.odom.publish(msg)
        else:
            self.odom.publish(odom_bytes(ns, _FIELDS))

    def on_answer(self, data):
        ns = _stamp_ns(data.header.stamp) if self.typed else leading_stamp_ns(data)
        if ns != self.k * PERIOD_NS or self.finished is not None:
            return
        self.k += 1
        if self.k == 1:
            self.started = time.perf_counter()
        if self.k > self.steps:
            self.finished = time.perf_counter()
            return
        self.send()


class Pong(Node):
    def __init__(self, typed: bool = False):
        super().__init__('pingpong_pong', start_parameter_services=False, enable_rosout=False)
        self.typed = typed
        self.pub = self.create_publisher(JointState, 'wheel_torque_cmd', STEP_QOS)
        self.create_subscription(Odometry, 'odom', self.on_odom, STEP_QOS, raw=not typed)

    def on_odom(self, data):
        if self.typed:
            answer = JointState(header=data.header, name=['right_wheel_joint', 'left_wheel_joint'],
                                effort=[0.01, -0.01])
            self.pub.publish(answer)
        else:
            self.pub.publish(torque_command_bytes(leading_stamp_ns(data), 0.01, -0.01))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='bench_pingpong', description=__doc__.split('\n\n')[0],
                                     allow_abbrev=False)
    parser.add_argument('--role', choices=('ping', 'pong'), required=True)
    parser.add_argument('--steps', type=int, default=5000)
    parser.add_argument('--timeout', type=float, default=300.0, help='wall seconds at most')
    parser.add_argument('--typed', action='store_true', help="rclpy's typed messages, not bytes")
    args = parser.parse_args(argv)
    rclpy.init(args=['--ros-args', '--disable-rosout-logs'])
    node = Ping(args.steps, args.typed) if args.role == 'ping' else Pong(args.typed)
    executor = EventsExecutor()
    executor.add_node(node)
    deadline = time.monotonic() + args.timeout
    idle = Future()  # never completes: each call spins a slice, as node_support.spin does
    try:
        if args.role == 'pong':
            while rclpy.ok():
                executor.spin_until_future_complete(idle, timeout_sec=0.1)
            return 0
        assert isinstance(node, Ping)
        while not node.ready():
            if time.monotonic() > deadline:
                raise SystemExit('bench_pingpong: no pong within the timeout')
            executor.spin_once(timeout_sec=0.05)
        time.sleep(0.5)  # discovery settles
        node.send()
        while node.finished is None and time.monotonic() < deadline:
            executor.spin_until_future_complete(idle, timeout_sec=0.1)
        if node.finished is None:
            raise SystemExit('bench_pingpong: the round trips did not finish within the timeout')
        steps = node.k - 1
        print(json.dumps({'round_trip_ms': 1e3 * (node.finished - node.started) / steps,
                          'steps': steps}))
        return 0
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        executor.shutdown(timeout_sec=0.0)
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
