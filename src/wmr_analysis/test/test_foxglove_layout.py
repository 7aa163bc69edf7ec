"""docs/foxglove/wmr_layout.json: what the configuration gives (regenerate with
``python -m wmr_analysis.foxglove_layout``), reading only topics the graph publishes (and so a bag
holds) or the layout's own scripts make, with the limits of config/robot.yaml and a V_i series for
every mode of every scheme (both read here with yaml, independently of the generator)."""
import json
import re
from pathlib import Path

import yaml

from wmr_analysis import foxglove_layout

ROOT = Path(__file__).resolve().parents[3]
LAYOUT = ROOT / 'docs' / 'foxglove' / 'wmr_layout.json'
# The graph's topics (docs/architecture.md, the interface contract; README, "What a bag holds"),
# and what the live view adds.
GRAPH_TOPICS = {'/clock', '/odom', '/wheel_states', '/wheel_torque_cmd', '/reference',
                '/reference_path', '/reference_events', '/supervisor/state'}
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
    assert {f'{foxglove_layout.SUPERVISOR_TOPIC}.V_{m}' for m in modes} <= values
    # the plotted limit series exist in the script's output
    for value in values:
        if value.startswith(foxglove_layout.MOTION_TOPIC + '.'):
            assert re.search(rf'\b{value.split(".", 1)[1]}\b', motion), value
