"""The floor of a lockstep step: bare rclpy publish/subscribe in the graph's topology, with no
computation. Used by ``scripts/benchmark.sh`` as the baseline the graph's step time is compared to.

Each role publishes and subscribes the same topics, message types and QoS as the node it stands
for, and waits for the same inputs before it answers, so a step has the same hops:

- plant: publishes /clock, /odom, /wheel_states for step k; waits for /wheel_torque_cmd and
  /supervisor/state of step k; then step k+1;
- generator: on /clock publishes /reference;
- controller (enabled / disabled): on /odom + /wheel_states + /reference of a stamp, once the
  /supervisor/state of the step before has come (the hand-over; step 0 without), publishes
  /wheel_torque_cmd if enabled;
- supervisor: on /odom + /reference publishes /supervisor/state;
- sink (recorder, monitor): subscribes to every topic.

``python -m wmr_analysis.bench_floor --roles plant,generator,... --steps N`` runs the given roles in
one process; the benchmark starts one process per role for the multi-process floor.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint
from geometry_msgs.msg import Transform, Twist

from wmr_common.conventions import WHEEL_JOINTS, step_stamp
from wmr_common.node_support import STEP_QOS

PERIOD_NS = 1_000_000


def _key(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class Plant(Node):
    def __init__(self, steps: int, settle: float):
        super().__init__('floor_plant')
        self.steps, self.settle = steps, settle
        self.clock = self.create_publisher(Clock, '/clock', STEP_QOS)
        self.odom = self.create_publisher(Odometry, '/odom', STEP_QOS)
        self.wheels = self.create_publisher(JointState, '/wheel_states', STEP_QOS)
        self.create_subscription(JointState, '/wheel_torque_cmd', self.on_cmd, STEP_QOS)
        self.create_subscription(DiagnosticArray, '/supervisor/state', self.on_state, STEP_QOS)
        self.k, self.cmd, self.state = 0, set(), set()
        self.started = self.finished = None
        self.timer = self.create_timer(settle, self.start)

    def start(self):
        self.timer.cancel()
        self.started = time.perf_counter()
        self.publish()

    def publish(self):
        sec, nsec = step_stamp(self.k, PERIOD_NS)
        self.clock.publish(Clock(clock=rclpy.time.Time(seconds=sec, nanoseconds=nsec).to_msg()))
        odom = Odometry()
        odom.header.stamp.sec, odom.header.stamp.nanosec = sec, nsec
        self.odom.publish(odom)
        js = JointState(name=list(WHEEL_JOINTS), position=[0.0, 0.0], velocity=[0.0, 0.0],
                        effort=[0.0, 0.0])
        js.header.stamp = odom.header.stamp
        self.wheels.publish(js)

    def on_cmd(self, msg):
        self.cmd.add(_key(msg.header.stamp))
        self.advance()

    def on_state(self, msg):
        self.state.add(_key(msg.header.stamp))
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
            raise SystemExit
        self.publish()


class Generator(Node):
    def __init__(self):
        super().__init__('floor_generator')
        self.pub = self.create_publisher(MultiDOFJointTrajectory, '/reference', STEP_QOS)
        self.create_subscription(Clock, '/clock', self.on_clock, STEP_QOS)

    def on_clock(self, msg):
        ref = MultiDOFJointTrajectory(joint_names=['reference'])
        ref.header.stamp = msg.clock
        ref.points = [MultiDOFJointTrajectoryPoint(transforms=[Transform()], velocities=[Twist()],
                                                   accelerations=[Twist()])]
        self.pub.publish(ref)


class Joiner(Node):
    """Calls ``answer(stamp)`` once every topic of ``topics`` has a message of that stamp."""

    def __init__(self, name, topics):
        super().__init__(name)
        self.pending = {}
        self.needed = len(topics)
        for topic, kind in topics:
            self.create_subscription(kind, topic, self.on_msg, STEP_QOS)

    def on_msg(self, msg):
        key = _key(msg.header.stamp)
        count = self.pending.get(key, 0) + 1
        if count == self.needed:
            self.pending.pop(key, None)
            self.answer(msg.header.stamp)
        else:
            self.pending[key] = count


class Controller(Joiner):
    def __init__(self, name, enabled):
        super().__init__(name, [('/odom', Odometry), ('/wheel_states', JointState),
                                ('/reference', MultiDOFJointTrajectory)])
        self.enabled = enabled
        self.pub = self.create_publisher(JointState, '/wheel_torque_cmd', STEP_QOS)
        self.newest_state, self.ready = -1, {}  # newest state stamp; stamps with all inputs
        self.create_subscription(DiagnosticArray, '/supervisor/state', self.on_state, STEP_QOS)

    def on_state(self, msg):
        self.newest_state = max(self.newest_state, _key(msg.header.stamp))
        for key in [k for k in self.ready if k <= self.newest_state + PERIOD_NS]:
            self.command(self.ready.pop(key))

    def answer(self, stamp):
        key = _key(stamp)
        if key == 0 or key <= self.newest_state + PERIOD_NS:
            self.command(stamp)
        else:
            self.ready[key] = stamp

    def command(self, stamp):
        if self.enabled:
            cmd = JointState(name=list(WHEEL_JOINTS), effort=[0.0, 0.0])
            cmd.header.stamp = stamp
            self.pub.publish(cmd)


class Supervisor(Joiner):
    def __init__(self):
        super().__init__('floor_supervisor', [('/odom', Odometry), ('/reference', MultiDOFJointTrajectory)])
        self.pub = self.create_publisher(DiagnosticArray, '/supervisor/state', STEP_QOS)

    def answer(self, stamp):
        state = DiagnosticArray(status=[DiagnosticStatus(name='supervisor', values=[
            KeyValue(key='mode', value='track')])])
        state.header.stamp = stamp
        self.pub.publish(state)


class Sink(Node):
    def __init__(self, name):
        super().__init__(name)
        for topic, kind in (('/clock', Clock), ('/odom', Odometry), ('/wheel_states', JointState),
                            ('/reference', MultiDOFJointTrajectory), ('/wheel_torque_cmd', JointState),
                            ('/supervisor/state', DiagnosticArray)):
            self.create_subscription(kind, topic, lambda msg: None, STEP_QOS)


def build(role: str, steps: int, settle: float) -> Node:
    if role == 'plant':
        return Plant(steps, settle)
    if role == 'generator':
        return Generator()
    if role == 'controller_enabled':
        return Controller('floor_position_controller', True)
    if role == 'controller_disabled':
        return Controller('floor_heading_controller', False)
    if role == 'supervisor':
        return Supervisor()
    if role.startswith('sink'):
        return Sink(f'floor_{role}')
    raise ValueError(f'unknown role {role!r}')


ROLES = ('plant', 'generator', 'controller_enabled', 'controller_disabled', 'supervisor', 'sink_recorder',
         'sink_monitor')


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='bench_floor')
    parser.add_argument('--roles', default=','.join(ROLES))
    parser.add_argument('--steps', type=int, default=2000)
    parser.add_argument('--settle', type=float, default=2.0, help='wall s before the first step')
    args = parser.parse_args(argv)
    rclpy.init()
    executor = SingleThreadedExecutor()
    nodes = [build(role, args.steps, args.settle) for role in args.roles.split(',')]
    for node in nodes:
        executor.add_node(node)
    plant = next((n for n in nodes if isinstance(n, Plant)), None)
    try:
        executor.spin()
    except (SystemExit, KeyboardInterrupt, ExternalShutdownException):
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
