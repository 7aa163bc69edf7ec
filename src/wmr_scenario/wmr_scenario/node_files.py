"""Which parameter files each node of a graph gets (no rclpy, no numba: the bring-up and the
scripts/run_<node>.sh read it before any node starts, the offline runner reads it too).

The one home of which files a node gets: the bring-up (``wmr_bringup.spec``), the
scripts/run_<node>.sh (through ``python -m wmr_bringup.single``) and the offline runner
(``wmr_scenario.scenario``) read it.
"""
from __future__ import annotations

import os
from typing import Sequence

from wmr_common.params import SHARED_FILES
from wmr_supervisor.schemes import scheme_file

# The own parameter files of each node of the graph (after config/robot.yaml and scenario.yaml,
# SHARED_FILES); any other node is a controller, whose files are controllers.yaml and the scheme's
# file (a scheme file may carry the blocks of the controllers it names: a controller package's
# scheme is then one file, docs/architecture.md, "Writing a controller package").
NODE_FILES = {
    'plant': ('plant.yaml',),
    'trajectory_generator': ('trajectory.yaml',),
    'supervisor': (),  # the scheme's file (wmr_supervisor.schemes)
    'recorder': ('recorder.yaml',),
    'scenario_monitor': (),
    'live_view': ('live_view.yaml',),
}
CONTROLLER_FILES = ('controllers.yaml',)
# The nodes of a run's graph besides the controllers its automaton names (wmr_bringup.spec).
GRAPH_NODES = tuple(NODE_FILES)


def node_files(config_dir: str, node: str, scheme: str, extra: Sequence[str] = ()) -> list[str]:
    """The parameter files of node ``node`` in a graph of scheme ``scheme``, in the order the node
    gets them: the shared files, the node's own (:data:`NODE_FILES`; any other node is a controller:
    :data:`CONTROLLER_FILES` and the scheme's file; the supervisor: the scheme's file), then
    ``extra`` (later files win)."""
    own = NODE_FILES.get(node, CONTROLLER_FILES)
    own_paths = [os.path.join(config_dir, f) for f in own]
    if node == 'supervisor':
        own_paths = [scheme_file(scheme, config_dir)]
    elif node not in NODE_FILES:
        own_paths.append(scheme_file(scheme, config_dir))
    return [os.path.join(config_dir, f) for f in SHARED_FILES] + own_paths + list(extra)
