"""The hybrid automaton of the supervisor as data, its guards, and the multiple-Lyapunov-function
(MLF) switching condition (no rclpy).

The automaton is the paper's H = (Q, X, f, Init, D, E, G, R) (section 3.1), read from the
supervisor's parameters (``config/supervisor_*.yaml``)::

    automaton.initial_mode        string        Init: the mode at the first step
    automaton.modes               string_array  Q: the mode names
    automaton.mode.<m>.controller string        f: the controller whose closed loop drives mode m
    automaton.edges               string_array  E: the edge names, in declaration order
    automaton.edge.<e>.from       string        source mode of e
    automaton.edge.<e>.to         string        target mode of e
    automaton.edge.<e>.priority   integer       lower number = evaluated first (default 0)
    automaton.edge.<e>.guard      string_array  G(e): a conjunction of predicates over signals
    automaton.edge.<e>.reset      string_array  R(e): named reset actions (default [])
    mlf.abs_tolerance, mlf.rel_tolerance        tolerance of the MLF comparison
    service_timeout                             s (wall) the node waits for each service call

A guard predicate is a bare signal name (``mlf``: holds when the value is non-zero) or
``<signal> <op> <number>`` with ``op`` one of ``< <= > >= == !=``. Signals are the numbers the
caller computes each step (heading error, V of each mode, ...; see ``wmr_supervisor.signals``)
plus three computed here: ``V`` (the active mode's V), ``time_in_mode`` and ``mlf``.

Loading: ``values = validate(supervisor_schema(raw), raw)``, then
``load_automaton(values, signals, resets)``; every configuration error is a
:class:`~wmr_common.params.ConfigError` naming the parameter. Running: :class:`Supervisor` takes one
:meth:`Supervisor.step` per control period and returns a :class:`Decision`.

A node that declares the schema with ``wmr_common.node_support.declare_schema`` cannot declare a
required parameter that has no value (its default is None); :func:`supervisor_schema` therefore
refuses missing required values itself, before anything is declared.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any, Collection, Mapping

from wmr_common.params import INTEGER, STRING, STRING_ARRAY, ConfigError, Param

from . import guards
from .schema import SUPERVISOR_STATIC_SCHEMA

__all__ = [
    'SUPERVISOR_STATIC_SCHEMA', 'CORE_SIGNALS', 'supervisor_schema', 'load_automaton',
    'parse_predicate', 'Predicate', 'Mode', 'Edge', 'Automaton', 'TransitionRecord', 'Decision',
    'Supervisor', 'SignalError',
]

# Signals the Supervisor computes itself; the caller must not pass them to step().
CORE_SIGNALS = ('V', 'time_in_mode', 'mlf')

# A mode or edge name is one token of a dotted parameter name (automaton.mode.<name>.controller).
_NAME = re.compile(r'[A-Za-z][A-Za-z0-9_]*\Z')
_SIGNAL = r'[A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)*'
_NUMBER = r'[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?'
_OP = r'<=|>=|==|!=|<|>'
_BARE = re.compile(rf'\s*({_SIGNAL})\s*\Z')
_COMPARISON = re.compile(rf'\s*({_SIGNAL})\s*({_OP})\s*({_NUMBER})\s*\Z')


def _mode_key(mode: str) -> str:
    return f'automaton.mode.{mode}.controller'


def _edge_key(edge: str, part: str) -> str:
    return f'automaton.edge.{edge}.{part}'


def _names(values: Mapping[str, Any], key: str, node: str) -> list[str]:
    """The names ``values[key]`` (None or absent read as []): valid tokens, no duplicates."""
    param = next(p for p in SUPERVISOR_STATIC_SCHEMA if p.name == key)
    names = param.check(values.get(key), node)
    seen = set()
    for name in names:
        if not _NAME.match(name):
            raise ConfigError(key, f'{name!r} is not a valid name (a letter, then letters, digits '
                              'or _)', node)
        if name in seen:
            raise ConfigError(key, f'{name!r} is listed twice', node)
        seen.add(name)
    return names


def supervisor_schema(values: Mapping[str, Any], node: str = 'supervisor') -> tuple[Param, ...]:
    """The supervisor's full parameter schema for the raw parameter ``values`` it was given.

    It is :data:`SUPERVISOR_STATIC_SCHEMA` plus, for each name m of ``values['automaton.modes']``,
    ``automaton.mode.<m>.controller`` (string, required), and for each name e of
    ``values['automaton.edges']``: ``automaton.edge.<e>.from`` and ``.to`` (string, required),
    ``.priority`` (integer, default 0), ``.guard`` (string_array, required) and ``.reset``
    (string_array, default []). An absent or None list is read as []. A parameter outside this
    schema is then refused as unknown by :func:`wmr_common.params.validate`.

    Parameters
    ----------
    values : the raw values by dotted name (a node's overrides or ``load_parameter_files``).
    node : the node name, for error messages.

    Raises
    ------
    ConfigError when ``automaton.modes`` or ``automaton.edges`` is not a list of distinct valid
    names, or a required parameter (initial mode, controller, from, to, guard) is missing --
    required parameters have no default, so they are refused here, before a node declares them.
    """
    modes = _names(values, 'automaton.modes', node)
    edges = _names(values, 'automaton.edges', node)
    schema = list(SUPERVISOR_STATIC_SCHEMA)
    for mode in modes:
        schema.append(Param(_mode_key(mode), STRING, None,
                            f'f: the controller whose closed loop drives mode {mode} (required)'))
    for edge in edges:
        schema += [
            Param(_edge_key(edge, 'from'), STRING, None, f'source mode of edge {edge} (required)'),
            Param(_edge_key(edge, 'to'), STRING, None, f'target mode of edge {edge} (required)'),
            Param(_edge_key(edge, 'priority'), INTEGER, 0,
                  f'priority of edge {edge} among the edges leaving its source: the lower number '
                  'is evaluated first; equal numbers in declaration order'),
            Param(_edge_key(edge, 'guard'), STRING_ARRAY, None,
                  f'guard of edge {edge}: predicates "<signal> <op> <number>" or "<signal>", all '
                  'of which must hold (required)'),
            Param(_edge_key(edge, 'reset'), STRING_ARRAY, [],
                  f'reset actions carried out when edge {edge} is taken'),
        ]
    if values.get('automaton.initial_mode') is None:
        raise ConfigError('automaton.initial_mode', 'no initial mode given', node)
    for param in schema:
        if param.default is None and param.name not in values:
            raise ConfigError(param.name, 'required parameter is missing', node)
    return tuple(schema)


@dataclass(frozen=True)
class Predicate:
    """One conjunct of a guard: ``signal`` alone, or ``signal op value``.

    A bare predicate holds when the signal's value is non-zero (booleans are 0.0 / 1.0, like
    ``mlf``); a comparison holds when ``signal op value`` is true. Any predicate on a NaN value is
    false (``!=`` included), so an undefined signal never lets an edge fire.
    """

    text: str
    signal: str
    op: str | None = None
    value: float | None = None
    code: int = field(init=False, repr=False, compare=False)  # guards.OP_CODES[op]

    def __post_init__(self):
        object.__setattr__(self, 'code', guards.OP_CODES[self.op])

    def holds(self, signals: Mapping[str, float]) -> bool:
        """Whether the predicate holds for ``signals`` (which must contain :attr:`signal`): the
        compiled rule :func:`guards.predicate`."""
        return guards.predicate(self.code, float(signals[self.signal]),
                                0.0 if self.value is None else self.value)

    def __str__(self) -> str:
        return self.text


def parse_predicate(text: str) -> Predicate:
    """Parse one predicate string (see :class:`Predicate`); raise ValueError with the reason.

    Whitespace around the name, operator and number is ignored. Numbers are decimal with an
    optional sign, fraction and exponent (``0.5``, ``-2``, ``1e-3``); ``nan`` and ``inf`` are not
    numbers here.
    """
    if not isinstance(text, str):
        raise ValueError(f'a predicate must be a string (got {text!r})')
    match = _COMPARISON.match(text)
    if match:
        return Predicate(text.strip(), match.group(1), match.group(2), float(match.group(3)))
    match = _BARE.match(text)
    if match:
        return Predicate(text.strip(), match.group(1))
    raise ValueError(f'malformed predicate {text!r}: expected "<signal>" or '
                     '"<signal> <op> <number>" with op one of < <= > >= == !=')


@dataclass(frozen=True)
class Mode:
    """A discrete mode q in Q, driven by ``controller``.

    f(q, x), the continuous dynamics of the mode, is the vector field of the WMR in closed loop
    with that controller; the plant and controller cores realize it, the automaton names it.
    """

    name: str
    controller: str


@dataclass(frozen=True)
class Edge:
    """An edge e = (source, target) in E with its guard G(e) and reset R(e).

    ``guard`` is a conjunction: the edge may fire at a step when every predicate holds. ``reset``
    names actions that the caller carries out when the edge fires (the robot's own state is
    continuous across a switch; the resets act on what the caller owns, such as holding the
    reference). Among the edges leaving one mode the lowest ``priority`` is evaluated first,
    equal priorities in declaration order.
    """

    name: str
    source: str
    target: str
    priority: int
    guard: tuple[Predicate, ...]
    reset: tuple[str, ...] = ()

    @property
    def guard_text(self) -> tuple[str, ...]:
        """The guard's predicate strings as configured."""
        return tuple(p.text for p in self.guard)

    @property
    def signals(self) -> frozenset[str]:
        """The signal names the guard reads."""
        return frozenset(p.signal for p in self.guard)

    def holds(self, signals: Mapping[str, float]) -> bool:
        """Whether every predicate of the guard holds for ``signals``."""
        return all(p.holds(signals) for p in self.guard)


@dataclass(frozen=True)
class Automaton:
    """The hybrid automaton H = (Q, X, f, Init, D, E, G, R) of the paper (section 3.1) as data.

    * Q -- the keys of ``modes``, in declaration order.
    * X -- the continuous state (robot and reference); it is not held here. The automaton sees it
      only through the named ``signals`` (functions of X) that the caller supplies each step.
    * f -- ``modes[q].controller``: f(q, .) is the vector field of the robot in closed loop with
      that controller.
    * Init -- {``initial_mode``} x X: the run starts in ``initial_mode`` from any continuous state.
    * D -- D(q) is the complement in X of the union of the guards of the edges leaving q: the
      automaton leaves q at the first step at which one of those guards holds (the supervisor
      samples once per control period).
    * E -- ``edges``, in declaration order; several edges may join the same pair of modes.
    * G -- ``Edge.guard``, a conjunction of predicates over the signals, the MLF condition
      (``mlf``) among them.
    * R -- ``Edge.reset``: the identity on the robot's state, which cannot jump, together with the
      named actions the caller carries out (e.g. ``hold_reference``).

    ``signals`` and ``resets`` are the names the automaton was checked against at load time.
    """

    modes: dict[str, Mode]
    initial_mode: str
    edges: tuple[Edge, ...]
    signals: frozenset[str] = frozenset()
    resets: frozenset[str] = frozenset()

    @property
    def controllers(self) -> tuple[str, ...]:
        """The distinct controller names, in the order of the modes that first use them."""
        return tuple(dict.fromkeys(mode.controller for mode in self.modes.values()))

    def edges_from(self, mode: str) -> tuple[Edge, ...]:
        """The edges leaving ``mode`` in evaluation order: by (priority, declaration order)."""
        if mode not in self.modes:
            raise KeyError(f'unknown mode {mode!r}')
        leaving = [(edge.priority, index, edge) for index, edge in enumerate(self.edges)
                   if edge.source == mode]
        return tuple(edge for _, _, edge in sorted(leaving, key=lambda item: item[:2]))


def load_automaton(values: Mapping[str, Any], signals: Collection[str], resets: Collection[str],
                   node: str = 'supervisor') -> Automaton:
    """Build the :class:`Automaton` from validated supervisor parameters.

    Parameters
    ----------
    values : ``validate(supervisor_schema(raw), raw)``.
    signals : the signal names the caller computes each step. ``V``, ``time_in_mode``, ``mlf`` and
        ``V.<mode>`` for every mode are always known.
    resets : the reset action names the caller can carry out (any collection: membership is
        what is checked, so ``wmr_common.protocol.KNOWN_RESETS`` admits ``corner_rate <r>``).
    node : the node name, for error messages.

    Raises
    ------
    ConfigError naming the parameter when: there is no mode; ``automaton.initial_mode`` is not
    given or not a mode; a mode or edge name is invalid or listed twice; a mode has no controller;
    an edge's ``from``/``to`` is missing or not a mode; a guard is empty, has a malformed predicate
    or reads an unknown signal; a reset is unknown.
    """
    mode_names = _names(values, 'automaton.modes', node)
    edge_names = _names(values, 'automaton.edges', node)
    if not mode_names:
        raise ConfigError('automaton.modes', 'no mode: the automaton needs at least one', node)
    modes = {}
    for name in mode_names:
        controller = values.get(_mode_key(name))
        if not controller:
            raise ConfigError(_mode_key(name), f'mode {name!r} has no controller', node)
        modes[name] = Mode(name, controller)
    initial = values.get('automaton.initial_mode')
    if not initial:
        raise ConfigError('automaton.initial_mode', 'no initial mode given', node)
    if initial not in modes:
        raise ConfigError('automaton.initial_mode', f'{initial!r} is not one of the modes '
                          f"({', '.join(mode_names)})", node)
    known_signals = frozenset(signals) | set(CORE_SIGNALS) | {f'V.{m}' for m in mode_names}
    known_resets = resets if hasattr(resets, '__contains__') else frozenset(resets)
    edges = []
    for name in edge_names:
        ends = []
        for part in ('from', 'to'):
            key = _edge_key(name, part)
            mode = values.get(key)
            if not mode:
                raise ConfigError(key, f'edge {name!r} has no {part!r} mode', node)
            if mode not in modes:
                raise ConfigError(key, f'{mode!r} is not one of the modes '
                                  f"({', '.join(mode_names)})", node)
            ends.append(mode)
        key = _edge_key(name, 'guard')
        texts = values.get(key) or []
        if not texts:
            raise ConfigError(key, 'the guard is empty: give at least one predicate', node)
        guard = []
        for text in texts:
            try:
                predicate = parse_predicate(text)
            except ValueError as exc:
                raise ConfigError(key, str(exc), node) from None
            if predicate.signal not in known_signals:
                raise ConfigError(key, f'unknown signal {predicate.signal!r} in {text!r} (known: '
                                  f"{', '.join(sorted(known_signals))})", node)
            guard.append(predicate)
        key = _edge_key(name, 'reset')
        reset = tuple(values.get(key) or ())
        for action in reset:
            if action not in known_resets:
                if hasattr(known_resets, 'refusal'):
                    raise ConfigError(key, known_resets.refusal(action), node)
                raise ConfigError(key, f'unknown reset {action!r} (known: '
                                  f"{', '.join(sorted(known_resets)) or 'none'})", node)
        priority = values.get(_edge_key(name, 'priority'), 0)
        edges.append(Edge(name, ends[0], ends[1], int(priority), tuple(guard), reset))
    return Automaton(modes, initial, tuple(edges), known_signals,
                     frozenset(r for edge in edges for r in edge.reset) | frozenset(resets))


@dataclass(frozen=True)
class TransitionRecord:
    """One transition taken: at step ``stamp`` (s) edge ``edge`` fired from ``source`` to
    ``target`` because its ``guard`` (predicate strings) held.

    ``v_end`` is the source mode's V at that step (the end of this activation), ``v_prev_end`` its
    V at the end of its previous activation (None on the first), and ``mlf_held`` whether
    ``v_end <= v_prev_end + abs_tolerance + rel_tolerance * |v_prev_end|`` (True on a first
    activation). The new mode is active from the next step, stamp + period.
    """

    stamp: float
    source: str
    target: str
    edge: str
    guard: tuple[str, ...]
    v_end: float
    v_prev_end: float | None
    mlf_held: bool

    def as_dict(self) -> dict[str, Any]:
        """The record as JSON-ready plain types."""
        return {'stamp': self.stamp, 'source': self.source, 'target': self.target,
                'edge': self.edge, 'guard': list(self.guard), 'v_end': self.v_end,
                'v_prev_end': self.v_prev_end, 'mlf_held': self.mlf_held}


@dataclass(frozen=True)
class Decision:
    """The outcome of one :meth:`Supervisor.step`.

    ``mode`` produced this step's command; ``next_mode`` produces the next step's (equal to
    ``mode`` unless ``transition`` is set). ``resets`` are the fired edge's reset actions for the
    caller to carry out (empty without a transition). ``signals`` are all values of the step: the
    caller's plus ``V``, ``time_in_mode`` and ``mlf`` (0.0 or 1.0).
    """

    stamp: float
    mode: str
    next_mode: str
    transition: TransitionRecord | None
    resets: tuple[str, ...]
    signals: dict[str, float] = field(default_factory=dict)


class SignalError(ValueError):
    """A step's input is unusable: a missing or non-numeric signal, or a stamp out of order."""


class Supervisor:
    """Runs an :class:`Automaton` one sampled step at a time, with the MLF switching condition.

    The MLF condition of mode q at a step: with V_end = V.q now and V_prev the V.q recorded when q
    was last left, ``mlf`` holds when there is no V_prev (q's first activation) or
    V_end <= V_prev + abs_tolerance + rel_tolerance * |V_prev| (false when either is NaN). The
    value recorded when q is left is V.q at the step at which the transition is taken, whatever
    the edge's guard. An edge whose guard contains ``mlf`` therefore waits, re-evaluated each
    step, until V.q has come back down.

    Parameters
    ----------
    automaton : the loaded automaton.
    abs_tolerance, rel_tolerance : the MLF tolerance (>= 0).
    period : the control period T (s, > 0): a transition decided at stamp t takes effect at the
        step of stamp t + T, which is the new mode's entry stamp.
    """

    def __init__(self, automaton: Automaton, abs_tolerance: float, rel_tolerance: float,
                 period: float):
        for name, value in (('abs_tolerance', abs_tolerance), ('rel_tolerance', rel_tolerance)):
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'{name} must be finite and >= 0 (got {value!r})')
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError(f'period must be finite and > 0 (got {period!r})')
        self._automaton = automaton
        self._abs_tolerance = float(abs_tolerance)
        self._rel_tolerance = float(rel_tolerance)
        self._period = float(period)
        self._mode = automaton.initial_mode
        self._entry_stamp: float | None = None
        self._last_stamp: float | None = None
        self._end_values: dict[str, float] = {}
        self._history: list[TransitionRecord] = []
        self._fault_reason: str | None = None

    @property
    def automaton(self) -> Automaton:
        return self._automaton

    @property
    def mode(self) -> str:
        """The active mode: the one whose controller produces the next step's command."""
        return self._mode

    @property
    def history(self) -> list[TransitionRecord]:
        """Every transition taken so far, oldest first (a copy)."""
        return list(self._history)

    @property
    def end_values(self) -> dict[str, float]:
        """Per mode left at least once: its V at the end of its last activation (a copy)."""
        return dict(self._end_values)

    @property
    def faulted(self) -> bool:
        return self._fault_reason is not None

    @property
    def fault_reason(self) -> str | None:
        return self._fault_reason

    def fault(self, reason: str) -> None:
        """Enter the terminal fault state: the mode stays, no edge fires again. A second call keeps
        the first reason."""
        if self._fault_reason is None:
            self._fault_reason = str(reason) or 'fault'

    def mlf_holds(self, mode: str, v_end: float) -> bool:
        """The MLF condition for leaving ``mode`` with its V now equal to ``v_end``."""
        previous = self._end_values.get(mode)
        return guards.mlf_holds(previous is not None, float(v_end),
                                0.0 if previous is None else previous, self._abs_tolerance,
                                self._rel_tolerance)

    def step(self, stamp: float, signals: Mapping[str, float]) -> Decision:
        """Evaluate step k at time ``stamp`` (s) with this step's ``signals``.

        ``signals`` must hold ``V.<mode>`` of the active mode and every signal read by the guards
        leaving it, and must not hold ``V``, ``time_in_mode`` or ``mlf``, which are computed here:
        ``V`` = ``V.<mode>``, ``time_in_mode`` = stamp - entry stamp of the mode (the first stamp
        for the initial mode), ``mlf`` as described in the class. The edges leaving the mode are
        evaluated in priority order and the first whose guard holds fires; afterwards :attr:`mode`
        is its target, entered at stamp + period. In the fault state no edge fires.

        Raises
        ------
        SignalError if ``stamp`` is not finite or not later than the previous step's, or a signal
        is missing, computed here, or not a number.
        """
        stamp = float(stamp)
        if not math.isfinite(stamp):
            raise SignalError(f'stamp must be finite (got {stamp!r})')
        if self._last_stamp is not None and not stamp > self._last_stamp:
            raise SignalError(f'stamp {stamp!r} is not later than the previous step '
                              f'({self._last_stamp!r})')
        mode = self._mode
        edges = self._automaton.edges_from(mode)
        values = self._signal_values(mode, edges, signals)
        if self._entry_stamp is None:
            self._entry_stamp = stamp
        self._last_stamp = stamp
        v_end = values[f'V.{mode}']
        mlf = self.mlf_holds(mode, v_end)
        values['V'] = v_end
        values['time_in_mode'] = stamp - self._entry_stamp
        values['mlf'] = 1.0 if mlf else 0.0
        fired = None if self.faulted else next((e for e in edges if e.holds(values)), None)
        if fired is None:
            return Decision(stamp, mode, mode, None, (), values)
        record = TransitionRecord(stamp, mode, fired.target, fired.name, fired.guard_text, v_end,
                                  self._end_values.get(mode), mlf)
        self._end_values[mode] = v_end
        self._history.append(record)
        self._mode = fired.target
        self._entry_stamp = stamp + self._period
        return Decision(stamp, mode, fired.target, record, fired.reset, values)

    def _signal_values(self, mode: str, edges: tuple[Edge, ...],
                       signals: Mapping[str, float]) -> dict[str, float]:
        computed = [name for name in CORE_SIGNALS if name in signals]
        if computed:
            raise SignalError(f"signals {', '.join(computed)} are computed by the supervisor core; "
                              'do not pass them')
        needed = {f'V.{mode}'}.union(*(edge.signals for edge in edges)) - set(CORE_SIGNALS)
        missing = sorted(needed - set(signals))
        if missing:
            raise SignalError(f"missing signal(s) {', '.join(missing)} in mode {mode!r}")
        values = {}
        for name, value in signals.items():
            try:
                values[name] = float(value)
            except (TypeError, ValueError):
                raise SignalError(f'signal {name!r} is not a number (got {value!r})') from None
        return values
