"""The controller node on a real rclpy graph: one private context, one executor, the node under test
and a test node that plays the plant and the generator (publishes /odom, /wheel_states and
/reference for hand-made stamps) and the supervisor (activates and deactivates the controller
through its lifecycle's ~/change_state, hands each step over with the /supervisor/handover of the
step before).

Expected torques come from a controller core built here from the parameter files through the
offline route (``load_parameter_files`` + ``validate``), not through the node.
"""
from __future__ import annotations

import math
import os
import pathlib
import subprocess
import sys

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from wmr_common.node_support import LATCHED_QOS, STEP_QOS
from wmr_common.params import ConfigError, load_parameter_files
from wmr_controllers.controller_node import ControllerNode
from wmr_controllers.registry import controller_values, make_controller

ROOT = pathlib.Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT / 'test'))
from wmr_common.graph import Graph
from messages import (hand_over_msg, inputs, ns_of, odom_msg, reference_msg,
                      seconds, stamp_of, wheels_msg)

CONFIG = ROOT / 'config'
FILES = ('robot.yaml', 'scenario.yaml', 'controllers.yaml')


def config_values(node_name):
    """What the parameter files give ``node_name``, read and validated without rclpy."""
    raw = load_parameter_files([str(CONFIG / name) for name in FILES], node_name)
    return controller_values(raw, node_name)


PERIOD_NS = round(config_values('position_controller')['control_period'] * 1e9)


def expected_core(node_name, **overrides):
    """The controller core of ``node_name`` built from the parameter files, without the node."""
    return make_controller({**config_values(node_name), **overrides})


def observe(core, wheels: JointState):
    core.observe(seconds(wheels.header.stamp), wheels.velocity[0], wheels.velocity[1],
                 tuple(wheels.effort))


class FakeSupervisorPlant(Node):
    """Publishes /odom, /wheel_states, /reference and /supervisor/handover, records /wheel_torque_cmd,
    activates and deactivates the controller (its ~/change_state)."""

    def __init__(self, controller, **kwargs):
        super().__init__('fake_plant', **kwargs)
        self.controller = controller
        self.handover = self.create_publisher(DiagnosticArray, 'supervisor/handover', LATCHED_QOS)
        self.odom = self.create_publisher(Odometry, 'odom', STEP_QOS)
        self.wheels = self.create_publisher(JointState, 'wheel_states', STEP_QOS)
        self.reference = self.create_publisher(MultiDOFJointTrajectory, 'reference', STEP_QOS)
        self.command = self.create_publisher(JointState, 'wheel_torque_cmd', STEP_QOS)
        self.commands = []
        self.create_subscription(JointState, 'wheel_torque_cmd', self.commands.append, STEP_QOS)
        self.change_state = self.create_client(ChangeState, f'/{controller}/change_state')
        self.get_state = self.create_client(GetState, f'/{controller}/get_state')

    def stamps(self):
        return [ns_of(c.header.stamp) for c in self.commands]

    def hand(self, ns, to=None):
        """The hand-over of the step before ``ns``, naming ``to`` (default: the controller
        under test) as the controller of step ``ns``."""
        self.handover.publish(hand_over_msg(ns - PERIOD_NS, to or self.controller))


@pytest.fixture
def graph():
    g = Graph(files=[CONFIG / name for name in FILES])
    yield g
    g.close()


def setup_controller(graph, kind='position', **kwargs):
    controller = graph.add(ControllerNode, kind=kind, **kwargs)
    fake = graph.add(FakeSupervisorPlant, controller=f'{kind}_controller')
    assert graph.spin_until(lambda: fake.odom.get_subscription_count() >= 1
                            and fake.reference.get_subscription_count() >= 1
                            and fake.wheels.get_subscription_count() >= 1
                            and fake.handover.get_subscription_count() >= 1
                            and controller.count_subscribers('wheel_torque_cmd') >= 1)
    return controller, fake


def change_state(graph, fake, transition):
    return graph.call(fake.change_state, ChangeState.Request(transition=Transition(id=transition)))


def set_enabled(graph, fake, value):
    """activate (``value``) or deactivate, as the supervisor does."""
    return change_state(graph, fake, Transition.TRANSITION_ACTIVATE if value
                        else Transition.TRANSITION_DEACTIVATE)


def lifecycle_state(graph, fake) -> str:
    return graph.call(fake.get_state, GetState.Request()).current_state.label


def publish_step(graph, fake, ns, odom=None, ref=None, wheels=None, hand=True):
    """The inputs of step ``ns`` and (``hand``) the hand-over that gives it to the controller."""
    if hand:
        fake.hand(ns)
    fake.odom.publish(odom or odom_msg(ns, 0.0, 0.0, 0.0, 0.0, 0.0))
    fake.wheels.publish(wheels or wheels_msg(ns, 0.0, 0.0, (0.0, 0.0)))
    fake.reference.publish(ref or reference_msg(ns, 0.01, 0.0, 0.0))


def test_the_node_starts_inactive_and_activate_and_deactivate_are_idempotent(graph):
    """A managed node, configured at its start: inactive (the lifecycle's own get_state says so).
    activate and deactivate succeed also where the node already is (a request resent after a lost
    answer); a transition its state does not have is refused (success false) and the node goes on
    spinning, where rclpy's own handler would raise out of the executor."""
    controller, fake = setup_controller(graph)
    assert controller.enabled is False and lifecycle_state(graph, fake) == 'inactive'
    answers = []
    for value in (False, True, True):
        answers.append(set_enabled(graph, fake, value).success)
        assert controller.enabled is value
    assert lifecycle_state(graph, fake) == 'active'
    assert not change_state(graph, fake, Transition.TRANSITION_CONFIGURE).success  # from active
    for value in (False, False):
        answers.append(set_enabled(graph, fake, value).success)
    assert answers == [True] * 5
    assert controller.enabled is False and lifecycle_state(graph, fake) == 'inactive'
    assert change_state(graph, fake, Transition.TRANSITION_CLEANUP).success
    assert lifecycle_state(graph, fake) == 'unconfigured'
    assert not set_enabled(graph, fake, True).success  # unconfigured: no activate
    assert change_state(graph, fake, Transition.TRANSITION_CONFIGURE).success
    assert set_enabled(graph, fake, True).success and controller.enabled


def test_publishes_only_while_enabled_once_per_stamp(graph):
    controller, fake = setup_controller(graph)
    a, b, c, d, e = (k * PERIOD_NS for k in range(1, 6))

    publish_step(graph, fake, a)  # disabled: keeps the messages, publishes nothing
    graph.spin_for(0.3)
    assert fake.commands == []

    set_enabled(graph, fake, True)  # the pending step has no command yet: answered at once
    assert graph.spin_until(lambda: len(fake.commands) == 1)
    assert fake.stamps() == [a]

    publish_step(graph, fake, b)
    assert graph.spin_until(lambda: len(fake.commands) == 2)
    fake.odom.publish(odom_msg(b, 0.0, 0.0, 0.0, 0.0, 0.0))  # the same stamp again
    fake.reference.publish(reference_msg(b, 0.01, 0.0, 0.0))
    set_enabled(graph, fake, True)
    graph.spin_for(0.3)
    assert fake.stamps() == [a, b]

    set_enabled(graph, fake, False)
    publish_step(graph, fake, c)
    graph.spin_for(0.3)
    assert fake.stamps() == [a, b]

    # a switch: the outgoing controller has answered step d; enabling this one must not answer it
    fake.hand(d, to='heading_controller')
    publish_step(graph, fake, d, hand=False)
    other = JointState(name=['right_wheel_joint', 'left_wheel_joint'], effort=[0.0, 0.0])
    other.header.stamp = stamp_of(d)
    fake.command.publish(other)
    assert graph.spin_until(lambda: d in fake.stamps())
    graph.spin_for(0.1)
    set_enabled(graph, fake, True)
    graph.spin_for(0.3)
    assert fake.stamps() == [a, b, d]

    publish_step(graph, fake, e)
    assert graph.spin_until(lambda: len(fake.commands) == 4)
    graph.spin_for(0.2)
    assert fake.stamps() == [a, b, d, e]
    assert controller.commands_published == 3
    for command in fake.commands:
        assert list(command.name) == ['right_wheel_joint', 'left_wheel_joint']
        assert len(command.effort) == 2


def test_a_step_is_answered_once_the_hand_over_before_it_names_this_node(graph):
    """Step 0 needs only its activation; step k > 0 also a /supervisor/handover from before t_k,
    the newest of them naming this node, whenever that comes."""
    controller, fake = setup_controller(graph)
    set_enabled(graph, fake, True)
    publish_step(graph, fake, 0, hand=False)
    assert graph.spin_until(lambda: fake.stamps() == [0])
    one, two = PERIOD_NS, 2 * PERIOD_NS
    publish_step(graph, fake, one, hand=False)
    graph.spin_for(0.3)
    assert fake.stamps() == [0]  # complete, enabled, but not handed over
    fake.hand(one, to='heading_controller')
    graph.spin_for(0.3)
    assert fake.stamps() == [0]  # handed to another controller
    fake.hand(two)  # a hand-over for a later step hands over that one, not this one
    graph.spin_for(0.3)
    assert fake.stamps() == [0]
    fake.hand(one)
    assert graph.spin_until(lambda: fake.stamps() == [0, one])
    publish_step(graph, fake, two, hand=False)  # handed over before its inputs came
    assert graph.spin_until(lambda: fake.stamps() == [0, one, two])
    # no hand-over since the one of step 1 (the controller did not change): it hands step 4 over
    # too
    four = 4 * PERIOD_NS
    publish_step(graph, fake, four, hand=False)
    assert graph.spin_until(lambda: fake.stamps() == [0, one, two, four])


def test_at_a_switch_a_lagging_incoming_controller_answers_nothing_of_the_outgoing_ones(graph):
    """The race the hand-over closes: the incoming controller is enabled at the switch decided at
    step k before it has seen steps k - 1 and k or their commands (its process was behind). Those
    steps were handed to the outgoing controller, so it answers neither, and answers k + 1 once the
    hand-over of k names it."""
    controller, fake = setup_controller(graph)
    k = 5 * PERIOD_NS
    set_enabled(graph, fake, True)  # the supervisor's enable arrives first
    for ns in (k - PERIOD_NS, k):  # then the steps, handed to the outgoing controller
        fake.hand(ns, to='heading_controller')
        publish_step(graph, fake, ns, hand=False)
    graph.spin_for(0.3)
    assert fake.stamps() == []
    fake.hand(k + PERIOD_NS)
    publish_step(graph, fake, k + PERIOD_NS, hand=False)
    assert graph.spin_until(lambda: fake.stamps() == [k + PERIOD_NS])
    graph.spin_for(0.2)
    assert fake.stamps() == [k + PERIOD_NS]


def test_without_new_supervisor_states_the_node_stops_commanding(graph):
    """supervisor_timeout 30 ms: with the newest /supervisor/state taken at step 0, the node
    commands steps 0-30 (within 30 ms of step 0) and none after; a new state brings the commands
    back at the next step."""
    controller, fake = setup_controller(
        graph, parameter_overrides=[Parameter('supervisor_timeout', value=0.03)])
    states = fake.create_publisher(DiagnosticArray, 'supervisor/state', STEP_QOS)
    assert graph.spin_until(lambda: states.get_subscription_count() >= 1)

    def state(ns):
        msg = DiagnosticArray()
        msg.header.stamp = stamp_of(ns)
        return msg
    set_enabled(graph, fake, True)
    states.publish(state(0))
    graph.spin_for(0.2)
    steps = [k * PERIOD_NS for k in range(36)]
    for k, ns in enumerate(steps):
        publish_step(graph, fake, ns)
        if k <= 30:
            assert graph.spin_until(lambda: ns in fake.stamps()), k
    graph.spin_for(0.3)
    assert fake.stamps() == steps[:31]
    assert controller.halted_steps == 5
    states.publish(state(steps[-1]))
    graph.spin_for(0.2)
    later = 36 * PERIOD_NS
    publish_step(graph, fake, later)
    assert graph.spin_until(lambda: later in fake.stamps())
    assert fake.stamps() == steps[:31] + [later]


CASES = [  # (odom, wheel rates and torques applied over the last period, reference)
    ((0.0, 0.0, 0.0, 0.0, 0.0), (0.0, 0.0, (0.0, 0.0)), dict(x=0.2, y=0.1, yaw=0.0, vx=1.0)),
    ((1.0, -0.5, 0.7, 0.4, -0.3), (14.0, 12.5, (0.05, -0.02)),
     dict(x=1.1, y=-0.4, yaw=0.9, vx=0.3, vy=0.5, yaw_rate=0.2, ax=0.1, ay=-0.2, progress=1.25)),
    ((-2.0, 3.0, -2.5, -0.2, 1.5), (-3.0, -10.0, (-0.1, 0.2)),
     dict(x=-1.9, y=3.2, yaw=3.0, vx=-0.1, vy=0.9, yaw_rate=-1.0, ax=2.0, ay=1.0,
          yaw_accel=0.5, progress=7.0)),
]


def case_messages(k, odom, wheels, fields):
    ns = k * PERIOD_NS
    return odom_msg(ns, *odom), wheels_msg(ns, *wheels), reference_msg(ns, **fields)


@pytest.mark.parametrize('kind', ['position', 'heading'])
def test_torques_equal_the_core_for_the_same_inputs(graph, kind):
    """Consecutive steps with changing wheel states: the node's command is the core's, with the
    disturbance observer fed the same /wheel_states."""
    controller, fake = setup_controller(graph, kind)
    assert controller.get_parameter('kp').value == config_values(f'{kind}_controller')['kp']
    core = expected_core(f'{kind}_controller')
    set_enabled(graph, fake, True)
    for k, case in enumerate(CASES, start=1):
        odom, wheels, ref = case_messages(k, *case)
        count = len(fake.commands)
        fake.hand(ns_of(odom.header.stamp))
        fake.reference.publish(ref)  # reference first this time: the order must not matter
        fake.wheels.publish(wheels)
        fake.odom.publish(odom)
        assert graph.spin_until(lambda: len(fake.commands) == count + 1)
        command = fake.commands[-1]
        assert (command.header.stamp.sec, command.header.stamp.nanosec) == \
            (odom.header.stamp.sec, odom.header.stamp.nanosec)
        observe(core, wheels)
        tau = core.torques(*inputs(odom, ref))
        assert tuple(command.effort) == tau
        assert all(math.isfinite(t) for t in tau) and tau != (0.0, 0.0)
    assert core.observer.estimate != (0.0, 0.0)  # the observer did take part


def test_observer_follows_the_wheels_while_inactive(graph):
    """Inactive, the node still feeds /wheel_states to its observer, so the first command after
    its activation is that of a core that saw every step."""
    controller, fake = setup_controller(graph)
    core = expected_core('position_controller')
    for k, case in enumerate(CASES, start=1):
        odom, wheels, ref = case_messages(k, *case)
        fake.hand(ns_of(odom.header.stamp))
        fake.wheels.publish(wheels)
        fake.odom.publish(odom)
        fake.reference.publish(ref)
        observe(core, wheels)
    assert graph.spin_until(lambda: controller.core.observer.estimate == core.observer.estimate)
    assert fake.commands == []
    set_enabled(graph, fake, True)
    assert graph.spin_until(lambda: len(fake.commands) == 1)
    assert tuple(fake.commands[0].effort) == core.torques(*inputs(odom, ref))


def test_with_compensation_the_step_waits_for_its_wheel_states(graph):
    controller, fake = setup_controller(graph)
    set_enabled(graph, fake, True)
    ns = PERIOD_NS
    fake.hand(ns)
    fake.odom.publish(odom_msg(ns, 0.0, 0.0, 0.0, 0.0, 0.0))
    fake.reference.publish(reference_msg(ns, 0.01, 0.0, 0.0))
    graph.spin_for(0.3)
    assert fake.commands == []
    fake.wheels.publish(wheels_msg(ns, 0.0, 0.0, (0.0, 0.0)))
    assert graph.spin_until(lambda: fake.stamps() == [ns])


def test_without_compensation_no_wheel_states_are_needed(graph):
    controller, fake = setup_controller(
        graph, parameter_overrides=[Parameter('disturbance_compensation', value=False)])
    set_enabled(graph, fake, True)
    odom, wheels, ref = case_messages(1, *CASES[1])
    fake.hand(PERIOD_NS)
    fake.odom.publish(odom)
    fake.reference.publish(ref)
    assert graph.spin_until(lambda: len(fake.commands) == 1)
    core = expected_core('position_controller', disturbance_compensation=False)
    assert tuple(fake.commands[0].effort) == core.torques(*inputs(odom, ref))


def test_kind_that_is_not_the_executables_is_refused(graph):
    with pytest.raises(ConfigError) as caught:
        ControllerNode('position_controller', kind='heading', context=graph.context)
    assert caught.value.parameter == 'kind'


def test_the_generic_node_runs_the_kind_its_section_names(graph):
    """``controller`` named heading_controller (as ``-r __node:=heading_controller`` does) reads
    ``kind: heading`` and the gains from that section of config/controllers.yaml."""
    node = ControllerNode('heading_controller', context=graph.context)
    assert node.kind == 'heading'
    assert (node.core.kp, node.core.kd) == ((100.0, 25.0), (20.0, 10.0))  # config/controllers.yaml
    node.destroy_node()


def test_the_generic_node_needs_a_kind(graph):
    with pytest.raises(ConfigError, match='required') as caught:
        ControllerNode('unnamed_controller', context=graph.context)
    assert caught.value.parameter == 'kind'


@pytest.mark.parametrize('name, value', [('kp', [-1.0, 1.0]), ('kd', [0.0, 8.0]), ('kp', [1.0])])
def test_bad_gains_are_refused(graph, name, value):
    with pytest.raises(ConfigError) as caught:
        ControllerNode(kind='position', context=graph.context,
                       parameter_overrides=[Parameter(name, value=value)])
    assert caught.value.parameter == name


def test_ros2_run_with_bad_gains_exits_non_zero_with_one_line():
    command = ('source scripts/env.sh >/dev/null && '
               'exec ros2 run wmr_controllers position_controller --ros-args -p "kp:=[-1.0,1.0]"')
    done = subprocess.run(['bash', '-c', command], cwd=ROOT, capture_output=True, text=True,
                          timeout=60, env=dict(os.environ))
    assert done.returncode != 0
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert "'kp'" in lines[0] and 'Traceback' not in done.stderr
