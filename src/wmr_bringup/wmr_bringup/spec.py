"""The graph of a run, as data (no rclpy): which nodes there are, the executable, the parameter files
and the arguments of each, the process each runs in under each layout, the order in which they
start and stop, and what must be on the ROS graph before the node that starts the stepping joins.

    graph = graph_of(RunConfig(trajectory='dense', scheme='1', config_dir='config', ...))
    graph.processes('composed')   # [Process('recorder', ...), ..., Process('loop', nodes=...)]

Everything that starts a graph reads it: the run command (``wmr_bringup.run``), the composed loop
(``wmr_bringup.loop``), one node started by hand (``wmr_bringup.single``, behind
``scripts/run_<node>.sh``) and the in-process compositions of the tests
(``wmr_bringup.composition``). Which parameter files a node gets is
:func:`wmr_scenario.node_files.node_files`, which the offline runner reads too.

The layouts (docs/architecture.md, "Layouts"):

* ``processes`` -- every node its own process;
* ``composed`` -- the control loop (plant, trajectory generator, the scheme's controllers,
  supervisor) in one process on one executor and one thread, ``loop``; the listeners (recorder,
  monitor, live view) in processes of their own, so that they never take the loop's time.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Sequence

from wmr_scenario.node_files import node_files
from wmr_supervisor.schemes import controllers_of

LAYOUTS = ('composed', 'processes')
LOOP_PROCESS = 'loop'

# Node name -> (package, executable, the node class for a composition, what runs at its stop).
# The controllers are the generic executable under their own node name. Every node can be
# composed; the layouts compose the loop nodes only (GraphSpec.processes).
NODES = {
    'plant': ('wmr_dynamics_sim', 'plant', 'wmr_dynamics_sim.plant_node:PlantNode',
              'wmr_dynamics_sim.plant_node:log_summary'),
    'trajectory_generator': ('wmr_trajectory', 'trajectory_generator',
                             'wmr_trajectory.generator_node:TrajectoryGeneratorNode', None),
    'supervisor': ('wmr_supervisor', 'supervisor', 'wmr_supervisor.supervisor_node:SupervisorNode',
                   'wmr_supervisor.supervisor_node:SupervisorNode.exit_status'),
    'recorder': ('wmr_bag', 'recorder', 'wmr_bag.recorder_node:RecorderNode',
                 'wmr_bag.recorder_node:RecorderNode.finish'),
    'scenario_monitor': ('wmr_tools', 'scenario_monitor',
                         'wmr_tools.monitor_node:ScenarioMonitorNode', None),
    'live_view': ('wmr_tools', 'live_view', 'wmr_tools.live_view_node:LiveViewNode',
                  'wmr_tools.live_view_node:LiveViewNode.stop'),
}
CONTROLLER = ('wmr_controllers', 'controller', 'wmr_controllers.controller_node:ControllerNode',
              None)
# Keyword arguments of a node class when composed (what the node's own main passes).
COMPOSED_KWARGS = {'supervisor': {'exit_on_startup_failure': True}}
LISTENERS = ('recorder', 'scenario_monitor', 'live_view')
# The node whose first state lets the plant take its first step: it joins last, once the graph
# is ready (GraphSpec.ready_before_supervisor).
STEPPING_NODE = 'supervisor'


@dataclass(frozen=True)
class RunConfig:
    """What a run is: the trajectory, the scheme, the configuration and the options."""
    trajectory: str
    scheme: str
    config_dir: str
    extra_files: tuple[str, ...] = ()
    overrides_file: str | None = None  # the run's own parameter file, given last to every node
    namespace: str = ''                # '' or 'robot1' or 'fleet/robot1'
    record: bool = True
    monitor: bool = True
    live_view: bool = False


@dataclass(frozen=True)
class NodeSpec:
    """One node of the graph."""
    name: str
    package: str
    executable: str
    files: tuple[str, ...]
    arguments: tuple[str, ...] = ()     # further ROS arguments (the controllers' -r __node:=NAME)
    factory: str | None = None          # 'module:Class' when it can be composed
    at_stop: str | None = None          # 'module:function' run at its stop, with the context up
    kwargs: dict = field(default_factory=dict)

    @property
    def listener(self) -> bool:
        return self.name in LISTENERS

    def ros_arguments(self, namespace: str = '') -> list[str]:
        """``--ros-args`` with the node's parameter files, its arguments and the namespace."""
        args = ['--ros-args']
        for path in self.files:
            args += ['--params-file', path]
        args += list(self.arguments)
        if namespace:
            args += ['-r', f'__ns:=/{namespace}']
        return args


@dataclass(frozen=True)
class Process:
    """One process of a layout: a node's own, or the composed loop (``nodes`` several)."""
    name: str
    nodes: tuple[NodeSpec, ...]

    @property
    def listener(self) -> bool:
        return all(n.listener for n in self.nodes)


@dataclass(frozen=True)
class GraphSpec:
    config: RunConfig
    nodes: tuple[NodeSpec, ...]   # in start order; the stepping node last
    controllers: tuple[str, ...]

    def node(self, name: str) -> NodeSpec:
        return next(n for n in self.nodes if n.name == name)

    @property
    def loop_nodes(self) -> tuple[NodeSpec, ...]:
        return tuple(n for n in self.nodes if not n.listener)

    def processes(self, layout: str) -> list[Process]:
        """The processes of ``layout``, in start order: the listeners first (the recorder must be
        there before the first step), then the loop, the supervisor last of all."""
        if layout not in LAYOUTS:
            raise ValueError(f'layout must be one of {", ".join(LAYOUTS)} (got {layout!r})')
        listeners = [Process(n.name, (n,)) for n in self.nodes if n.listener]
        if layout == 'composed':
            return listeners + [Process(LOOP_PROCESS, self.loop_nodes)]
        return listeners + [Process(n.name, (n,)) for n in self.loop_nodes]

    def stop_order(self, layout: str) -> list[list[str]]:
        """Process names in groups, stopped one group after the other: the plant first (no new
        steps), the supervisor (before the controllers whose services it watches: a controller
        gone first is a fault to it), the others together, the recorder last (it must take every
        message the others published)."""
        names = [p.name for p in self.processes(layout)]
        first = ['loop'] if layout == 'composed' else ['plant', 'supervisor']
        groups = [[n] for n in first if n in names]
        others = [n for n in names if n not in first and n != 'recorder']
        if others:
            groups.append(others)
        if 'recorder' in names:
            groups.append(['recorder'])
        return groups

    def qualified(self, name: str) -> str:
        """A relative topic or service name in the graph's namespace (``/robot1/clock``)."""
        ns = self.config.namespace
        return f'/{ns}/{name}' if ns else f'/{name}'

    def ready_before_supervisor(self) -> tuple[list[str], dict[str, list[str]]]:
        """What must be on the graph before the supervisor joins (its first state lets the plant
        step): the services it calls from its first step -- the generator's ``hold`` and each
        controller's ``change_state`` (its lifecycle) -- and, per topic, the listener nodes that must have subscribed to
        it (the recorder to the plant's clock, odom and wheel states, so that it records them from
        step 0 without relying on their history, which a lockstep loop can outrun before a late
        subscription; the monitor to the supervisor's state)."""
        services = [self.qualified('trajectory_generator/hold')]
        services += [self.qualified(f'{c}/change_state') for c in self.controllers]
        subscriptions: dict[str, list[str]] = {}
        names = {n.name for n in self.nodes}
        if 'recorder' in names:
            for topic in ('clock', 'odom', 'wheel_states'):
                subscriptions.setdefault(self.qualified(topic), []).append('recorder')
        if 'scenario_monitor' in names:
            subscriptions.setdefault(self.qualified('supervisor/state'), []).append(
                'scenario_monitor')
        return services, subscriptions

    def graph_node_names(self) -> list[str]:
        """The node names a second graph in the same namespace would share with this one."""
        return [n.name for n in self.nodes]


def node_spec(name: str, config: RunConfig, controller: bool = False) -> NodeSpec:
    """The spec of node ``name`` under ``config`` (``controller``: a controller of the scheme)."""
    package, executable, factory, at_stop = CONTROLLER if controller else NODES[name]
    files = node_files(config.config_dir, name, config.scheme, config.extra_files)
    if config.overrides_file:
        files.append(config.overrides_file)
    return NodeSpec(name, package, executable, tuple(os.path.abspath(f) for f in files),
                    ('-r', f'__node:={name}') if controller else (), factory, at_stop,
                    dict(COMPOSED_KWARGS.get(name, {})))


def graph_of(config: RunConfig, controllers: Sequence[str] | None = None) -> GraphSpec:
    """The graph of a run: the recorder (``config.record``), the monitor and the live view
    (``config.live_view``), then the plant, the generator, the controllers the scheme's automaton
    names (``controllers``, default :func:`wmr_supervisor.schemes.controllers_of`) and the
    supervisor.

    Raises ConfigError for an unknown scheme or unreadable files (controllers_of).
    """
    if controllers is None:
        controllers = controllers_of(config.scheme, config.config_dir, config.extra_files)
    listeners = [name for name, wanted in (('recorder', config.record),
                                           ('live_view', config.live_view),
                                           ('scenario_monitor', config.monitor)) if wanted]
    nodes = [node_spec(name, config) for name in listeners]
    nodes += [node_spec('plant', config), node_spec('trajectory_generator', config)]
    nodes += [node_spec(name, config, controller=True) for name in controllers]
    nodes.append(node_spec(STEPPING_NODE, config))
    return GraphSpec(config, tuple(nodes), tuple(controllers))
