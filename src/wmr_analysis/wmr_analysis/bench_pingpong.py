"""The floor that cannot be avoided: one middleware round trip between two processes, the control
loop's hot path and nothing else (``scripts/benchmark.sh``).

``ping`` stands for the plant: it publishes a nav_msgs/Odometry stamped t_k on ``odom`` and waits
for the sensor_msgs/JointState answering that stamp on ``wheel_torque_cmd``, then the next step;
``pong`` stands for the controller: it answers each ``odom`` with a ``wheel_torque_cmd`` of the same
stamp. The same message types and QoS (``STEP_QOS``) as the graph, the EventsExecutor, nodes
without parameter services, and, as the graph's nodes do, messages published as the codec's bytes
and taken raw (the answer reads the stamp from the bytes). The mean round trip over ``--steps`` steps is printed as JSON:
``{"round_trip_ms": ..., "steps": ...}``.

    python -m wmr_analysis.bench_pingpong --role pong &
    python -m wmr_analysis.bench_pingpong --role ping --steps 5000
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


class Ping(Node):
    def __init__(self, steps: int):
        super().__init__('pingpong_ping', start_parameter_services=False, enable_rosout=False)
        self.steps, self.k, self.started, self.finished = steps, 0, None, None
        self.odom = self.create_publisher(Odometry, 'odom', STEP_QOS)
        self.create_subscription(JointState, 'wheel_torque_cmd', self.on_answer, STEP_QOS, raw=True)

    def ready(self) -> bool:
        return self.odom.get_subscription_count() > 0 and self.count_publishers('wheel_torque_cmd') > 0

    def send(self):
        self.odom.publish(odom_bytes(self.k * PERIOD_NS, _FIELDS))

    def on_answer(self, data: bytes):
        if leading_stamp_ns(data) != self.k * PERIOD_NS or self.finished is not None:
            return
        self.k += 1
        if self.k == 1:
            self.started = time.perf_counter()
        if self.k > self.steps:
            self.finished = time.perf_counter()
            return
        self.send()


class Pong(Node):
    def __init__(self):
        super().__init__('pingpong_pong', start_parameter_services=False, enable_rosout=False)
        self.pub = self.create_publisher(JointState, 'wheel_torque_cmd', STEP_QOS)
        self.create_subscription(Odometry, 'odom', self.on_odom, STEP_QOS, raw=True)

    def on_odom(self, data: bytes):
        self.pub.publish(torque_command_bytes(leading_stamp_ns(data), 0.01, -0.01))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='bench_pingpong', description=__doc__.split('\n\n')[0])
    parser.add_argument('--role', choices=('ping', 'pong'), required=True)
    parser.add_argument('--steps', type=int, default=5000)
    parser.add_argument('--timeout', type=float, default=300.0, help='wall seconds at most')
    args = parser.parse_args(argv)
    rclpy.init(args=['--ros-args', '--disable-rosout-logs'])
    node = Ping(args.steps) if args.role == 'ping' else Pong()
    executor = EventsExecutor()
    executor.add_node(node)
    deadline = time.monotonic() + args.timeout
    idle = Future()  # never completes: each call spins a slice, as node_support.spin does
    try:
        if args.role == 'pong':
            while rclpy.ok():
                executor.spin_until_future_complete(idle, timeout_sec=0.1)
            return 0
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
