"""A scenario's configuration, read from the same parameter files the nodes are started with
(no rclpy).

``scripts/run_scenario.sh`` starts each node with ``config/robot.yaml``, ``config/scenario.yaml``,
the node's own file (``wmr_scenario.node_files``), the scenario's trajectory override and any extra
``--params-file``; :func:`load_scenario` reads the same files for each role, validates them with the
same schemas, and builds the cores.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Sequence

from wmr_common.params import (ConfigError, check_sections_apply, default_config_dir,
                               load_parameter_files, read_parameter_file, validate)
from wmr_common.protocol import KNOWN_RESETS
from wmr_common.shared import SHARED, SHARED_NAMES, Limits, RobotParams, ScenarioParams
from wmr_controllers.interface import Controller
from wmr_controllers.registry import controller_values, make_controller
from wmr_dynamics_sim.plant_config import PLANT_SCHEMA, PlantConfig
from wmr_supervisor.automaton import Automaton, load_automaton, supervisor_schema
from wmr_supervisor.schemes import controllers_of
from wmr_supervisor.signals import signal_names
from wmr_trajectory.trajectories import TRAJECTORY_SCHEMA, Trajectory, make_trajectory

from .node_files import GRAPH_NODES, node_files


def check_extra_files(scheme: str, config_dir: str, extra_files: Sequence[str],
                      namespace: str = '/') -> list[str]:
    """The nodes a section of ``extra_files`` may name: those of the graph of ``scheme``
    (:data:`GRAPH_NODES` and the scheme's controllers) and every controller node that
    config/controllers.yaml or one of ``extra_files`` defines (a section with a ``kind``), so that one
    file serves every scheme, as config/variants/ do. A section that applies to none of them is
    refused (ConfigError), as a misspelt node name would otherwise be ignored."""
    nodes = list(GRAPH_NODES) + controllers_of(scheme, config_dir, extra_files)
    defined = dict(read_parameter_file(os.path.join(config_dir, 'controllers.yaml')))
    for path in extra_files:
        defined.update({s: v for s, v in read_parameter_file(path).items() if 'kind' in v})
    for section in defined:
        name = section.rstrip('/').rsplit('/', 1)[-1]
        if name not in nodes and '*' not in name:
            nodes.append(name)
    check_sections_apply(extra_files, nodes, namespace)
    return nodes


@dataclass
class ScenarioConfig:
    trajectory_name: str
    scheme: str
    period: float
    robot: RobotParams
    limits: Limits
    scenario: ScenarioParams
    plant: PlantConfig
    trajectory: Trajectory
    automaton: Automaton
    mlf_tolerances: tuple[float, float]
    controllers: dict[str, Controller]  # controller node name -> core
    files: dict[str, list[str]]
    rate_change: float = 3.0  # the generator's rate_change (config/trajectory.yaml)


def _values(files: Sequence[str], node: str, schema, overrides: dict[str, Any] | None = None):
    raw = load_parameter_files(files, node)
    raw.update(overrides or {})
    return validate(tuple(schema) + SHARED, raw, node, SHARED_NAMES)


def load_scenario(trajectory: str, scheme: str, config_dir: str | None = None,
                  extra_files: Sequence[str] = ()) -> ScenarioConfig:
    """Read and validate every role's parameters for a run of ``trajectory`` under the scheme
    named ``scheme`` (``'1'``: hybrid, ``'2'``: Controller 1 only, or any other scheme:
    ``wmr_supervisor.schemes``).

    Raises ConfigError naming the node and the parameter (``scheme`` for an unknown scheme).
    """
    config_dir = config_dir or default_config_dir()
    check_extra_files(scheme, config_dir, extra_files)
    files = {node: node_files(config_dir, node, scheme, extra_files)
             for node in ('plant', 'trajectory_generator', 'supervisor')}

    plant_values = _values(files['plant'], 'plant', PLANT_SCHEMA)
    plant = PlantConfig.from_values(plant_values)
    robot, limits = plant.robot, Limits.from_values(plant_values)
    scenario = ScenarioParams.from_values(plant_values)

    traj_values = _values(files['trajectory_generator'], 'trajectory_generator', TRAJECTORY_SCHEMA,
                          {'trajectory': trajectory})
    traj = make_trajectory(traj_values)

    raw = load_parameter_files(files['supervisor'], 'supervisor')
    sup_values = validate(tuple(supervisor_schema(raw)) + SHARED, raw, 'supervisor', SHARED_NAMES)
    automaton = load_automaton(sup_values, signal_names(sup_values['automaton.modes'] or []),
                               KNOWN_RESETS)

    controllers = {}
    for name in automaton.controllers:
        files.setdefault(name, node_files(config_dir, name, scheme, extra_files))
        controllers[name] = make_controller(
            controller_values(load_parameter_files(files[name], name), name))
    return ScenarioConfig(trajectory, scheme, plant.period, robot, limits, scenario, plant, traj,
                          automaton, (sup_values['mlf.abs_tolerance'], sup_values['mlf.rel_tolerance']),
                          controllers, files, traj_values['rate_change'])


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m wmr_scenario.scenario check --scheme NAME [--namespace NS] [--params-file F ...]``:
    the check scripts/run_scenario.sh makes of its --params-file files before it starts a node."""
    import argparse
    import sys
    parser = argparse.ArgumentParser(allow_abbrev=False, prog='python -m wmr_scenario.scenario',
                                     description='Checks the extra parameter files of a run.')
    sub = parser.add_subparsers(dest='command', required=True)
    check = sub.add_parser('check', allow_abbrev=False,
                           help='refuse a section that applies to no node of the graph')
    check.add_argument('--scheme', required=True)
    check.add_argument('--namespace', default='/')
    check.add_argument('--config', default=None, help='config directory (default: $WMR_ROOT/config)')
    check.add_argument('--params-file', action='append', default=[])
    args = parser.parse_args(argv)
    try:
        check_extra_files(args.scheme, args.config or default_config_dir(), args.params_file,
                          '/' + args.namespace.strip('/'))
    except ConfigError as exc:
        print(f'scenario: error: {exc}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
