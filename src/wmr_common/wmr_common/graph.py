"""Several nodes of the graph in one process, on a private rclpy context (the integration tests'
harness, and the single-process run of ``benchmarks/benchmark.py``).

    from wmr_common.graph import Graph
    with Graph(tmp_path, overrides={'plant': {'lockstep_timeout': 0.2}}) as graph:
        plant = graph.add(PlantNode)
        graph.spin_until(lambda: plant.step >= 10, timeout=10.0, what='ten steps')

The context is initialised with ``--ros-args --params-file`` for the configuration files (the same
files the scripts pass: ``config/robot.yaml``, ``config/scenario.yaml`` and every node's own file,
from ``$WMR_ROOT/config``, set by scripts/env.sh, else ``config`` in the working directory)
followed by a temporary file holding ``overrides``; each node picks its own section, exactly as
when it runs alone. One rclpy EventsExecutor spins every node added (as each node's process does).
Leaving the ``with`` block (or :meth:`Graph.close`) destroys the nodes and shuts the context down.
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, TypeVar

import rclpy
import yaml
from rclpy.context import Context
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from .node_support import events_executor
from .params import default_config_dir, nested

def config_files(scheme: str = '1', config_dir: str | Path | None = None) -> list[Path]:
    """The parameter files of the whole graph for supervisor scheme ``scheme``
    (``supervisor_<scheme>.yaml``), in ``config_dir`` (default
    :func:`~wmr_common.params.default_config_dir`)."""
    config = Path(config_dir or default_config_dir())
    return [config / name for name in (
        'robot.yaml', 'scenario.yaml', 'plant.yaml', 'trajectory.yaml', 'controllers.yaml',
        f'supervisor_{scheme}.yaml', 'recorder.yaml')]


def write_parameter_file(path: Path, sections: Mapping[str, Mapping[str, Any]]) -> Path:
    """Write ``{node name or '/**': {dotted parameter name: value}}`` as a ROS 2 parameter file."""
    document = {section: {'ros__parameters': nested(values)} for section, values in sections.items()}
    path.write_text(yaml.safe_dump(document, sort_keys=False), encoding='utf-8')
    return path


NodeT = TypeVar('NodeT', bound=Node)


class Graph:
    """Nodes in one process: a private context, one executor, a wall-time-bounded spin."""

    def __init__(self, tmp_path: Path | None = None,
                 overrides: Mapping[str, Mapping[str, Any]] | None = None,
                 scheme: str = '1', files: Iterable[Path] | None = None,
                 domain_id: int | None = None, ros_args: Iterable[str] = ()):
        files = list(files) if files is not None else config_files(scheme)
        if overrides:
            if tmp_path is None:
                raise ValueError('overrides need tmp_path to write their parameter file into')
            files.append(write_parameter_file(Path(tmp_path) / 'overrides.yaml', overrides))
        args = ['--ros-args', *ros_args]
        for path in files:
            args += ['--params-file', str(path)]
        self.context = Context()
        rclpy.init(args=args, context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.executor = events_executor(self.context)
        self.nodes: list[Node] = []

    def add(self, factory: Callable[..., NodeT], **kwargs) -> NodeT:
        """Build a node with ``factory(context=..., **kwargs)`` and spin it with the others."""
        node = factory(context=self.context, **kwargs)
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def spin_until(self, condition: Callable[[], bool], timeout: float = 10.0,
                   what: str = 'the condition') -> bool:
        """Spin until ``condition()`` is true and return True; AssertionError after ``timeout`` s
        of wall time."""
        deadline = time.monotonic() + timeout
        while not condition():
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                raise AssertionError(f'timed out after {timeout:g} s waiting for {what}')
            self.executor.spin_once(timeout_sec=min(remaining, 0.05))
        return True

    def spin_for(self, seconds: float):
        """Spin for ``seconds`` of wall time."""
        deadline = time.monotonic() + seconds
        while (remaining := deadline - time.monotonic()) > 0.0:
            self.executor.spin_once(timeout_sec=min(remaining, 0.05))

    def call(self, client, request, timeout: float = 30.0):
        """Call a service through ``client`` and return its response."""
        self.spin_until(client.service_is_ready, timeout, f'service {client.srv_name}')
        future = client.call_async(request)
        self.spin_until(future.done, timeout, f'an answer from {client.srv_name}')
        return future.result()

    def close(self):
        self.executor.shutdown()
        for node in self.nodes:
            node.destroy_node()
        self.nodes.clear()
        self.context.try_shutdown()

    def __enter__(self) -> 'Graph':
        return self

    def __exit__(self, *exc):
        self.close()
