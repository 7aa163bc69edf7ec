"""A third controller kind and a three-mode automaton, added the way a user adds them: one class
registered in the controller registry, one parameter block for its node, one automaton file --
no other file of the workspace changes. It runs offline and in the in-process graph.

The toy kind is Controller 1 with its gains scaled by a parameter of its own, ``gain_scale``. With
``gain_scale: 1.0`` it is Controller 1 exactly, so a three-mode automaton whose ``settle`` mode
runs the toy controller must give the same run, step for step, as ``config/supervisor_three_mode.yaml``
(whose ``settle`` runs Controller 1): the registry, the node's kind selection and the supervisor's
Lyapunov copy of the toy controller are all on that path.
"""
import shutil
import sys
from pathlib import Path

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from wmr_bringup.inprocess import assert_graph_equals_offline, run_in_one_process
from wmr_common.params import default_config_dir
CONFIG = Path(default_config_dir())

from wmr_tools.monitor_node import EXIT_COMPLETE
from wmr_analysis.offline import run_metrics
from wmr_scenario.scenario import load_scenario
from wmr_common.params import DOUBLE, Param
from wmr_controllers.controllers import PositionController
from wmr_controllers.registry import kinds, register

# A short polyline: one corner, so that all three modes and their edges are used.
WAYPOINTS = [0.0, 0.0, 1.5, 0.0, 1.5, 1.0]


class ScaledPositionController(PositionController):
    """The toy kind: Controller 1 with K_p scaled by gain_scale^2 and K_d by gain_scale (the same
    damping ratio, the natural frequency times gain_scale)."""

    kind = 'scaled_position'
    SCHEMA = PositionController.SCHEMA + (
        Param('gain_scale', DOUBLE, 1.0, 'factor on the natural frequency of Controller 1',
              low=0.0, low_open=True),)

    @classmethod
    def from_values(cls, values):
        s = values['gain_scale']
        return super().from_values({**values, 'kp': [k * s * s for k in values['kp']],
                                    'kd': [k * s for k in values['kd']]})


if ScaledPositionController.kind not in kinds():
    register(ScaledPositionController)


def toy_config(tmp_path: Path, gain_scale: float) -> tuple[Path, Path]:
    """A config directory with the automaton ``toy`` (the three-mode automaton, ``settle`` on
    ``toy_controller``) and the parameter block of ``toy_controller`` (a file of its own)."""
    config = tmp_path / 'config'
    shutil.copytree(CONFIG, config)
    automaton = yaml.safe_load((CONFIG / 'supervisor_three_mode.yaml').read_text())
    modes = automaton['/**/supervisor']['ros__parameters']['automaton']['mode']
    modes['settle'] = {'controller': 'toy_controller'}
    (config / 'supervisor_toy.yaml').write_text(yaml.safe_dump(automaton))
    position = yaml.safe_load((CONFIG / 'controllers.yaml').read_text())['/**/position_controller']
    block = {'toy_controller': {'ros__parameters': {
        **position['ros__parameters'], 'kind': 'scaled_position', 'gain_scale': gain_scale}},
        'trajectory_generator': {'ros__parameters': {'polyline': {'waypoints': WAYPOINTS}}}}
    extra = tmp_path / 'toy_controller.yaml'
    extra.write_text(yaml.safe_dump(block))
    return config, extra


def offline(config, extra, scheme):
    return run_metrics(load_scenario('polyline', scheme, str(config), [str(extra)]))


def test_a_registered_kind_runs_offline_in_its_own_mode(tmp_path):
    config, extra = toy_config(tmp_path, 1.0)
    toy_metrics, toy = offline(config, extra, 'toy')
    base_metrics, base = offline(config, extra, 'three_mode')
    # track-turn-settle-track through the corner; after the goal, where the robot (6 cm past it)
    # turns round to come back to rest, its heading error trips the corner edge again
    assert toy_metrics['completed'] and toy_metrics['switch_count'] >= 3
    reached = toy_metrics['goal_reached_time_s']
    assert [t['target'] for t in toy.data.transitions if t['stamp'] <= reached] == \
        ['turn', 'settle', 'track']
    assert 'settle' in toy.data.mode
    np.testing.assert_array_equal(np.column_stack([toy.data.x, toy.data.y]),
                                  np.column_stack([base.data.x, base.data.y]))
    np.testing.assert_array_equal(toy.data.lyapunov['settle'], base.data.lyapunov['settle'])
    # its own parameter is read: another gain scale is another run
    config2, extra2 = toy_config(tmp_path / 'other', 2.0)
    _, other = offline(config2, extra2, 'toy')
    assert not np.array_equal(other.data.x[:len(toy.data.x)], toy.data.x[:len(other.data.x)])


def test_a_registered_kind_runs_on_the_in_process_graph_as_offline(tmp_path):
    config, extra = toy_config(tmp_path, 1.5)
    _, run = offline(config, extra, 'toy')
    assert 'settle' in run.data.mode
    verdict, odom, transitions, plant = run_in_one_process(
        tmp_path / 'graph', 'polyline', 'toy', config_dir=config, extra_files=[extra],
        timeout=600.0)
    assert verdict == EXIT_COMPLETE
    assert_graph_equals_offline(odom, transitions, run.data)
    assert plant.command_timeouts == 0


