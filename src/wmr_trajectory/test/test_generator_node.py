"""The trajectory generator node in one process (test/graph.py), driven by a scripted /clock:
the progress and its hold, the latched path, the events."""
import sys
from pathlib import Path

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Path as PathMsg
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from std_srvs.srv import SetBool
from trajectory_msgs.msg import MultiDOFJointTrajectory

from wmr_common.codec import stamp_ns
from wmr_common.conventions import quaternion_to_yaw, reference_fields
from wmr_common.node_support import LATCHED_QOS, STEP_QOS
from wmr_common.params import load_parameter_files
from wmr_trajectory.generator_node import TrajectoryGeneratorNode
from wmr_common.protocol import END_TOLERANCE
from wmr_trajectory.trajectories import make_trajectory, reference_at

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / 'test'))
from wmr_common.graph import Graph
from wmr_common.params import default_config_dir
CONFIG = Path(default_config_dir())

NS = 1_000_000_000
T_NS = round(load_parameter_files([str(CONFIG / 'robot.yaml')], 'trajectory_generator')['control_period'] * NS)


class Driver(Node):
    """Publishes /clock step by step, calls ~/hold, and records what the generator publishes."""

    def __init__(self, **kwargs):
        super().__init__('driver', **kwargs)
        self.step = -1
        self.references, self.events, self.paths = [], [], []
        self.clock_pub = self.create_publisher(ClockMsg, '/clock', STEP_QOS)
        self.create_subscription(MultiDOFJointTrajectory, '/reference', self.references.append, STEP_QOS)
        self.create_subscription(DiagnosticArray, '/reference_events', self.events.append, LATCHED_QOS)
        self.hold_client = self.create_client(SetBool, '/trajectory_generator/hold')

    def subscribe_path(self):
        self.create_subscription(PathMsg, '/reference_path', self.paths.append, LATCHED_QOS)

    def tick(self):
        self.step += 1
        ns = self.step * T_NS
        self.clock_pub.publish(ClockMsg(clock=Time(sec=ns // NS, nanosec=ns % NS)))


def progress_ns(msg: MultiDOFJointTrajectory) -> int:
    tfs = msg.points[0].time_from_start
    return stamp_ns(tfs)


def fields(msg: MultiDOFJointTrajectory):
    p = msg.points[0]
    tr, vel, acc = p.transforms[0], p.velocities[0], p.accelerations[0]
    return (tr.translation.x, tr.translation.y, tr.rotation.x, tr.rotation.y, tr.rotation.z,
            tr.rotation.w, vel.linear.x, vel.linear.y, vel.angular.z, acc.linear.x, acc.linear.y,
            acc.angular.z)


class Harness:
    def __init__(self, graph):
        self.graph = graph
        self.driver = graph.add(Driver)
        self.gen = graph.add(TrajectoryGeneratorNode)

    def steps(self, n):
        """Publish n clocks, each after the generator answered the previous one."""
        for _ in range(n):
            self.driver.tick()
            expected = self.driver.step + 1
            self.graph.spin_until(lambda: len(self.driver.references) >= expected, 10.0,
                                  f'/reference of step {self.driver.step}')

    def hold(self, value: bool) -> SetBool.Response:
        client = self.driver.hold_client
        self.graph.spin_until(client.service_is_ready, 10.0, 'the hold service')
        future = client.call_async(SetBool.Request(data=value))
        self.graph.spin_until(future.done, 10.0, 'the hold answer')
        return future.result()


def dense():
    return make_trajectory({'trajectory': 'dense'})


def test_reference_follows_the_clock_and_matches_the_core(tmp_path):
    with Graph(tmp_path) as graph:
        h = Harness(graph)
        h.steps(50)
        traj = dense()
        for k, msg in enumerate(h.driver.references):
            assert stamp_ns(msg.header.stamp) == k * T_NS
            assert msg.header.frame_id == 'odom' and list(msg.joint_names) == ['reference']
            assert progress_ns(msg) == k * T_NS
            assert fields(msg) == reference_fields(reference_at(traj, k * T_NS * 1e-9, k * T_NS * 1e-9))
        # a repeated /clock is not a new step
        h.driver.step -= 1
        h.driver.tick()
        graph.spin_for(0.2)
        assert len(h.driver.references) == 50


def test_the_state_of_step_k_brings_the_reference_of_step_k_plus_one_before_its_clock(tmp_path):
    """The supervisor's state of step k has settled the hold of step k + 1, so the generator
    answers it with the reference of k + 1 at once; the clock of k + 1, arriving later, brings
    nothing more (one reference per step), and a hold called before the state is in it."""
    with Graph(tmp_path) as graph:
        h = Harness(graph)
        h.steps(3)  # clocks 0..2, references 0..2
        states = h.driver.create_publisher(DiagnosticArray, '/supervisor/state', STEP_QOS)

        def state(k):
            msg = DiagnosticArray()
            msg.header.stamp = Time(sec=k * T_NS // NS, nanosec=k * T_NS % NS)
            states.publish(msg)

        state(2)
        graph.spin_until(lambda: len(h.driver.references) == 4, 10.0, 'the reference of step 3')
        assert stamp_ns(h.driver.references[-1].header.stamp) == 3 * T_NS
        assert progress_ns(h.driver.references[-1]) == 3 * T_NS
        h.driver.tick()  # the clock of step 3: already answered
        graph.spin_for(0.3)
        assert len(h.driver.references) == 4
        assert h.hold(True).success  # decided at step 3, before its state
        state(3)
        graph.spin_until(lambda: len(h.driver.references) == 5, 10.0, 'the reference of step 4')
        assert progress_ns(h.driver.references[-1]) == 3 * T_NS  # held from step 4 on
        assert fields(h.driver.references[-1])[6:] == (0.0,) * 6


def test_hold_freezes_the_progress_exactly_and_release_resumes_it(tmp_path):
    with Graph(tmp_path) as graph:
        h = Harness(graph)
        h.steps(10)
        frozen = progress_ns(h.driver.references[-1])
        answer = h.hold(True)
        assert answer.success and 'held' in answer.message
        again = h.hold(True)  # idempotent
        assert again.success and 'held' in again.message and 'unchanged' in again.message
        h.steps(20)
        held = h.driver.references[-20:]
        assert [progress_ns(m) for m in held] == [frozen] * 20
        assert len({fields(m) for m in held}) == 1  # the reference stands still, at rest
        traj = dense()
        assert fields(held[0]) == reference_fields(reference_at(traj, 0.0, frozen * 1e-9, True))
        assert fields(held[0])[6:] == (0.0,) * 6
        assert h.gen.progress.held
        answer = h.hold(False)
        assert answer.success and 'running' in answer.message
        assert h.hold(False).success
        h.steps(5)
        assert [progress_ns(m) for m in h.driver.references[-5:]] == [frozen + i * T_NS for i in range(1, 6)]
        kinds = [s.name for e in h.driver.events for s in e.status]
        assert kinds == ['hold', 'release']
        hold_event = h.driver.events[0].status[0]
        assert dict((kv.key, kv.value) for kv in hold_event.values)['progress'] == repr(frozen * 1e-9)


def test_path_is_latched_and_stamped_with_the_progress(tmp_path):
    with Graph(tmp_path) as graph:
        h = Harness(graph)
        graph.spin_for(0.3)
        h.driver.subscribe_path()  # a late subscriber still gets it
        graph.spin_until(lambda: h.driver.paths, 10.0, '/reference_path')
        path = h.driver.paths[0]
        traj = dense()
        assert path.header.frame_id == 'odom'
        xy = [(p.pose.position.x, p.pose.position.y) for p in path.poses]
        stamps = [p.header.stamp.sec + p.header.stamp.nanosec * 1e-9 for p in path.poses]
        assert xy[0] == (0.0, 0.0) and xy[-1] == traj.goal
        assert stamps[0] == 0.0 and stamps[-1] == traj.duration
        assert all(b > a for a, b in zip(stamps, stamps[1:]))
        for a, b in zip(xy, xy[1:]):
            assert ((b[0] - a[0]) ** 2 + (b[1] - a[1]) ** 2) ** 0.5 <= 0.05 + 1e-12
        for c in traj.corners():
            i = xy.index((c.x, c.y))  # every corner is a pose, stamped with its progress
            assert stamps[i] == c.progress
            yaw = quaternion_to_yaw(*(getattr(path.poses[i].pose.orientation, a) for a in 'xyzw'))
            assert abs(yaw - c.heading_after) < 1e-12
        assert len(h.driver.paths) == 1


def test_corner_and_end_events(tmp_path):
    overrides = {'trajectory_generator': {'trajectory': 'polyline',
                                          'polyline.waypoints': [0.0, 0.0, 0.1, 0.0, 0.1, 0.1, 0.2, 0.1]}}
    with Graph(tmp_path, overrides=overrides) as graph:
        h = Harness(graph)
        traj = h.gen.trajectory
        corners = traj.corners()
        assert len(corners) == 2
        n = round(traj.duration * NS / T_NS) + 5
        h.steps(n)
        graph.spin_until(lambda: sum(len(e.status) for e in h.driver.events) >= 3, 5.0, 'the events')
        statuses = [(stamp_ns(e.header.stamp), s)
                    for e in h.driver.events for s in e.status]
        assert [s.name for _, s in statuses] == ['corner', 'corner', 'end']
        for (stamp, status), corner, following in zip(statuses, corners, ['%r' % corners[1].progress, 'none']):
            values = {kv.key: kv.value for kv in status.values}
            assert values == {'index': str(corner.index), 'progress': repr(corner.progress),
                              'x': repr(corner.x), 'y': repr(corner.y),
                              'heading_before': repr(corner.heading_before),
                              'heading_after': repr(corner.heading_after),
                              'next_corner_progress': following}
            # announced at the first step whose progress has reached the corner
            assert stamp >= corner.progress * NS > stamp - T_NS
        end_stamp = statuses[2][0]
        assert end_stamp >= (traj.duration - END_TOLERANCE) * NS > end_stamp - T_NS
        end = {kv.key: kv.value for kv in statuses[2][1].values}
        assert end['length'] == repr(0.30000000000000004)  # 0.1 + 0.1 + 0.1: three legs, exact
        assert (end['x'], end['y'], end['duration']) == (repr(0.2), repr(0.1), repr(traj.duration))
        # past the end the reference is the goal at rest
        last = fields(h.driver.references[-1])
        assert (last[0], last[1]) == traj.goal and last[6:] == (0.0,) * 6
