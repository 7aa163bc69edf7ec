"""What every node of the workspace shares: declaring a parameter schema, the QoS profiles of the
interface contract, and a ``main`` that exits cleanly on signals and refuses bad parameters with
one message and a non-zero status.
"""
from __future__ import annotations

import faulthandler
import os
import signal
import sys
import weakref
from typing import Any, Callable, Iterable, Sequence

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from .params import (DOUBLE, DOUBLE_ARRAY, INTEGER, STRING_ARRAY, ConfigError, Param,
                     load_parameter_files, validate)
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

    In a process started through :func:`run_node`, the values rcl delivered are also checked
    against the parameter files of the command line (:func:`_check_files_applied`): rcl silently
    keeps an earlier file's value when a later file gives the same name, in the same section, a
    value of another type (``lockstep_timeout: "fast"`` over ``5.0``), so that bad value would
    otherwise never be seen.

    Raises ConfigError.
    """
    given = given_parameters(node)
    command_line = _COMMAND_LINES.get(node.context)
    if command_line is not None:
        _check_files_applied(schema, given, node.get_name(), node.get_namespace(), *command_line)
    values = validate(schema, given, node.get_name(), allowed_extra)
    for param in schema:
        value = values[param.name]
        if isinstance(value, list) and not value:
            value = _EMPTY_ARRAY_TYPE[param.type]  # an empty list has no type of its own
        node.declare_parameter(param.name, value, _descriptor(param), ignore_override=True)
    return values


def given_parameters(node: Node) -> dict[str, Any]:
    """The parameter values ``node`` was given (parameter files, ``-p``, ``parameter_overrides``),
    by dotted name, before any is declared: what a node reads to choose its schema (a controller's
    ``kind``, the supervisor's modes and edges)."""
    # rclpy keeps the overrides in Node._parameter_overrides and offers no getter for them; the
    # public alternative (automatically_declare_parameters_from_overrides) would declare every
    # value without its descriptor and without the schema's check. This is the one place that
    # reads them.
    return {name: parameter.value for name, parameter in node._parameter_overrides.items()}


# The parameter files and the names set with -p of each context that run_node initialised.
_COMMAND_LINES: 'weakref.WeakKeyDictionary' = weakref.WeakKeyDictionary()


def parameter_arguments(argv: Sequence[str]) -> tuple[list[str], set[str]]:
    """The ``--params-file`` paths (in order) and the parameter names set with ``-p``/``--param``
    in the ROS arguments of ``argv``."""
    files, names = [], set()
    in_ros = False
    items = iter(argv)
    for arg in items:
        if arg == '--ros-args':
            in_ros = True
        elif arg == '--':
            in_ros = False
        elif in_ros and arg == '--params-file':
            files.append(next(items, ''))
        elif in_ros and arg in ('-p', '--param'):
            names.add(next(items, '').split(':=', 1)[0].rsplit(':', 1)[-1])
    return files, names


def _canonical(value: Any):
    """A value as rcl and PyYAML would both type it: numbers as floats (also a string PyYAML
    leaves unparsed, such as ``1e-3``), booleans, strings, lists of those."""
    if isinstance(value, bool):
        return ('bool', value)
    if isinstance(value, (int, float)):
        return ('number', float(value))
    if isinstance(value, str):
        try:
            return ('number', float(value))
        except ValueError:
            return ('string', value)
    if isinstance(value, (list, tuple)):
        return ('list', tuple(_canonical(v) for v in value))
    return ('other', value)


def _check_files_applied(schema: Sequence[Param], given: dict, node_name: str, namespace: str,
                         files: list[str], cli_names: set[str]) -> None:
    """Refuse a value of the parameter files that rcl did not apply.

    rcl keeps the first type a name was given in a section: a later file's value of another type
    for the same name is dropped without a word. The files are read again as rcl documents it
    (:func:`~wmr_common.params.load_parameter_files`, the later file wins) and compared with what
    the node received; a value that differs is checked against the schema (which names the
    parameter and the type it must have). Names set with ``-p`` are not compared.
    """
    try:
        from_files = load_parameter_files(files, node_name, namespace)
    except ConfigError:
        return  # unreadable files: rcl has refused them already
    params = {p.name: p for p in schema}
    for name, value in from_files.items():
        if name in cli_names or name not in given or value is None:
            continue
        if _canonical(value) == _canonical(given[name]):
            continue
        if name in params:
            params[name].check(value, node_name)  # raises with the expected type
        raise ConfigError(name, f'{value!r} from the parameter files was not applied (rcl kept '
                          f'{given[name]!r}: an earlier file gives this name a value of another '
                          'type)', node_name)


SLOW_CLEANUP = 2.0    # s (wall) a teardown step of run_node may take before it prints where each
                      # thread is (run_scenario.sh kills a node at 5 s, the recorder at 10 s)
SPIN_SLICE = 0.1      # s (wall): longest wait of one spin_once in spin(), so at most this late a
                      # stop request is seen


class StopRequest:
    """SIGINT and SIGTERM as a request to stop, set by Python signal handlers in the main thread and
    read by :func:`spin` between two ``spin_once`` calls.

    rclpy's own handlers shut the context down from a thread of their own, under a callback that may
    be running, which with the EventsExecutor of the pinned rclpy now and then left a process hung
    at SIGINT; here the spin loop ends first and the context is shut down after it, in the main
    thread, so a signal never lands in the middle of a step.
    """

    def __init__(self):
        self.signal: int | None = None

    def install(self) -> 'StopRequest':
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._on_signal)
        return self

    def _on_signal(self, signum, _frame) -> None:
        self.signal = signum

    def __bool__(self) -> bool:
        return self.signal is not None


def events_executor(context=None):
    """rclpy's EventsExecutor on ``context`` (default: the default context). Its constructor
    enables faulthandler on ``sys.stderr``, which fails where that is not a file (pytest's output
    capture): there it gets the process's own stderr."""
    saved = sys.stderr
    try:
        try:
            saved.fileno()
        except (AttributeError, OSError, ValueError):
            sys.stderr = sys.__stderr__
        return EventsExecutor(context=context)
    finally:
        sys.stderr = saved


def spin(executor, context, stop: StopRequest | None = None) -> None:
    """Spin ``executor`` until ``context`` is shut down or ``stop`` is requested.

    The executor is rclpy's EventsExecutor: it dispatches each ready entity from the middleware's
    events, at a cost per callback that does not grow with the number of entities, where the
    SingleThreadedExecutor rebuilds its wait set in Python before every callback (docs/results.md,
    "Performance"). A stop request is seen within :data:`SPIN_SLICE`.
    """
    # A future that never completes: each call dispatches every callback that becomes ready within
    # the slice, where spin_once would return to Python after each one (about 5 us of CPU per
    # message fewer; docs/results.md, "Performance").
    idle = Future()
    while context.ok() and not stop:
        executor.spin_until_future_complete(idle, timeout_sec=SPIN_SLICE)


def resolve_topic_names(node: Node, names: Sequence[str], parameter: str) -> frozenset[str] | None:
    """The fully qualified names of the topics ``names`` of parameter ``parameter`` (relative ones in
    ``node``'s namespace), or None for an empty list (every topic); a name that is not a valid
    topic name is refused (ConfigError naming the parameter)."""
    from rclpy.expand_topic_name import expand_topic_name
    from rclpy.validate_full_topic_name import validate_full_topic_name
    if not names:
        return None
    full = set()
    for name in names:
        try:
            expanded = expand_topic_name(name, node.get_name(), node.get_namespace())
            validate_full_topic_name(expanded)
        except Exception as exc:  # noqa: BLE001 - rclpy raises several kinds
            raise ConfigError(parameter, f'{name!r} is not a valid topic name ({exc})',
                              node.get_name()) from None
        full.add(expanded)
    return frozenset(full)


HELP_FLAGS = ('-h', '--help')


def node_usage(package: str, executable: str, doc: str | None, schema: Sequence[Param] = (),
               notes: str = '') -> str:
    """The ``--help`` text of a node's executable: the ``ros2 run`` line, the first paragraph of
    the node module's docstring, ``notes``, and the node's own parameters with their defaults (the
    shared robot, limits, timing and scenario parameters of config/robot.yaml and scenario.yaml are
    accepted too)."""
    lines = [f'usage: ros2 run {package} {executable} [--ros-args [--params-file FILE] '
             '[-p NAME:=VALUE] [-r __node:=NAME] [-r __ns:=/NS] ...]', '']
    summary = (doc or '').strip().split('\n\n')[0]
    lines += [' '.join(summary.split()), '']
    if notes:
        lines += [notes, '']
    if schema:
        lines.append('parameters (the node\'s own; config/ holds their values):')
        width = max(len(p.name) for p in schema)
        for p in schema:
            default = '(required)' if p.default is None else repr(p.default)
            lines.append(f'  {p.name:<{width}}  {p.type:<12} {default:<14} {p.describe()}')
        lines.append('')
    lines.append('The workspace\'s scripts/run_<node>.sh start it with its parameter files '
                 '(README.md, "Running the nodes"). Exit status 2: a parameter refused (one line '
                 'naming it).')
    return '\n'.join(lines)


def asks_for_help(args: Sequence[str] | None) -> bool:
    """Whether the command line (``args``, default ``sys.argv[1:]``) holds ``-h`` or ``--help``
    anywhere, before or after ``--ros-args``."""
    args = list(sys.argv[1:] if args is None else args)
    return any(a in HELP_FLAGS for a in args)


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None,
             after_spin: Callable[[Node], int] | None = None,
             usage: str | Callable[[], str] | None = None, exit_process: bool = True) -> int:
    """Initialise rclpy, build the node with ``factory``, spin it until shutdown, clean up.

    With ``-h`` or ``--help`` on the command line, prints ``usage`` (:func:`node_usage`) and returns
    0 without starting anything. A :class:`ConfigError` raised by ``factory`` is printed as one line
    and gives status 2. SIGINT and SIGTERM end the spin (:class:`StopRequest`) and give status 0 (or
    what ``after_spin`` returns); ``after_spin`` runs with the context still up.

    With ``exit_process`` (a node's executable), the process ends as soon as the node, its executor
    and the context are shut down: stdout and stderr are flushed and ``os._exit`` skips the
    interpreter's finalisation, which tears down every imported module and took about a second of
    wall time per node on the loaded 2-core machine (so that a graph's nodes did not stop within
    their stop timeout). Nothing is lost by it: every file a node writes (the recorder's bag) is
    closed in ``after_spin`` or ``destroy_node``, before this point. A teardown of the executor,
    the node or the context (not ``after_spin``) still running :data:`SLOW_CLEANUP` s later prints
    the stack of each thread to stderr (``faulthandler``), so that a shutdown that hangs names
    where.
    """
    if usage is not None and asks_for_help(args if args is None else args[1:]):
        print(usage() if callable(usage) else usage)
        return 0
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = StopRequest().install()
    context = rclpy.get_default_context()
    _COMMAND_LINES[context] = parameter_arguments(args if args is not None else sys.argv)
    node = None
    status = 0
    executor = events_executor()
    try:
        node = factory()
        executor.add_node(node)
        spin(executor, context, stop)
    except ConfigError as exc:
        print(f'[{exc.node or _program()}] error: {exc}', file=sys.stderr)
        status = EXIT_CONFIG
    except ExternalShutdownException:
        pass  # the node shut its context down itself (the monitor's verdict, a failed start-up)
    except (RCLError, RuntimeError):
        # rclpy fails a take or a wait on a context that is being shut down: once a stop was
        # requested or the context is down, that is the end, not a failure.
        if not (stop or not context.ok()):
            raise
    finally:
        watch = _teardown_watch if exit_process else (lambda on: None)
        watch(True)
        # The executor's guard conditions go before the context does (left to the garbage
        # collector, their destruction can fail after the shutdown and print a traceback).
        executor.shutdown(timeout_sec=0.0)
        if node is not None:
            if after_spin is not None and status == 0:
                watch(False)  # the node's own work (the recorder closing its bag) may take time
                status = after_spin(node)
                watch(True)
            node.destroy_node()
        rclpy.try_shutdown()
        context.destroy()
        watch(False)
    if exit_process:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)
    return status


def _teardown_watch(on: bool) -> None:
    """Arm (``on``) or disarm the dump of every thread's stack that a teardown step of
    :func:`run_node` still running :data:`SLOW_CLEANUP` s later prints to stderr."""
    if on:
        faulthandler.dump_traceback_later(SLOW_CLEANUP, exit=False, file=sys.__stderr__)
    else:
        faulthandler.cancel_dump_traceback_later()


def _program() -> str:
    return os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else 'node'
