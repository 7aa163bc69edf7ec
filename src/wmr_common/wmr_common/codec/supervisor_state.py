"""/supervisor/state and /supervisor/handover (diagnostic_msgs/DiagnosticArray)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from .cdr import HARDWARE_ID, NS, _CDR_LE, _cdr_string, _CdrReader, _ONE, _STAMP, _U32
from .stamps import set_stamp, stamp_ns

SUPERVISOR_STATUS = 'supervisor'  # the status of /supervisor/state
HANDOVER_STATUS = 'handover'  # the status of /supervisor/handover


def _text(value: float) -> str:
    return repr(float(value))  # repr reads back exactly


def _flag(value: bool) -> str:
    return 'true' if value else 'false'


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan


@dataclass
class SupervisorState:
    """The content of one /supervisor/state (docs/architecture.md).

    ``mode`` was active at the stamp (its controller commanded this step), ``next_mode`` is active
    from the next step; ``next_controller`` is the controller enabled for the next step, the one
    this state hands it to (``'none'`` if none). ``lyapunov`` holds V per mode, ``signals`` every
    other guard signal. ``transition`` is the record of the transition decided at this step
    (``TransitionRecord.as_dict`` keys), ``fault`` the fault reason in the fault mode.
    """

    stamp_ns: int
    mode: str
    controller: str
    next_mode: str
    next_controller: str
    reference_held: bool
    lyapunov: dict[str, float] = field(default_factory=dict)
    signals: dict[str, float] = field(default_factory=dict)
    transition: dict[str, Any] | None = None
    fault: str | None = None


def _state_pairs(state: SupervisorState) -> list[tuple[str, str]]:
    pairs = [('mode', state.mode), ('controller', state.controller),
             ('next_mode', state.next_mode), ('next_controller', state.next_controller),
             ('reference_held', _flag(state.reference_held))]
    pairs += [(f'V.{mode}', _text(v)) for mode, v in state.lyapunov.items()]
    pairs += [(f'signal.{name}', _text(v)) for name, v in state.signals.items()]
    record = state.transition
    if record is not None:
        prev = record['v_prev_end']
        pairs += [('transition.edge', record['edge']), ('transition.source', record['source']),
                  ('transition.target', record['target']),
                  ('transition.guard', '; '.join(record['guard'])),
                  ('mlf.v_end', _text(record['v_end'])),
                  ('mlf.v_prev_end', 'none' if prev is None else _text(prev)),
                  ('mlf.held', _flag(record['mlf_held']))]
    return pairs


def _state_message(state: SupervisorState) -> str:
    return f'fault: {state.fault}' if state.fault is not None else state.mode


def encode_supervisor_state(state: SupervisorState) -> bytes:
    """/supervisor/state serialised (CDR, what ``publish`` sends for a DiagnosticArray): one
    DiagnosticStatus named ``supervisor``, hardware_id ``wmr``; level OK, or ERROR in the fault
    mode; message the mode (or ``fault: <reason>``); the key/values of the contract in order,
    floats written with ``repr``. Built as bytes: the supervisor publishes it every step, and the
    twenty-odd KeyValue messages are the cost of the typed path (:func:`supervisor_state_message`
    builds the same message typed; a test checks the two serialise alike)."""
    level = _level(DiagnosticStatus.ERROR if state.fault is not None else DiagnosticStatus.OK)
    pairs = _state_pairs(state)
    parts = [_CDR_LE, _STAMP.pack(*divmod(state.stamp_ns, NS)), _cdr_string(''),  # frame_id
             _ONE, bytes((level, 0, 0, 0)), _cdr_string(SUPERVISOR_STATUS),
             _cdr_string(_state_message(state)), _cdr_string(HARDWARE_ID), _U32.pack(len(pairs))]
    for key, value in pairs:
        parts.append(_cdr_string(key))
        parts.append(_cdr_string(value))
    data = b''.join(parts)
    if pairs:  # no padding after the last field: the last string's part less its length and text
        last = parts[-1]
        data = data[:len(data) - (len(last) - 4 - _U32.unpack_from(last)[0])]
    return data


def _level(level) -> int:
    """A DiagnosticStatus level (a byte, or an int from some deserialisers) as an int."""
    return level[0] if isinstance(level, (bytes, bytearray)) else int(level)


def _statuses(msg) -> tuple[int, list[tuple[int, str, str, list[tuple[str, str]]]]]:
    """(stamp [ns], [(level, name, message, [(key, value)])]) of a DiagnosticArray, given typed or
    as CDR bytes (a raw subscription's)."""
    if isinstance(msg, (bytes, bytearray, memoryview)):
        reader = _CdrReader(bytes(msg), 'diagnostic_msgs/DiagnosticArray')
        sec = reader.int32()
        ns = sec * NS + reader.uint32()
        reader.string()  # frame_id
        statuses = []
        for _ in range(reader.uint32()):
            level = reader.byte()
            name, message = reader.string(), reader.string()
            reader.string()  # hardware_id
            statuses.append((level, name, message,
                             [(reader.string(), reader.string()) for _ in range(reader.uint32())]))
        return ns, statuses
    return stamp_ns(msg.header.stamp), [
        (_level(st.level), st.name, st.message, [(kv.key, kv.value) for kv in st.values])
        for st in msg.status]


def supervisor_status(msg):
    """(stamp [ns], level, message, [(key, value)]) of the ``supervisor`` status of a
    /supervisor/state (typed or CDR bytes), or None if it has none."""
    ns, statuses = _statuses(msg)
    for level, name, message, pairs in statuses:
        if name == SUPERVISOR_STATUS:
            return ns, level, message, pairs
    return None


def decode_supervisor_state(msg) -> SupervisorState | None:
    """The :class:`SupervisorState` of one /supervisor/state (typed or CDR bytes), or None if it
    has no ``supervisor`` status. A missing key reads as empty (``''``), an unreadable number as
    NaN."""
    found = supervisor_status(msg)
    if found is None:
        return None
    ns, level, message, pairs = found
    values = dict(pairs)
    lyapunov = {key[2:]: _number(v) for key, v in values.items() if key.startswith('V.')}
    signals = {key[7:]: _number(v) for key, v in values.items() if key.startswith('signal.')}
    transition = None
    if values.get('transition.edge'):
        prev = values.get('mlf.v_prev_end', 'none')
        transition = {
            'stamp': ns * 1e-9, 'source': values.get('transition.source', ''),
            'target': values.get('transition.target', ''), 'edge': values['transition.edge'],
            'guard': [g for g in values.get('transition.guard', '').split('; ') if g],
            'v_end': _number(values.get('mlf.v_end', 'nan')),
            'v_prev_end': None if prev == 'none' else _number(prev),
            'mlf_held': values.get('mlf.held') == 'true'}
    fault = None
    if level >= _level(DiagnosticStatus.ERROR):
        fault = message[len('fault: '):] if message.startswith('fault: ') else message
    return SupervisorState(
        stamp_ns=ns, mode=values.get('mode', ''),
        controller=values.get('controller', ''), next_mode=values.get('next_mode', ''),
        next_controller=values.get('next_controller', ''),
        reference_held=values.get('reference_held') == 'true', lyapunov=lyapunov,
        signals=signals, transition=transition, fault=fault)


def encode_handover(ns: int, next_mode: str, next_controller: str) -> DiagnosticArray:
    """/supervisor/handover: the hand-over decided at step ``ns`` (stamp t_k): from step k + 1 on,
    ``next_controller`` commands (``'none'``: no controller), in mode ``next_mode``. One
    DiagnosticStatus named ``handover``, hardware_id ``wmr``, level OK, message the controller,
    key/values ``next_mode`` and ``next_controller``. Published when the controller changes (and
    once at start-up), so typed: it is not on the per-step path."""
    status = DiagnosticStatus()
    status.level = DiagnosticStatus.OK
    status.name = HANDOVER_STATUS
    status.hardware_id = HARDWARE_ID
    status.message = next_controller
    status.values = [KeyValue(key='next_mode', value=next_mode),
                     KeyValue(key='next_controller', value=next_controller)]
    msg = DiagnosticArray()
    set_stamp(msg.header.stamp, ns)
    msg.status = [status]
    return msg


def decode_handover(msg) -> tuple[int, str] | None:
    """(stamp [ns], next_controller) of a /supervisor/handover (typed or CDR bytes), or None if it
    has no ``handover`` status naming a controller."""
    ns, statuses = _statuses(msg)
    for _, name, _, pairs in statuses:
        if name == HANDOVER_STATUS:
            controller = dict(pairs).get('next_controller')
            return None if not controller else (ns, controller)
    return None
