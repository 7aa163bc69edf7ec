"""What every node of the workspace shares: declaring a parameter schema, the QoS profiles of the
interface contract, and a ``main`` that exits cleanly on signals and refuses bad parameters with
one message and a non-zero status.
"""
from __future__ import annotations

import sys
from typing import Callable, Iterable, Sequence

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .params import DOUBLE, DOUBLE_ARRAY, INTEGER, STRING_ARRAY, ConfigError, Param, validate
from .shared import SHARED_NAMES

# Exit status of a node that refused its configuration.
EXIT_CONFIG = 2

# Per-step topics (/clock, /odom, /wheel_states, /reference, /wheel_torque_cmd,
# /supervisor/state): reliable, and transient local so that a node that joins late (at start-up)
# still receives the current step. The deep history lets a slower subscriber (the recorder) fall
# behind by up to that many messages without losing one.
STEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
# Topics published once or rarely and needed by late joiners (/reference_path, /reference_events).
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


_EMPTY_ARRAY_TYPE = {DOUBLE_ARRAY: Parameter.Type.DOUBLE_ARRAY, STRING_ARRAY: Parameter.Type.STRING_ARRAY}


def _descriptor(param: Param) -> ParameterDescriptor:
    descriptor = ParameterDescriptor(name=param.name, description=param.describe(),
                                     read_only=param.read_only)
    if param.type in (DOUBLE, DOUBLE_ARRAY) and param.low is not None and param.high is not None:
        descriptor.floating_point_range = [FloatingPointRange(from_value=float(param.low),
                                                              to_value=float(param.high))]
    if param.type == INTEGER and param.low is not None and param.high is not None:
        descriptor.integer_range = [IntegerRange(from_value=int(param.low), to_value=int(param.high))]
    return descriptor


def declare_schema(node: Node, schema: Sequence[Param], allowed_extra: Iterable[str] = SHARED_NAMES):
    """Declare ``schema`` on ``node`` with descriptors and return the validated values.

    Values given for names outside the schema are refused (a misspelt parameter must not be
    silently ignored), except ``allowed_extra`` -- by default the shared ``/**`` names, which
    every node receives whether or not it reads them.

    Raises ConfigError.
    """
    given = {}
    overrides = node._parameter_overrides  # name -> Parameter, from --params-file and -p
    for name, parameter in overrides.items():
        given[name] = parameter.value
    values = validate(schema, given, node.get_name(), allowed_extra)
    for param in schema:
        value = values[param.name]
        if isinstance(value, list) and not value:
            value = _EMPTY_ARRAY_TYPE[param.type]  # an empty list has no type of its own
        node.declare_parameter(param.name, value, _descriptor(param), ignore_override=True)
    return values


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None,
             after_spin: Callable[[Node], int] | None = None) -> int:
    """Initialise rclpy, build the node with ``factory``, spin it until shutdown, clean up.

    A :class:`ConfigError` raised by ``factory`` is printed as one line and gives status 2. SIGINT
    and SIGTERM end the spin and give status 0 (or what ``after_spin`` returns).
    """
    rclpy.init(args=args)
    node = None
    status = 0
    try:
        node = factory()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except ConfigError as exc:
        print(f'[{_program()}] error: {exc}', file=sys.stderr)
        status = EXIT_CONFIG
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        # a signal that lands while the executor is between two waits invalidates the context
        # under it; that is the same shutdown, not a failure
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            if after_spin is not None and status == 0:
                status = after_spin(node)
            node.destroy_node()
        rclpy.try_shutdown()
    return status


def _program() -> str:
    import os
    return os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else 'node'
