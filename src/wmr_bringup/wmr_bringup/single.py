"""One node of the graph started by hand: what ``scripts/run_<node>.sh`` runs.

    python -m wmr_bringup.single NODE [--scheme NAME] [--config DIR]

prints the node's package, its executable and its parameter files, one a line, as the bring-up
gives them (:func:`wmr_bringup.spec.node_spec`, :func:`wmr_scenario.node_files.node_files`); a
node name that is not one of the graph's is a controller (the generic executable under that
name). ``scripts/lib/run_node.sh`` reads these lines and runs
``ros2 run PACKAGE EXECUTABLE --ros-args --params-file FILE ... ARGS``.
Exit status 2 with one line for an unknown scheme or an unreadable file.
"""
from __future__ import annotations

import argparse
import sys
from typing import Sequence

from wmr_scenario.node_files import GRAPH_NODES
from wmr_common.params import ConfigError, default_config_dir

from .spec import RunConfig, node_spec


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='python -m wmr_bringup.single', allow_abbrev=False,
        description="A node's package, executable and parameter files, one a line.")
    parser.add_argument('node', help='plant, trajectory_generator, supervisor, recorder, '
                        'scenario_monitor, live_view, or a controller node name')
    parser.add_argument('--scheme', default='1', help="the supervisor's scheme (default 1)")
    parser.add_argument('--config', default=None, help='the configuration directory')
    args = parser.parse_args(argv)
    config = RunConfig('', args.scheme, args.config or default_config_dir())
    try:
        spec = node_spec(args.node, config, controller=args.node not in GRAPH_NODES)
    except ConfigError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    print('\n'.join((spec.package, spec.executable, *spec.files)))
    return 0


if __name__ == '__main__':
    sys.exit(main())
