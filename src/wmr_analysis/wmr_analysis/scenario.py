"""A scenario's configuration, read from the same parameter files the nodes are started with
(no rclpy).

``scripts/run_scenario.sh`` starts each node with ``config/robot.yaml``, ``config/scenario.yaml``,
the node's own file (``NODE_FILES``), the scenario's trajectory override and any extra
``--params-file``; :func:`load_scenario` reads the same files for each role, validates them with the
same schemas, and builds the cores.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Sequence

from wmr_common.params import ConfigError, load_parameter_files, validate
from wmr_common.shared import SHARED, SHARED_NAMES, Limits, RobotParams, ScenarioParams
from wmr_controllers.controllers import CONTROLLER_SCHEMA, TrackingController, make_controller
from wmr_dynamics_sim.plant_config import PLANT_SCHEMA, PlantConfig
from wmr_supervisor.automaton import Automaton, load_automaton, supervisor_schema
from wmr_supervisor.signals import RESETS, signal_names
from wmr_trajectory.trajectories import TRAJECTORY_SCHEMA, Trajectory, make_trajectory

SHARED_FILES = ('robot.yaml', 'scenario.yaml')
NODE_FILES = {
    'plant': ('plant.yaml',),
    'trajectory_generator': ('trajectory.yaml',),
    'position_controller': ('controllers.yaml',),
    'heading_controller': ('controllers.yaml',),
    'supervisor': (),  # supervisor_scheme<N>.yaml, chosen by the scheme
}
SCHEMES = (1, 2)


def default_config_dir() -> str:
    """``$WMR_ROOT/config`` (set by scripts/env.sh), else ``config`` in the working directory."""
    root = os.environ.get('WMR_ROOT')
    return os.path.join(root, 'config') if root else os.path.abspath('config')


def supervisor_file(scheme: int | str) -> str:
    return f'supervisor_scheme{scheme}.yaml'


@dataclass
class ScenarioConfig:
    trajectory_name: str
    scheme: int | str
    period: float
    robot: RobotParams
    limits: Limits
    scenario: ScenarioParams
    plant: PlantConfig
    trajectory: Trajectory
    automaton: Automaton
    mlf_tolerances: tuple[float, float]
    controllers: dict[str, TrackingController]  # controller node name -> core
    files: dict[str, list[str]]


def node_files(config_dir: str, node: str, scheme: int | str, extra: Sequence[str] = ()) -> list[str]:
    own = NODE_FILES.get(node, ('controllers.yaml',))  # any further controller node: controllers.yaml
    if node == 'supervisor':
        own = (supervisor_file(scheme),)
    return [os.path.join(config_dir, f) for f in SHARED_FILES + tuple(own)] + list(extra)


def _values(files: Sequence[str], node: str, schema, overrides: dict[str, Any] | None = None):
    raw = load_parameter_files(files, node)
    raw.update(overrides or {})
    return validate(tuple(schema) + SHARED, raw, node, SHARED_NAMES)


def load_scenario(trajectory: str, scheme: int | str, config_dir: str | None = None,
                  extra_files: Sequence[str] = ()) -> ScenarioConfig:
    """Read and validate every role's parameters for a run of ``trajectory`` under ``scheme``
    (1: hybrid, 2: Controller 1 only, or the name of another ``supervisor_scheme<name>.yaml``).

    Raises ConfigError naming the node and the parameter.
    """
    config_dir = config_dir or default_config_dir()
    files = {node: node_files(config_dir, node, scheme, extra_files) for node in NODE_FILES}
    if not os.path.isfile(os.path.join(config_dir, supervisor_file(scheme))):
        raise ConfigError('scheme', f'no automaton file {supervisor_file(scheme)} in {config_dir}')

    plant_values = _values(files['plant'], 'plant', PLANT_SCHEMA)
    plant = PlantConfig.from_values(plant_values)
    robot, limits = plant.robot, Limits.from_values(plant_values)
    scenario = ScenarioParams.from_values(plant_values)

    traj_values = _values(files['trajectory_generator'], 'trajectory_generator', TRAJECTORY_SCHEMA,
                          {'trajectory': trajectory})
    traj = make_trajectory(traj_values)

    raw = load_parameter_files(files['supervisor'], 'supervisor')
    sup_values = validate(tuple(supervisor_schema(raw)) + SHARED, raw, 'supervisor', SHARED_NAMES)
    automaton = load_automaton(sup_values, signal_names(sup_values['automaton.modes'] or []), RESETS)

    controllers = {}
    for name in automaton.controllers:
        files.setdefault(name, node_files(config_dir, name, scheme, extra_files))
        values = _values(files[name], name, CONTROLLER_SCHEMA)
        controllers[name] = make_controller(values['kind'], RobotParams.from_values(values),
                                            Limits.from_values(values), values['kp'], values['kd'],
                                            values['control_period'],
                                            values['disturbance_compensation'],
                                            values['disturbance_gain'])
    return ScenarioConfig(trajectory, scheme, plant.period, robot, limits, scenario, plant, traj,
                          automaton, (sup_values['mlf.abs_tolerance'], sup_values['mlf.rel_tolerance']),
                          controllers, files)
