"""Nodes of the graph composed in one process, on one context: what rclcpp's component container
does for C++ nodes (rclpy has none). Each node gets its own ROS arguments -- its parameter files,
its remappings, the namespace -- exactly those it gets when it runs alone (``Node(cli_args=...)``),
so a composed node is configured as the same node in its own process.

Used by the composed loop (``wmr_bringup.loop``) and by tests that spin the graph in their own
process (:func:`compose`, with the test's executor).
"""
from __future__ import annotations

import importlib
import time
from typing import Any, Callable, Iterable, Sequence

from rclpy.node import Node

from wmr_common.node_support import Member, enable_bus, register_command_line

from .spec import STEPPING_NODE, GraphSpec, NodeSpec

READY_TIMEOUT = 30.0  # s (wall) the graph is given to be ready before the supervisor joins anyway
READY_POLL = 0.02     # s between two looks at the graph while waiting


def resolve(target: str) -> Any:
    """``'package.module:Name.attr'`` -> that object."""
    module, _, attribute = target.partition(':')
    value: Any = importlib.import_module(module)
    for part in attribute.split('.'):
        value = getattr(value, part)
    return value


def build_node(spec: NodeSpec, context, namespace: str = '', **kwargs) -> Member:
    """Node ``spec`` on ``context`` with its own arguments; a :class:`Member` with its stop hook.
    ``kwargs`` go to the node class beside the spec's own (``exit_on_verdict=False``...)."""
    if spec.factory is None:
        raise ValueError(f'node {spec.name} cannot be composed (it runs in a process of its own)')
    arguments = spec.ros_arguments(namespace)
    register_command_line(context, arguments, spec.name)
    node = resolve(spec.factory)(context=context, cli_args=arguments, **{**spec.kwargs, **kwargs})
    return Member(node, resolve(spec.at_stop) if spec.at_stop else None)


def missing(node: Node, services: Sequence[str], subscriptions: dict[str, list[str]]) -> list[str]:
    """What of ``services`` (fully qualified) and ``subscriptions`` (topic -> the node names that
    must have subscribed to it) the ROS graph, as ``node`` sees it, does not have yet."""
    offered = {name for name, _ in node.get_service_names_and_types()}
    out = [f'service {s}' for s in services if s not in offered]
    for topic, readers in subscriptions.items():
        present = {info.node_name for info in node.get_subscriptions_info_by_topic(topic)}
        out += [f'{reader} subscribed to {topic}' for reader in readers if reader not in present]
    return out


def wait_until_ready(node: Node, graph: GraphSpec, stop: Callable[[], bool] = lambda: False,
                     timeout: float = READY_TIMEOUT, spin: Callable[[float], None] | None = None
                     ) -> list[str]:
    """Wait until the graph is ready for the supervisor (:meth:`GraphSpec.ready_before_supervisor`),
    ``stop()`` is true, or ``timeout`` s pass; what is still missing (empty: ready).
    ``spin(seconds)`` spins the caller's executor meanwhile, if it has one."""
    services, subscriptions = graph.ready_before_supervisor()
    deadline = time.monotonic() + timeout
    while True:
        left = missing(node, services, subscriptions)
        if not left or stop() or time.monotonic() > deadline:
            return left
        if spin is not None:
            spin(READY_POLL)
        else:
            time.sleep(READY_POLL)


def compose(graph: GraphSpec, context, members: list, stop: Callable[[], bool] = lambda: False,
            spin: Callable[[float], None] | None = None, log: Callable[[str], None] = print,
            nodes: Iterable[NodeSpec] | None = None, **kwargs_by_node: dict) -> list[Member]:
    """Build the loop nodes of ``graph`` (or ``nodes``) on ``context`` in order, appending each to
    ``members`` as it exists. The supervisor joins last, once the graph is ready for it (or
    :data:`READY_TIMEOUT` has passed: it then reports what is missing itself).
    ``kwargs_by_node[name]`` go to that node's class. The nodes take their step topics from each
    other through the context's bus (:mod:`wmr_common.intra`), delivered on the executor given to
    :func:`wmr_common.intra.attach` (``run_nodes`` does it)."""
    enable_bus(context)
    for spec in (graph.loop_nodes if nodes is None else nodes):
        if spec.name == STEPPING_NODE and members:
            left = wait_until_ready(members[0].node, graph, stop, spin=spin)
            if stop():
                return members
            if left:
                log(f'not ready after {READY_TIMEOUT:g} s: {", ".join(left)}; the supervisor '
                    'starts anyway')
        members.append(build_node(spec, context, graph.config.namespace,
                                  **kwargs_by_node.get(spec.name, {})))
    return members
