"""docs/foxglove/wmr_layout.json: what the configuration gives (regenerate with
``python -m wmr_tools.foxglove_layout``), reading only topics the graph publishes (and so a bag
holds) or the layout's own scripts make, with the limits of config/robot.yaml and a log10 V_i
series for every mode of every scheme (both read here with yaml, independently of the
generator), and the robot's URDF in the 3D panel from /robot_description, its joints from
/wheel_states, placed by the transform a script makes of /odom."""
import json
import re
from pathlib import Path

import yaml

from wmr_tools import foxglove_layout

ROOT = Path(__file__).resolve().parents[3]
LAYOUT = ROOT / 'docs' / 'foxglove' / 'wmr_layout.json'
# The graph's topics (docs/architecture.md, the interface contract; README, "What a bag holds"),
# and what the live view adds.
GRAPH_TOPICS = {'/clock', '/odom', '/wheel_states', '/wheel_torque_cmd', '/reference',
                '/reference_path', '/reference_events', '/supervisor/state', '/robot_description'}
LIVE_VIEW_TOPICS = {'/tf'}


def layout() -> dict:
    return json.loads(LAYOUT.read_text())


def panels(node):
    """Every panel of the layout tree."""
    if node.get('type') == 'panel':
        yield node
    for item in node.get('items', []):
        yield from panels(item['content'])


def test_the_layout_file_is_what_the_configuration_gives():
    assert LAYOUT.read_text() == foxglove_layout.layout_text(str(ROOT / 'config'))
    assert foxglove_layout.main(['--config', str(ROOT / 'config'), '--out', str(LAYOUT),
                                 '--check']) == 0


def test_every_topic_read_is_published_by_the_graph_or_a_script_of_the_layout():
    doc = layout()
    scripts = doc['userScripts'].values()
    outputs = {re.search(r'export const output = "([^"]+)"', s['sourceCode']).group(1)
               for s in scripts}
    for s in scripts:
        inputs = json.loads(re.search(r'export const inputs = (\[[^\]]*\])', s['sourceCode']).group(1))
        assert set(inputs) <= GRAPH_TOPICS
    assert all(o.startswith('/studio_script/') for o in outputs)
    read = set()
    for panel in panels(doc['content']):
        config = panel['config']
        for series in config.get('paths', []):
            for key in ('value', 'xValuePath'):
                if key in series:
                    read.add(re.match(r'(/[A-Za-z0-9_/]+?)\.', series[key]).group(1))
        read |= set(config.get('topics', {}))
        for layer in config.get('layers', {}).values():
            read |= {layer[k] for k in ('topic', 'jointStatesTopic') if k in layer}
    assert read <= GRAPH_TOPICS | LIVE_VIEW_TOPICS | outputs, read - GRAPH_TOPICS - outputs
    kinds = {panel['panelType'] for panel in panels(doc['content'])}
    assert {'ThreeDee', 'Plot', 'StateTransitions'} <= kinds  # the SDK's panel types
    # the path and the robot in 3D, the mode from /supervisor/state, torques from /wheel_states
    three_d = next(p for p in panels(doc['content']) if p['panelType'] == 'ThreeDee')
    assert {'/reference_path', '/odom'} <= set(three_d['config']['topics'])
    values = [s['value'] for p in panels(doc['content']) for s in p['config'].get('paths', [])]
    assert '/supervisor/state.status[0].message' in values
    assert {'/wheel_states.effort[0]', '/wheel_states.effort[1]'} <= set(values)


def test_the_limits_and_modes_are_those_of_the_configuration():
    robot = yaml.safe_load((ROOT / 'config' / 'robot.yaml').read_text())
    limits = robot['/**']['ros__parameters']['limits']
    motion = layout()['userScripts']['wmr_motion']['sourceCode']
    for name in ('max_speed', 'max_lateral_accel', 'max_angular_accel'):
        assert re.search(rf'\b{name}: {float(limits[name])!r},', motion), name
        assert re.search(rf'\bmin_{name[4:]}: -{float(limits[name])!r},', motion), name
    modes = set()
    for path in (ROOT / 'config').glob('supervisor_*.yaml'):
        for section in yaml.safe_load(path.read_text()).values():
            modes |= set(section['ros__parameters']['automaton']['modes'])
    values = {s['value'] for p in panels(layout()['content']) for s in p['config'].get('paths', [])}
    assert {f'{foxglove_layout.SUPERVISOR_TOPIC}.log10_V_{m}' for m in modes} <= values
    # the plotted limit series exist in the script's output
    for value in values:
        if value.startswith(foxglove_layout.MOTION_TOPIC + '.'):
            assert re.search(rf'\b{value.split(".", 1)[1]}\b', motion), value


TOPIC_TYPES = {'/odom': 'nav_msgs/msg/Odometry', '/wheel_states': 'sensor_msgs/msg/JointState',
               '/supervisor/state': 'diagnostic_msgs/msg/DiagnosticArray',
               '/reference_path': 'nav_msgs/msg/Path'}


def resolve(type_name: str, fields: list[str]) -> str:
    """The type of ``type_name``'s field chain ``fields`` (sequences stepped into), from the ROS
    message classes; KeyError if a field does not exist."""
    from wmr_bag.reader import message_class
    current = type_name
    for name in fields:
        field_types = message_class(current).get_fields_and_field_types()
        current = field_types[name]
        for prefix in ('sequence<', ):
            if current.startswith(prefix):
                current = current[len(prefix):].split(',')[0].rstrip('>')
        current = current.split('[')[0]
        if '/' in current and '/msg/' not in current:
            package, base = current.split('/')
            current = f'{package}/msg/{base}'
    return current


def message_path_fields(path: str) -> tuple[str, list[str]]:
    """('/topic', [field, ...]) of a Foxglove message path, without indices and filters."""
    topic = next(t for t in sorted(TOPIC_TYPES, key=len, reverse=True) if path.startswith(t + '.'))
    rest = re.sub(r'\[[^\]]*\]|\{[^}]*\}', '', path[len(topic) + 1:])
    return topic, rest.split('.')


def test_every_message_path_of_the_graph_s_topics_names_fields_that_exist():
    values = [s.get(k) for p in panels(layout()['content']) for s in p['config'].get('paths', [])
              for k in ('value', 'xValuePath')]
    checked = 0
    for value in filter(None, values):
        if value.startswith('/studio_script/'):
            continue
        topic, fields = message_path_fields(value)
        assert resolve(TOPIC_TYPES[topic], fields) in ('double', 'string'), value
        checked += 1
    assert checked >= 7
    # the fields the scripts read
    for topic, path in (('/odom', 'header.stamp.sec'), ('/odom', 'header.stamp.nanosec'),
                        ('/odom', 'twist.twist.linear.x'), ('/odom', 'twist.twist.angular.z'),
                        ('/supervisor/state', 'status.message'),
                        ('/supervisor/state', 'status.values.key'),
                        ('/supervisor/state', 'status.values.value')):
        resolve(TOPIC_TYPES[topic], path.split('.'))
    scripts = ''.join(s['sourceCode'] for s in layout()['userScripts'].values())
    for text in ('m.header.stamp.sec', 'm.header.stamp.nanosec', 'm.twist.twist.linear.x',
                 'm.twist.twist.angular.z', 'status.message', 'status.values', 'kv.key', 'kv.value'):
        assert text in scripts, text


def test_the_3d_panel_draws_the_urdf_and_the_v_i_plot_is_logarithmic():
    three_d = next(p for p in panels(layout()['content']) if p['panelType'] == 'ThreeDee')
    (urdf,) = three_d['config']['layers'].values()
    assert urdf['layerId'] == 'foxglove.Urdf' and urdf['visible']
    assert (urdf['sourceType'], urdf['topic']) == ('topic', '/robot_description')
    # the wheel joints from the positions of /wheel_states: live and from a bag alike
    assert (urdf['controlMode'], urdf['jointStatesTopic']) == ('jointStates', '/wheel_states')
    # the base placed from /odom by the script (a bag holds no /tf)
    tf = layout()['userScripts']['wmr_tf']['sourceCode']
    assert 'export const inputs = ["/odom"];' in tf and 'FrameTransforms' in tf
    for field in ('m.header.frame_id', 'm.child_frame_id', 'm.pose.pose.position',
                  'm.pose.pose.orientation', 'm.header.stamp.sec', 'm.header.stamp.nanosec'):
        assert field in tf, field
    for path in ('header.frame_id', 'child_frame_id', 'pose.pose.position.x',
                 'pose.pose.orientation.w'):
        resolve('nav_msgs/msg/Odometry', path.split('.'))
    # every V_i series is log10 V_i, floored so that V = 0 (at the goal) stays finite
    lyapunov = next(p for p in panels(layout()['content'])
                    if p['panelType'] == 'Plot' and p['config']['paths'][0]['value'].startswith(
                        foxglove_layout.SUPERVISOR_TOPIC + '.log10_V_'))
    assert all('.log10_V_' in s['value'] for s in lyapunov['config']['paths'])
    assert 'log10' in lyapunov['config']['yAxisLabel']
    script = layout()['userScripts']['wmr_supervisor']['sourceCode']
    assert 'Math.log10(Math.max(v, 1e-12))' in script
