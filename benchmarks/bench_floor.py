"""The floor of a lockstep step in the graph's topology: bare rclpy publish/subscribe, with no
computation. Used by ``scripts/benchmark.sh`` beside the graph (and beside the two-process
round trip of ``bench_pingpong``, the floor that cannot be avoided).

Each role publishes and subscribes the same topics, message types, QoS and executor (the
EventsExecutor) as the node it stands for, publishes the codec's bytes and takes raw bytes as the
graph's nodes do, and waits for the same inputs before it answers, so a step has the same hops:

- plant: publishes clock, odom, wheel_states for step k; waits for wheel_torque_cmd and
  supervisor/state of step k; then step k+1;
- generator: publishes the reference of step k+1 on supervisor/state of step k, or of step k on
  clock k if that comes first;
- controller, enabled: on odom + wheel_states + reference of a stamp publishes wheel_torque_cmd
  (the graph's hand-over is latched and comes only at a switch, of which the floor has none);
- controller, disabled: its three inputs on a node outside the executor, taken every
  ``DRAIN_PERIOD`` (the graph's disabled controller);
- supervisor: on odom + reference publishes supervisor/state; takes wheel_torque_cmd;
- sink (recorder, monitor): the recorder takes every topic raw, the monitor supervisor/state.

``python benchmarks/bench_floor.py --roles plant,generator,... --steps N`` runs the given roles in
one process; the benchmark starts one process per role for the multi-process floor.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from wmr_common.codec import (SupervisorState, clock_bytes, encode_supervisor_state, leading_stamp_ns,
                              odom_bytes, reference_bytes, torque_command_bytes, wheel_states_bytes)
from wmr_common.conventions import Reference
from wmr_common.node_support import STEP_QOS, waiting
from wmr_controllers.controller_node import DRAIN_PERIOD

PERIOD_NS = 1_000_000


_ODOM = (0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0)
_PAIR = (0.0, 0.0)
_REFERENCE = Reference(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, stamp=0.0, progress=0.0)
_key = leading_stamp_ns  # every message is taken raw, as the graph's nodes take them


class Plant(Node):
    def __init__(self, steps: int, settle: float):
        super().__init__('floor_plant')
        self.steps, self.settle = steps, settle
        self.clock = self.create_publisher(Clock, 'clock', STEP_QOS)
        self.odom = self.create_publisher(Odometry, 'odom', STEP_QOS)
        self.wheels = self.create_publisher(JointState, 'wheel_states', STEP_QOS)
        self.create_subscription(JointState, 'wheel_torque_cmd', self.on_cmd, STEP_QOS, raw=True)
        self.create_subscription(DiagnosticArray, 'supervisor/state', self.on_state, STEP_QOS,
                                 raw=True)
        self.cmd: set[int] = set()
        self.state: set[int] = set()
        self.k = 0
        self.started = self.finished = None
        self.timer = self.create_timer(settle, self.start)

    def start(self):
        self.timer.cancel()
        self.started = time.perf_counter()
        self.publish()

    def publish(self):
        ns = self.k * PERIOD_NS
        self.clock.publish(clock_bytes(ns))
        self.odom.publish(odom_bytes(ns, _ODOM))
        self.wheels.publish(wheel_states_bytes(ns, _PAIR, _PAIR, _PAIR))

    def on_cmd(self, msg):
        self.cmd.add(_key(msg))
        self.advance()

    def on_state(self, data):
        self.state.add(_key(data))
        self.advance()

    def advance(self):
        key = self.k * PERIOD_NS
        if self.started is None or key not in self.cmd or key not in self.state:
            return
        self.cmd.discard(key)
        self.state.discard(key)
        self.k += 1
        if self.k >= self.steps:
            self.finished = time.perf_counter()
            return
        self.publish()


class Generator(Node):
    def __init__(self):
        super().__init__('floor_generator')
        self.pub = self.create_publisher(MultiDOFJointTrajectory, 'reference', STEP_QOS)
        self.create_subscription(Clock, 'clock', self.on_clock, STEP_QOS, raw=True)
        self.create_subscription(DiagnosticArray, 'supervisor/state', self.on_state, STEP_QOS,
                                 raw=True)
        self.newest = -1

    def on_clock(self, data):
        self.publish(leading_stamp_ns(data))

    def on_state(self, data):
        self.publish(leading_stamp_ns(data) + PERIOD_NS)

    def publish(self, ns):
        if ns <= self.newest:
            return
        self.newest = ns
        self.pub.publish(reference_bytes(ns, ns, _REFERENCE))


_CONTROLLER_INPUTS = [('odom', Odometry, True), ('wheel_states', JointState, True),
                      ('reference', MultiDOFJointTrajectory, True)]


class Joiner(Node):
    """Calls ``answer(stamp)`` once every topic of ``topics`` has a message of that stamp."""

    def __init__(self, name, topics):
        super().__init__(name)
        self.pending = {}
        self.needed = len(topics)
        for topic, kind, raw in topics:
            self.create_subscription(kind, topic, self.on_msg, STEP_QOS, raw=raw)

    def on_msg(self, msg):
        key = _key(msg)
        count = self.pending.get(key, 0) + 1
        if count == self.needed:
            self.pending.pop(key, None)
            self.answer(key)
        else:
            self.pending[key] = count


class Controller(Joiner):
    def __init__(self, name):
        super().__init__(name, _CONTROLLER_INPUTS)
        self.pub = self.create_publisher(JointState, 'wheel_torque_cmd', STEP_QOS)

    def answer(self, key):
        self.pub.publish(torque_command_bytes(key, 0.0, 0.0))


class DisabledController(Node):
    def __init__(self, name):
        super().__init__(name)
        self.create_publisher(JointState, 'wheel_torque_cmd', STEP_QOS)
        self.inputs = Node(f'_{name}_inputs', context=self.context, enable_rosout=False,
                           start_parameter_services=False)
        self.subscriptions_taken = [
            self.inputs.create_subscription(kind, topic, lambda data: None, STEP_QOS, raw=raw)
            for topic, kind, raw in _CONTROLLER_INPUTS]
        self.create_timer(DRAIN_PERIOD, self.drain)

    def drain(self):
        for subscription in self.subscriptions_taken:
            for _ in waiting(subscription, lock=False):
                pass

    def destroy_node(self):
        self.inputs.destroy_node()
        super().destroy_node()


class Supervisor(Joiner):
    def __init__(self):
        super().__init__('floor_supervisor', [('odom', Odometry, True),
                                              ('reference', MultiDOFJointTrajectory, True)])
        self.pub = self.create_publisher(DiagnosticArray, 'supervisor/state', STEP_QOS)
        self.create_subscription(JointState, 'wheel_torque_cmd', lambda data: None, STEP_QOS,
                                 raw=True)

    def answer(self, key):
        self.pub.publish(encode_supervisor_state(
            SupervisorState(key, 'track', 'position_controller', 'track', 'position_controller',
                            False)))


class Sink(Node):
    def __init__(self, name, topics):
        super().__init__(name)
        for topic, kind in topics:
            self.create_subscription(kind, topic, lambda data: None, STEP_QOS, raw=True)


RECORDED = (('clock', Clock), ('odom', Odometry), ('wheel_states', JointState),
            ('reference', MultiDOFJointTrajectory), ('wheel_torque_cmd', JointState),
            ('supervisor/state', DiagnosticArray))


def build(role: str, steps: int, settle: float) -> Node:
    if role == 'plant':
        return Plant(steps, settle)
    if role == 'generator':
        return Generator()
    if role == 'controller_enabled':
        return Controller('floor_position_controller')
    if role == 'controller_disabled':
        return DisabledController('floor_heading_controller')
    if role == 'supervisor':
        return Supervisor()
    if role == 'sink_recorder':
        return Sink('floor_sink_recorder', RECORDED)
    if role == 'sink_monitor':
        return Sink('floor_sink_monitor', (('supervisor/state', DiagnosticArray),))
    raise ValueError(f'unknown role {role!r}')


ROLES = ('plant', 'generator', 'controller_enabled', 'controller_disabled', 'supervisor', 'sink_recorder',
         'sink_monitor')


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(allow_abbrev=False, prog='bench_floor')
    parser.add_argument('--roles', default=','.join(ROLES))
    parser.add_argument('--steps', type=int, default=2000)
    parser.add_argument('--settle', type=float, default=2.0, help='wall s before the first step')
    args = parser.parse_args(argv)
    rclpy.init()
    executor = EventsExecutor()
    nodes = [build(role, args.steps, args.settle) for role in args.roles.split(',')]
    for node in nodes:
        executor.add_node(node)
    plant = next((n for n in nodes if isinstance(n, Plant)), None)
    idle = Future()  # never completes: each call spins a slice, as node_support.spin does
    try:
        while rclpy.ok() and (plant is None or plant.finished is None):
            executor.spin_until_future_complete(idle, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if plant is not None and plant.finished is not None:
            wall = plant.finished - plant.started
            print(json.dumps({'steps': plant.k, 'wall_s': wall, 'step_ms': 1e3 * wall / plant.k}))
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
