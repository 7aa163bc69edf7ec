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
from typing import Any, Callable, Iterable, Sequence, TypeVar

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
from . import intra
from .entry import wait_at_gate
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

# graph_events (the bring-up's report of the processes that exited; codec.encode_graph_events):
# latched, and each message holds every node gone so far, so the newest one is enough.
GRAPH_EVENTS = 'graph_events'
GRAPH_EVENTS_QOS = LATCHED_QOS
GRAPH_EVENTS_POLL = 0.02  # s (wall) between two looks at graph_events on a node's step path


class GraphEvents:
    """``node``'s view of ``graph_events``: ``callback(msg)`` for each message, from a callback
    subscription (an idle node hears it at once) and from :meth:`poll`, which a node whose
    executor may be behind (a queue of step messages before the event) calls on its step path: a
    clock read a step, and a take (a hidden node of its own, never spun) at most every
    ``GRAPH_EVENTS_POLL`` s. Nothing else per step: the topic is published only when a process
    exits."""

    def __init__(self, node: Node, callback: Callable[[Any], None]):
        import time as _time
        from diagnostic_msgs.msg import DiagnosticArray
        self._time = _time.monotonic
        self._callback = callback
        self._type = DiagnosticArray
        node.create_subscription(DiagnosticArray, GRAPH_EVENTS, callback, GRAPH_EVENTS_QOS)
        self._node = Node(f'_{node.get_name()}_graph_events', namespace=node.get_namespace(),
                          context=node.context, use_global_arguments=False, enable_rosout=False,
                          start_parameter_services=False)
        newest = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                            reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._taken = self._node.create_subscription(
            DiagnosticArray, node.resolve_topic_name(GRAPH_EVENTS), lambda _: None, newest)
        self._next = 0.0

    def poll(self) -> None:
        now = self._time()
        if now < self._next:
            return
        self._next = now + GRAPH_EVENTS_POLL
        taken = self._taken.handle.take_message(self._type, False)
        if taken is not None:
            self._callback(taken[0])

    def destroy(self) -> None:
        self._node.destroy_node()


def enable_bus(context) -> 'intra.Bus':
    """Deliver the step topics between the nodes built on ``context`` from now on in the process
    (:mod:`wmr_common.intra`), with the depth of :data:`STEP_QOS`'s history."""
    return intra.enable(context, STEP_QOS.depth)


def step_publisher(node: Node, msg_type, topic: str):
    """``node``'s publisher of step topic ``topic`` (:data:`STEP_QOS`; it publishes CDR bytes):
    DDS, and the nodes of the process too where its context has a bus (:mod:`wmr_common.intra`)."""
    publisher = node.create_publisher(msg_type, topic, STEP_QOS)
    bus = intra.bus_of(node.context)
    return publisher if bus is None else intra.LocalPublisher(bus, publisher)


def step_subscription(node: Node, msg_type, topic: str, callback: Callable[[bytes], Any],
                      name_node: Node | None = None):
    """``node``'s subscription to step topic ``topic`` (CDR bytes to ``callback``): DDS
    (:data:`STEP_QOS`), or the bus where the context has one. ``name_node`` resolves the name
    (default: ``node``)."""
    bus = intra.bus_of(node.context)
    if bus is None:
        return node.create_subscription(msg_type, topic, callback, STEP_QOS, raw=True)
    return bus.subscribe(node, msg_type, (name_node or node).resolve_topic_name(topic), callback)


def publishers_not_heard(subscription) -> int:
    """Publishers of ``subscription``'s topic that it does not hear: on a bus, those outside the
    process (0 for a DDS subscription, which hears every one)."""
    if isinstance(subscription, intra.LocalSubscription):
        return subscription.publishers_outside()
    return 0


def waiting(subscription, lock: bool = True):
    """Every message waiting in the reader of ``subscription`` (one in no executor), oldest first,
    as the (data, info) pairs rclpy takes one at a time; nothing more once its handle has been
    destroyed (at shutdown). ``lock``: each take holds the handle, as rclpy's executor does; the
    recorder's reception thread and the benchmark's floor take without it. The one home of the
    "take every waiting message" loop."""
    handle = subscription.handle
    take, msg_type = handle.take_message, subscription.msg_type
    while True:
        try:
            if lock:
                with handle:
                    result = take(msg_type, True)
            else:
                result = take(msg_type, True)
        except Exception:  # noqa: BLE001 - a destroyed handle has nothing left
            return
        if result is None:
            return
        yield result


def take_waiting(subscription) -> None:
    """Take every message waiting in ``subscription``'s reader, in order, to its callback (one
    not in an executor); the bus delivers as it goes, so there is nothing waiting in its own."""
    if isinstance(subscription, intra.LocalSubscription):
        return
    for data, _ in waiting(subscription):
        subscription.callback(data)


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
    command_line = command_line_of(node)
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


# The parameter files and the names set with -p of each context that run_nodes initialised: by
# node name for a node given arguments of its own (a composed process), None for the context's.
_COMMAND_LINES: 'weakref.WeakKeyDictionary' = weakref.WeakKeyDictionary()


def register_command_line(context, argv: Sequence[str], node_name: str | None = None) -> None:
    """Record the ROS arguments ``argv`` of ``context`` (``node_name`` None) or of the node named
    ``node_name`` in it (its own arguments, ``Node(cli_args=...)``), so that :func:`declare_schema`
    checks the values rcl applied against those parameter files."""
    _COMMAND_LINES.setdefault(context, {})[node_name] = parameter_arguments(argv)


def command_line_of(node: Node):
    """The (parameter files, ``-p`` names) ``node`` was started with, or None if unknown."""
    lines = _COMMAND_LINES.get(node.context)
    if not lines:
        return None
    return lines.get(node.get_name(), lines.get(None))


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
        self._callbacks: list[Callable[[], None]] = []

    def install(self) -> 'StopRequest':
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._on_signal)
        return self

    def on_request(self, callback: Callable[[], None]) -> None:
        """Call ``callback()`` when the stop is requested (in the main thread, from the handler)."""
        self._callbacks.append(callback)

    def _on_signal(self, signum, _frame) -> None:
        self.signal = signum
        for callback in self._callbacks:
            callback()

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
    # A future that completes at the stop request or the context's shutdown: each call dispatches
    # every callback that becomes ready, where spin_once would return to Python after each one
    # (about 5 us of CPU per message fewer; docs/results.md, "Performance"). The EventsExecutor
    # returns at its timeout only when no event is waiting: several nodes of one process that
    # answer each other (the composed loop) always have one, so the future must end the spin.
    done = Future()

    def finish():
        if not done.done():
            done.set_result(True)

    if stop is not None:
        stop.on_request(finish)
    context.on_shutdown(finish)
    while context.ok() and not stop:
        executor.spin_until_future_complete(done, timeout_sec=SPIN_SLICE)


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


NodeT = TypeVar('NodeT', bound=Node)


def run_node(factory: Callable[[], NodeT], args: Sequence[str] | None = None,
             after_spin: Callable[[NodeT], int] | None = None,
             usage: str | Callable[[], str] | None = None, exit_process: bool = True) -> int:
    """Initialise rclpy, build the node with ``factory``, spin it until shutdown, clean up: one
    node of its own process (:func:`run_nodes` with one member)."""
    def setup(_context, members, _stop):
        members.append(Member(factory(), after_spin))
    return run_nodes(setup, args, usage, exit_process)


class Member:
    """A node of a process run by :func:`run_nodes`, and what runs at its stop: ``after_spin(node)``
    with the context still up (its exit status; the recorder closes its bag there)."""

    def __init__(self, node: Node, after_spin: Callable[[Any], int] | None = None):
        self.node, self.after_spin = node, after_spin


def run_nodes(setup: Callable[[Any, list, 'StopRequest'], None], args: Sequence[str] | None = None,
              usage: str | Callable[[], str] | None = None, exit_process: bool = True,
              before_spin: Callable[[list], None] | None = None) -> int:
    """Initialise rclpy, build the process's nodes, spin them on one executor in this thread until
    shutdown, clean up.

    ``setup(context, members, stop)`` builds the nodes in order, appending a :class:`Member` for
    each as soon as it exists (so that a later node's failure still destroys the earlier ones); it
    may wait on the graph before building one (a composed loop starts its supervisor once its
    listeners are there), and then ends its wait when ``stop`` is requested. ``before_spin(members)``
    runs after the last node exists and before the executor does (real-time settings of the loop
    thread). Then one EventsExecutor spins every node.

    With ``-h`` or ``--help`` on the command line, prints ``usage`` (:func:`node_usage`) and returns
    0 without starting anything. A :class:`ConfigError` raised while building is printed as one
    line and gives status 2. SIGINT and SIGTERM end the spin (:class:`StopRequest`); then each
    member's ``after_spin`` runs, in order (the first non-zero status is the process's), and, with
    ``$WMR_REPORT_DIR`` set, each node's :func:`node_report` is written to
    ``$WMR_REPORT_DIR/<node>.json`` (what the bring-up puts in run.json).

    With ``exit_process`` (a node's executable), the process ends as soon as the nodes, the
    executor and the context are shut down: stdout and stderr are flushed and ``os._exit`` skips
    the interpreter's finalisation, which tears down every imported module and took about a second
    of wall time per node on the loaded 2-core machine. Nothing is lost by it: every file a node
    writes (the recorder's bag) is closed in ``after_spin`` or ``destroy_node``, before this point.
    A teardown of the executor, a node or the context (not ``after_spin``) still running
    :data:`SLOW_CLEANUP` s later prints the stack of each thread to stderr (``faulthandler``), so
    that a shutdown that hangs names where.
    """
    if usage is not None and asks_for_help(args if args is None else args[1:]):
        print(usage() if callable(usage) else usage)
        return 0
    wait_at_gate()  # started behind the bring-up's start gate: wait, imported, until it opens
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)  # type: ignore[arg-type]  # read, not changed
    stop = StopRequest().install()
    context = rclpy.get_default_context()
    register_command_line(context, args if args is not None else sys.argv)
    members: list[Member] = []
    status = 0
    executor = None
    try:
        setup(context, members, stop)
        if before_spin is not None:
            before_spin(members)
        executor = events_executor()
        for member in members:
            executor.add_node(member.node)
        intra.attach(context, executor)
        spin(executor, context, stop)
    except ConfigError as exc:
        print(f'[{exc.node or _program()}] error: {exc}', file=sys.stderr)
        status = EXIT_CONFIG
    except ExternalShutdownException:
        pass  # a node shut its context down itself (the monitor's verdict, a failed start-up)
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
        # Nothing spins any more, so shutdown takes the spin lock at once and unregisters every
        # callback the EventsExecutor set on the nodes' entities before destroy_node destroys them
        # (the order rclpy#255/#260 ask for); if it could not, say so.
        if executor is not None and not executor.shutdown(timeout_sec=0.0):
            print(f'[{_program()}] warning: the executor did not stop at once; its callbacks are '
                  'still registered on the entities destroy_node destroys', file=sys.stderr)
        for member in members:
            if member.after_spin is not None and status != EXIT_CONFIG:
                watch(False)  # the node's own work (the recorder closing its bag) may take time
                result = member.after_spin(member.node)
                status = status or result
                watch(True)
        _write_reports(member.node for member in members)
        for member in reversed(members):
            member.node.destroy_node()
        rclpy.try_shutdown()
        context.destroy()
        watch(False)
    if exit_process:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)
    return status


REPORT_DIR = 'WMR_REPORT_DIR'


def fifo_permitted(priority: int) -> bool:
    """Whether a program may run under SCHED_FIFO ``priority`` here (``chrt``)."""
    import subprocess
    try:
        return subprocess.run(['chrt', '-f', str(priority), 'true'],
                              capture_output=True).returncode == 0
    except OSError:
        return False


def node_report(node: Node) -> dict:
    """What a node says of its run at its stop: ``node.report()`` if it has one, else nothing."""
    report = getattr(node, 'report', None)
    return dict(report()) if callable(report) else {}


def _write_reports(nodes: Iterable[Node]) -> None:
    """Each node's :func:`node_report` as ``$WMR_REPORT_DIR/<node>.json`` (if the variable is set:
    the bring-up sets it for every process it starts)."""
    import json
    directory = os.environ.get(REPORT_DIR)
    if not directory:
        return
    for node in nodes:
        try:
            report = node_report(node)
            report['node'] = node.get_fully_qualified_name()
            path = os.path.join(directory, f'{node.get_name()}.json')
            with open(path + '.tmp', 'w', encoding='utf-8') as f:
                json.dump(report, f, indent=1)
            os.replace(path + '.tmp', path)
        except (OSError, TypeError, ValueError) as exc:
            print(f'[{node.get_name()}] could not write its report to {directory}: {exc}',
                  file=sys.stderr)


def _teardown_watch(on: bool) -> None:
    """Arm (``on``) or disarm the dump of every thread's stack that a teardown step of
    :func:`run_node` still running :data:`SLOW_CLEANUP` s later prints to stderr."""
    if on:
        faulthandler.dump_traceback_later(SLOW_CLEANUP, exit=False,
                                          file=sys.__stderr__)  # type: ignore[arg-type]  # a node's process has one
    else:
        faulthandler.cancel_dump_traceback_later()


def _program() -> str:
    return os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else 'node'
