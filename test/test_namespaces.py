"""Two robots on one ROS domain: every topic and service of the graph is relative, so a namespace
(``-r __ns:=/robot1``, here the nodes' ``namespace``) moves a whole graph, and two namespaced
graphs side by side do not see each other.

Both graphs run in one process on one context (one domain): /robot1 tracks the dense staircase,
/robot2 the sparse one, each with its own plant, clock, reference, controllers and supervisor. If
a message or a service call crossed from one graph to the other, a plant would count stale or
duplicate commands and its /odom would leave its own offline run; each must instead equal the
offline runner step for step. /robot1 is also recorded, by a recorder in its namespace, and the
namespaced bag is analysed like any other.
"""
import sys
from pathlib import Path

import numpy as np
from rclpy.parameter import Parameter

sys.path.insert(0, str(Path(__file__).resolve().parent))
from wmr_common.graph import Graph, config_files
from wmr_bringup.inprocess import OdomLog

from wmr_analysis.bag_analysis import load_run
from wmr_scenario.offline_runner import simulate
from wmr_scenario.scenario import load_scenario
from wmr_bag.reader import topics as bag_topics
from wmr_bag.recorder_node import RecorderNode
from wmr_controllers.controller_node import ControllerNode
from wmr_dynamics_sim.plant_node import PlantNode
from wmr_supervisor.supervisor_node import SupervisorNode
from wmr_trajectory.generator_node import TrajectoryGeneratorNode

STEPS = 1200
ROBOTS = {'robot1': 'dense', 'robot2': 'sparse'}


def test_two_namespaced_graphs_on_one_domain_do_not_see_each_other(tmp_path):
    overrides = {f'/{ns}/trajectory_generator': {'trajectory': trajectory}
                 for ns, trajectory in ROBOTS.items()}
    bag = tmp_path / 'robot1_bag'
    with Graph(tmp_path, overrides=overrides, files=config_files('1')) as graph:
        logs, plants = {}, {}
        for ns in ROBOTS:
            logs[ns] = graph.add(OdomLog, namespace=ns)
            plants[ns] = graph.add(PlantNode, namespace=ns)
            graph.add(TrajectoryGeneratorNode, namespace=ns)
            for controller in ('position_controller', 'heading_controller'):
                graph.add(ControllerNode, node_name=controller, namespace=ns)
            graph.add(SupervisorNode, namespace=ns)
        recorder = graph.add(RecorderNode, namespace='robot1',
                             parameter_overrides=[Parameter('output', value=str(bag))])
        graph.spin_until(lambda: all(p.step >= STEPS for p in plants.values()), 600.0,
                         f'{STEPS} steps of both graphs')
        names = {name for name, _ in graph.nodes[0].get_topic_names_and_types()}
        root_publishers = {topic: graph.nodes[0].count_publishers(topic)
                           for topic in ('/clock', '/odom', '/reference', '/wheel_torque_cmd')}
        recorder.finish()

    for ns in ROBOTS:
        assert {f'/{ns}/clock', f'/{ns}/odom', f'/{ns}/reference', f'/{ns}/wheel_torque_cmd',
                f'/{ns}/supervisor/state'} <= names
    assert root_publishers == dict.fromkeys(root_publishers, 0)  # nothing outside the namespaces
    for ns, trajectory in ROBOTS.items():
        plant = plants[ns]
        assert plant.duplicate_commands == 0 and sum(plant.invalid_commands.values()) == 0
        assert plant.command_timeouts == 0 and plant.supervisor_missing == 0
        data = simulate(load_scenario(trajectory, '1'), max_steps=STEPS).data
        stamps = np.round(data.t * 1e9).astype(np.int64)
        got = np.array([logs[ns].samples[s][:2] for s in stamps])
        np.testing.assert_array_equal(got, np.column_stack([data.x, data.y]), err_msg=ns)

    recorded = set(bag_topics(str(bag)))
    assert '/robot1/odom' in recorded and not any(t.startswith('/robot2/') for t in recorded)
    run = load_run(str(bag), d=0.01)
    offline = simulate(load_scenario('dense', '1'), max_steps=STEPS).data
    n = min(len(run.t), len(offline.t))
    assert n >= STEPS - 5
    np.testing.assert_array_equal(run.x[:n], offline.x[:n])


def test_run_scenario_runs_a_whole_graph_in_a_namespace(tmp_path):
    """`run_scenario.sh --namespace robot1`: every node process under /robot1 (the short
    polyline), the recorder recording that namespace's topics, the bag analysed as any other."""
    import json
    import subprocess

    from wmr_common.graph import write_parameter_file
    from wmr_common.params import default_config_dir
    ROOT = Path(default_config_dir()).parent
    from scenario_process import SHORT_PATH, domain_id, ros_env

    params = write_parameter_file(tmp_path / 'short.yaml', {
        '/**/trajectory_generator': {'polyline.waypoints': SHORT_PATH}})
    out = tmp_path / 'run'
    done = subprocess.run(['bash', str(ROOT / 'scripts' / 'run_scenario.sh'), '--trajectory',
                           'polyline', '--scheme', '1', '--namespace', 'robot1', '--out', str(out),
                           '--params-file', str(params)], capture_output=True, text=True,
                          timeout=600, cwd=ROOT, env=ros_env(domain_id()))
    assert done.returncode == 0, done.stdout + done.stderr
    recorded = set(bag_topics(str(out / 'bag')))
    assert {'/robot1/clock', '/robot1/odom', '/robot1/reference', '/robot1/wheel_torque_cmd',
            '/robot1/supervisor/state'} <= recorded
    assert not any(t in recorded for t in ('/clock', '/odom', '/rosout'))
    analysis = subprocess.run(['bash', '-c', f'source scripts/env.sh && exec ros2 run wmr_analysis '
                               f'analyze {out / "bag"} --json'], capture_output=True, text=True,
                              timeout=120, cwd=ROOT, env=ros_env(domain_id()))
    figures = json.loads(analysis.stdout.strip().splitlines()[-1])
    assert figures['completed'] and figures['switch_count'] == 2  # one corner: turn and back
