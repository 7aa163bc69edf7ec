"""The hybrid-automaton core: guards, priorities, resets, the MLF bookkeeping, time in mode, loading
the configurations and refusing bad ones. Every expected value below is worked out by hand from the
contract (binary-exact numbers where a comparison sits on a boundary)."""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from wmr_common.params import ConfigError, load_parameter_files, nested, validate
from wmr_supervisor.automaton import (
    SUPERVISOR_STATIC_SCHEMA, Automaton, Decision, Predicate, SignalError, Supervisor,
    TransitionRecord, load_automaton, parse_predicate, supervisor_schema,
)

CONFIG = Path(__file__).resolve().parents[3] / 'config'
# The signals the supervisor node computes (written out here, independently of signals.py).
SIGNALS = ('heading_error', 'abs_heading_error', 'reference_heading_rate', 'abs_heading_rate',
           'speed', 'position_error', 'reference_held')
RESETS = ('hold_reference', 'release_reference')
TEST_SIGNALS = ('go', 'back', 'x', 'y', 'flag')


def load(raw, signals=TEST_SIGNALS, resets=RESETS) -> Automaton:
    values = validate(supervisor_schema(raw), raw, 'supervisor')
    return load_automaton(values, signals, resets)


def load_file(path, signals=SIGNALS):
    raw = load_parameter_files([str(path)], 'supervisor')
    values = validate(supervisor_schema(raw), raw, 'supervisor')
    return values, load_automaton(values, signals, RESETS)


def two_mode(**changes):
    """Modes a (controller ca) and b (cb); edge go: a -> b on go > 0.5 and mlf, reset
    hold_reference; edge back: b -> a on back > 0.5 and mlf, reset release_reference."""
    raw = {
        'automaton.initial_mode': 'a',
        'automaton.modes': ['a', 'b'],
        'automaton.mode.a.controller': 'ca',
        'automaton.mode.b.controller': 'cb',
        'automaton.edges': ['go', 'back'],
        'automaton.edge.go.from': 'a',
        'automaton.edge.go.to': 'b',
        'automaton.edge.go.guard': ['go > 0.5', 'mlf'],
        'automaton.edge.go.reset': ['hold_reference'],
        'automaton.edge.back.from': 'b',
        'automaton.edge.back.to': 'a',
        'automaton.edge.back.guard': ['back > 0.5', 'mlf'],
        'automaton.edge.back.reset': ['release_reference'],
    }
    for key, value in changes.items():
        key = key.replace('__', '.')
        if value is DELETE:
            del raw[key]
        else:
            raw[key] = value
    return raw


DELETE = object()


def edges_raw(modes, edges, initial=None):
    """A raw parameter dict: ``modes`` names (controller c_<name>), ``edges`` as
    (name, from, to, priority, guard list, reset list)."""
    raw = {'automaton.initial_mode': initial or modes[0], 'automaton.modes': list(modes),
           'automaton.edges': [e[0] for e in edges]}
    for mode in modes:
        raw[f'automaton.mode.{mode}.controller'] = f'c_{mode}'
    for name, source, target, priority, guard, reset in edges:
        raw[f'automaton.edge.{name}.from'] = source
        raw[f'automaton.edge.{name}.to'] = target
        raw[f'automaton.edge.{name}.priority'] = priority
        raw[f'automaton.edge.{name}.guard'] = guard
        raw[f'automaton.edge.{name}.reset'] = reset
    return raw


# --- guard predicates -------------------------------------------------------------------------

@pytest.mark.parametrize('text, value, expected', [
    ('x < 0.5', 0.4, True), ('x < 0.5', 0.5, False), ('x < 0.5', 0.6, False),
    ('x <= 0.5', 0.4, True), ('x <= 0.5', 0.5, True), ('x <= 0.5', 0.6, False),
    ('x > 0.5', 0.4, False), ('x > 0.5', 0.5, False), ('x > 0.5', 0.6, True),
    ('x >= 0.5', 0.4, False), ('x >= 0.5', 0.5, True), ('x >= 0.5', 0.6, True),
    ('x == -2', -2.0, True), ('x == -2', -1.5, False),
    ('x != -2', -2.0, False), ('x != -2', 3.0, True),
    ('x>1e-3', 0.002, True), ('x>1e-3', 0.001, False),
    ('   x   <=-2  ', -2.0, True), ('x\t>=\t.5', 0.5, True), ('x < 1E+2', 99.0, True),
    ('x', 0.0, False), ('x', 1.0, True), ('x', -1.0, True), (' x ', 0.25, True),
])
def test_predicate_operators(text, value, expected):
    assert parse_predicate(text).holds({'x': value}) is expected


@pytest.mark.parametrize('text', ['x < 0.5', 'x <= 0.5', 'x > 0.5', 'x >= 0.5', 'x == 0.5',
                                  'x != 0.5', 'x'])
def test_a_nan_signal_makes_every_predicate_false(text):
    assert parse_predicate(text).holds({'x': math.nan}) is False


@pytest.mark.parametrize('text, signal, op, value', [
    ('abs_heading_error > 0.5', 'abs_heading_error', '>', 0.5),
    ('V.track<=1e-3', 'V.track', '<=', 0.001),
    ('x == -2', 'x', '==', -2.0), ('x != +3', 'x', '!=', 3.0), ('x > 5.', 'x', '>', 5.0),
    ('x >= .25', 'x', '>=', 0.25), ('x < -1.5e2', 'x', '<', -150.0),
    ('  mlf ', 'mlf', None, None),
])
def test_parse_predicate_fields(text, signal, op, value):
    assert parse_predicate(text) == Predicate(text.strip(), signal, op, value)
    assert str(parse_predicate(text)) == text.strip()


MALFORMED = ['x >', '> 0.5', 'x => 1', 'x > abc', 'x > 0.5 y', 'x < nan', 'x < inf', '', '   ',
             'x y', 'x >> 1', '1x > 0', 'x = 1', 'x > 1,5', 'x > 0.5 and y > 1', 'x. > 1']


@pytest.mark.parametrize('text', MALFORMED)
def test_malformed_predicate_is_refused(text):
    with pytest.raises(ValueError, match='malformed'):
        parse_predicate(text)
    with pytest.raises(ConfigError) as info:
        load(two_mode(automaton__edge__go__guard=[text, 'mlf']))
    assert info.value.parameter == 'automaton.edge.go.guard'
    assert 'malformed' in info.value.reason


def test_guard_is_a_conjunction():
    automaton = load(edges_raw(['a', 'b'], [('e', 'a', 'b', 0, ['x > 1', 'y < 0', 'flag'], [])]))
    (edge,) = automaton.edges_from('a')
    assert edge.holds({'x': 2.0, 'y': -1.0, 'flag': 1.0})
    assert not edge.holds({'x': 2.0, 'y': -1.0, 'flag': 0.0})
    assert not edge.holds({'x': 1.0, 'y': -1.0, 'flag': 1.0})
    assert not edge.holds({'x': 2.0, 'y': 0.0, 'flag': 1.0})
    assert edge.signals == {'x', 'y', 'flag'}
    assert edge.guard_text == ('x > 1', 'y < 0', 'flag')


# --- priorities and resets --------------------------------------------------------------------

def test_lower_priority_number_wins_whatever_the_declaration_order():
    automaton = load(edges_raw(['a', 'b', 'c'], [('low', 'a', 'b', 1, ['x > 0'], []),
                                                 ('high', 'a', 'c', 0, ['x > 0'], [])]))
    supervisor = Supervisor(automaton, 0.0, 0.0, 0.25)
    decision = supervisor.step(0.0, {'x': 1.0, 'V.a': 1.0})
    assert decision.transition.edge == 'high' and decision.next_mode == 'c'


def test_a_false_higher_priority_guard_lets_the_next_one_fire():
    automaton = load(edges_raw(['a', 'b', 'c'], [('low', 'a', 'b', 1, ['x > 0'], []),
                                                 ('high', 'a', 'c', 0, ['y > 0'], [])]))
    decision = Supervisor(automaton, 0.0, 0.0, 0.25).step(0.0, {'x': 1.0, 'y': 0.0, 'V.a': 1.0})
    assert decision.transition.edge == 'low' and decision.next_mode == 'b'


def test_equal_priorities_fire_in_declaration_order():
    automaton = load(edges_raw(['a', 'b', 'c'], [('first', 'a', 'b', 0, ['x > 0'], []),
                                                 ('second', 'a', 'c', 0, ['x > 0'], [])]))
    decision = Supervisor(automaton, 0.0, 0.0, 0.25).step(0.0, {'x': 1.0, 'V.a': 1.0})
    assert decision.transition.edge == 'first' and decision.next_mode == 'b'


def test_edges_from_sorts_by_priority_then_declaration():
    edges = [('e1', 'a', 'b', 2, ['x > 0'], []), ('e2', 'a', 'b', 0, ['x > 0'], []),
             ('other', 'b', 'a', -5, ['x > 0'], []), ('e3', 'a', 'b', 2, ['x > 0'], []),
             ('e4', 'a', 'b', 0, ['x > 0'], []), ('e5', 'a', 'b', -1, ['x > 0'], [])]
    automaton = load(edges_raw(['a', 'b'], edges))
    assert [e.name for e in automaton.edges_from('a')] == ['e5', 'e2', 'e4', 'e1', 'e3']
    assert [e.name for e in automaton.edges_from('b')] == ['other']
    assert [e.name for e in automaton.edges] == ['e1', 'e2', 'other', 'e3', 'e4', 'e5']
    with pytest.raises(KeyError):
        automaton.edges_from('z')


def test_resets_are_reported_with_the_transition_only():
    supervisor = Supervisor(load(two_mode()), 0.0, 0.0, 0.25)
    stay = supervisor.step(0.0, {'go': 0.0, 'back': 0.0, 'V.a': 1.0})
    assert stay.resets == () and stay.transition is None
    go = supervisor.step(0.25, {'go': 1.0, 'back': 0.0, 'V.a': 1.0})
    assert go.resets == ('hold_reference',)
    back = supervisor.step(0.5, {'go': 0.0, 'back': 1.0, 'V.b': 1.0})
    assert back.resets == ('release_reference',)


def test_an_edge_without_reset_reports_none():
    automaton = load(edges_raw(['a', 'b'], [('e', 'a', 'b', 0, ['x > 0'], [])]))
    decision = Supervisor(automaton, 0.0, 0.0, 0.25).step(0.0, {'x': 1.0, 'V.a': 1.0})
    assert decision.transition is not None and decision.resets == ()


def test_reset_list_may_name_several_actions_in_order():
    automaton = load(edges_raw(['a', 'b'], [('e', 'a', 'b', 0, ['x > 0'],
                                             ['release_reference', 'hold_reference'])]))
    decision = Supervisor(automaton, 0.0, 0.0, 0.25).step(0.0, {'x': 1.0, 'V.a': 1.0})
    assert decision.resets == ('release_reference', 'hold_reference')


# --- MLF bookkeeping --------------------------------------------------------------------------

def step(supervisor, stamp, go=0.0, back=0.0, **v):
    signals = {'go': go, 'back': back}
    signals.update({f'V.{mode}': value for mode, value in v.items()})
    return supervisor.step(stamp, signals)


def test_mlf_bookkeeping_over_a_hand_written_sequence():
    # abs 0.25, rel 0.125: a mode left with V = p may be left again when V <= p + 0.25 + p / 8.
    supervisor = Supervisor(load(two_mode()), 0.25, 0.125, 0.25)
    # First activation of a: no previous end, the condition holds.
    d = step(supervisor, 0.0, go=1, a=4.0, b=100.0)
    assert d.signals['mlf'] == 1.0 and d.next_mode == 'b'
    assert d.transition == TransitionRecord(0.0, 'a', 'b', 'go', ('go > 0.5', 'mlf'), 4.0, None,
                                            True)
    # First activation of b.
    d = step(supervisor, 0.25, back=1, a=100.0, b=8.0)
    assert d.transition == TransitionRecord(0.25, 'b', 'a', 'back', ('back > 0.5', 'mlf'), 8.0,
                                            None, True)
    # a again: bound 4 + 0.25 + 0.5 = 4.75. 4.875 and the next double above 4.75 block the edge.
    d = step(supervisor, 0.5, go=1, a=4.875, b=0.0)
    assert d.signals['mlf'] == 0.0 and d.transition is None and d.next_mode == 'a'
    d = step(supervisor, 0.75, go=1, a=math.nextafter(4.75, math.inf), b=0.0)
    assert d.signals['mlf'] == 0.0 and d.transition is None
    # Exactly on the bound: holds.
    d = step(supervisor, 1.0, go=1, a=4.75, b=0.0)
    assert d.transition == TransitionRecord(1.0, 'a', 'b', 'go', ('go > 0.5', 'mlf'), 4.75, 4.0,
                                            True)
    # b again: bound 8 + 0.25 + 1 = 9.25. 9.5 blocks; 3 satisfies mlf but the event is absent;
    # 9 with the event fires, and 9 (not the smaller 3 seen on the way) is recorded.
    d = step(supervisor, 1.25, back=1, a=0.0, b=9.5)
    assert d.signals['mlf'] == 0.0 and d.transition is None
    d = step(supervisor, 1.5, back=0, a=0.0, b=3.0)
    assert d.signals['mlf'] == 1.0 and d.transition is None
    d = step(supervisor, 1.75, back=1, a=0.0, b=9.0)
    assert d.transition == TransitionRecord(1.75, 'b', 'a', 'back', ('back > 0.5', 'mlf'), 9.0,
                                            8.0, True)
    # a a third time is compared with its last end, 4.75: bound 4.75 + 0.25 + 0.59375 = 5.59375.
    d = step(supervisor, 2.0, go=1, a=5.5, b=0.0)
    assert d.transition == TransitionRecord(2.0, 'a', 'b', 'go', ('go > 0.5', 'mlf'), 5.5, 4.75,
                                            True)
    assert [r.stamp for r in supervisor.history] == [0.0, 0.25, 1.0, 1.75, 2.0]
    assert supervisor.end_values == {'a': 5.5, 'b': 9.0}


def test_mlf_with_zero_tolerance_allows_equality_only():
    supervisor = Supervisor(load(two_mode()), 0.0, 0.0, 0.25)
    step(supervisor, 0.0, go=1, a=2.0)
    step(supervisor, 0.25, back=1, b=1.0)
    assert step(supervisor, 0.5, go=1, a=math.nextafter(2.0, math.inf)).transition is None
    assert step(supervisor, 0.75, go=1, a=2.0).transition.v_prev_end == 2.0


def test_mlf_relative_tolerance_uses_the_magnitude_of_the_previous_value():
    # abs 0, rel 0.5, previous end -4: bound -4 + 0.5 * 4 = -2 (it would be -6 without the |.|).
    supervisor = Supervisor(load(two_mode()), 0.0, 0.5, 0.25)
    step(supervisor, 0.0, go=1, a=-4.0)
    step(supervisor, 0.25, back=1, b=0.0)
    assert step(supervisor, 0.5, go=1, a=-1.5).signals['mlf'] == 0.0
    d = step(supervisor, 0.75, go=1, a=-2.0)
    assert d.signals['mlf'] == 1.0 and d.transition.v_prev_end == -4.0


def test_mlf_absolute_tolerance_alone():
    # abs 0.5, rel 0: previous end 0, bound 0.5.
    supervisor = Supervisor(load(two_mode()), 0.5, 0.0, 0.25)
    step(supervisor, 0.0, go=1, a=0.0)
    step(supervisor, 0.25, back=1, b=0.0)
    assert step(supervisor, 0.5, go=1, a=0.625).transition is None
    assert step(supervisor, 0.75, go=1, a=0.5).transition is not None


def test_mlf_does_not_hold_for_nan():
    supervisor = Supervisor(load(two_mode()), 0.25, 0.125, 0.25)
    step(supervisor, 0.0, go=1, a=1.0)
    step(supervisor, 0.25, back=1, b=1.0)
    d = step(supervisor, 0.5, go=1, a=math.nan)
    assert d.signals['mlf'] == 0.0 and d.transition is None


def test_a_guard_without_mlf_fires_while_the_condition_fails_and_records_that():
    raw = edges_raw(['a', 'b'], [('go', 'a', 'b', 0, ['go > 0.5', 'mlf'], []),
                                 ('back', 'b', 'a', 0, ['back > 0.5'], [])])
    supervisor = Supervisor(load(raw), 0.0, 0.0, 0.25)
    step(supervisor, 0.0, go=1, a=1.0)
    step(supervisor, 0.25, back=1, b=1.0)
    step(supervisor, 0.5, go=1, a=1.0)
    d = step(supervisor, 0.75, back=1, b=3.0)
    assert d.transition == TransitionRecord(0.75, 'b', 'a', 'back', ('back > 0.5',), 3.0, 1.0,
                                            False)
    # The recorded end is 3.0 even though the condition failed.
    assert supervisor.end_values['b'] == 3.0


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.sampled_from([0.0, 1.0]),
                          st.floats(min_value=0.0, max_value=10.0, allow_nan=False)),
                min_size=1, max_size=60),
       st.sampled_from([0.0, 1e-6, 0.25]), st.sampled_from([0.0, 1e-3, 0.125]))
def test_mlf_invariants_over_random_sequences(steps, abs_tol, rel_tol):
    # One edge each way, guard [event, mlf]: the supervisor leaves a mode exactly when the event
    # is present and V <= p + abs + rel |p| for p the V at the previous exit (or on the first).
    raw = edges_raw(['a', 'b'], [('go', 'a', 'b', 0, ['flag', 'mlf'], []),
                                 ('back', 'b', 'a', 0, ['flag', 'mlf'], [])])
    supervisor = Supervisor(load(raw), abs_tol, rel_tol, 0.25)
    last_exit: dict[str, float] = {}
    mode = 'a'
    for k, (event, v) in enumerate(steps):
        d = supervisor.step(0.25 * k, {'flag': event, 'V.a': v, 'V.b': v})
        assert d.mode == mode
        previous = last_exit.get(mode)
        allowed = previous is None or v <= previous + abs_tol + rel_tol * abs(previous)
        if event and allowed:
            assert d.transition is not None
            assert d.transition.v_end == v
            assert d.transition.v_prev_end == last_exit.get(mode)
            assert d.transition.mlf_held
            last_exit[mode] = v
            mode = 'b' if mode == 'a' else 'a'
        else:
            assert d.transition is None
        assert supervisor.mode == mode
    assert all(r.mlf_held for r in supervisor.history)


# --- time in mode and the step at which a transition takes effect ----------------------------

def test_time_in_mode_counts_from_the_first_stamp_and_from_the_step_after_a_transition():
    raw = edges_raw(['a', 'b'], [('ab', 'a', 'b', 0, ['time_in_mode >= 0.5'], []),
                                 ('ba', 'b', 'a', 0, ['time_in_mode >= 0.75'], [])])
    supervisor = Supervisor(load(raw), 0.0, 0.0, 0.25)
    seen = []
    for k in range(9):
        stamp = 10.0 + 0.25 * k
        d = supervisor.step(stamp, {'V.a': 0.0, 'V.b': 0.0})
        seen.append((stamp, d.mode, d.signals['time_in_mode'], d.next_mode))
    # a entered at 10.0 (first stamp) -> leaves at 10.5; b entered at 10.75 -> leaves at 11.5;
    # a entered at 11.75.
    assert seen == [(10.0, 'a', 0.0, 'a'), (10.25, 'a', 0.25, 'a'), (10.5, 'a', 0.5, 'b'),
                    (10.75, 'b', 0.0, 'b'), (11.0, 'b', 0.25, 'b'), (11.25, 'b', 0.5, 'b'),
                    (11.5, 'b', 0.75, 'a'), (11.75, 'a', 0.0, 'a'), (12.0, 'a', 0.25, 'a')]


def test_a_transition_takes_effect_at_the_next_step():
    supervisor = Supervisor(load(two_mode()), 0.0, 0.0, 0.25)
    assert supervisor.mode == 'a'
    d = step(supervisor, 0.0, go=1, a=7.0, b=3.0)
    assert (d.mode, d.next_mode) == ('a', 'b')
    assert d.signals['V'] == 7.0  # this step's command came from a
    assert supervisor.mode == 'b'
    d = step(supervisor, 0.25, a=7.0, b=3.0)
    assert (d.mode, d.next_mode) == ('b', 'b')
    assert d.signals['V'] == 3.0
    assert d.signals['time_in_mode'] == 0.0


def test_decision_signals_hold_the_inputs_and_the_computed_ones():
    supervisor = Supervisor(load(two_mode()), 0.0, 0.0, 0.25)
    d = supervisor.step(1.0, {'go': 0, 'back': True, 'V.a': 2, 'V.b': 5.0, 'speed': 0.5})
    assert d == Decision(1.0, 'a', 'a', None, (),
                         {'go': 0.0, 'back': 1.0, 'V.a': 2.0, 'V.b': 5.0, 'speed': 0.5, 'V': 2.0,
                          'time_in_mode': 0.0, 'mlf': 1.0})
    assert all(type(v) is float for v in d.signals.values())


def test_guards_may_read_the_active_v_and_each_mode_v():
    raw = edges_raw(['a', 'b'], [('ab', 'a', 'b', 0, ['V < 1', 'V.b >= 2'], [])])
    supervisor = Supervisor(load(raw), 0.0, 0.0, 0.25)
    assert supervisor.step(0.0, {'V.a': 0.5, 'V.b': 1.0}).transition is None
    assert supervisor.step(0.25, {'V.a': 1.0, 'V.b': 2.0}).transition is None
    assert supervisor.step(0.5, {'V.a': 0.5, 'V.b': 2.0}).next_mode == 'b'


def test_transition_record_as_dict_is_json():
    record = TransitionRecord(1.5, 'track', 'turn', 'corner', ('abs_heading_error > 0.5', 'mlf'),
                              0.25, None, True)
    expected = {'stamp': 1.5, 'source': 'track', 'target': 'turn', 'edge': 'corner',
                'guard': ['abs_heading_error > 0.5', 'mlf'], 'v_end': 0.25, 'v_prev_end': None,
                'mlf_held': True}
    assert json.loads(json.dumps(record.as_dict())) == expected


# --- fault state and bad step input -----------------------------------------------------------

def test_fault_is_terminal():
    supervisor = Supervisor(load(two_mode()), 0.0, 0.0, 0.25)
    step(supervisor, 0.0, go=1, a=1.0)
    assert not supervisor.faulted and supervisor.fault_reason is None
    supervisor.fault('deactivate on heading_controller: no answer')
    supervisor.fault('a later reason')
    assert supervisor.faulted
    assert supervisor.fault_reason == 'deactivate on heading_controller: no answer'
    for k in range(1, 4):
        d = step(supervisor, 0.25 * k, go=1, back=1, a=0.0, b=0.0)
        assert (d.mode, d.next_mode, d.transition, d.resets) == ('b', 'b', None, ())
    assert supervisor.mode == 'b' and len(supervisor.history) == 1


@pytest.mark.parametrize('signals, match', [
    ({'go': 1.0, 'back': 0.0}, 'V.a'),
    ({'back': 0.0, 'V.a': 1.0}, 'go'),
    ({'go': 1.0, 'back': 0.0, 'V.a': 1.0, 'mlf': 1.0}, 'computed'),
    ({'go': 1.0, 'back': 0.0, 'V.a': 1.0, 'V': 1.0}, 'computed'),
    ({'go': 1.0, 'back': 0.0, 'V.a': 1.0, 'time_in_mode': 0.0}, 'computed'),
    ({'go': 'yes', 'back': 0.0, 'V.a': 1.0}, 'not a number'),
])
def test_bad_step_input_is_refused(signals, match):
    supervisor = Supervisor(load(two_mode()), 0.0, 0.0, 0.25)
    with pytest.raises(SignalError, match=match):
        supervisor.step(0.0, signals)
    assert supervisor.mode == 'a' and supervisor.history == []


def test_stamps_must_increase():
    supervisor = Supervisor(load(two_mode()), 0.0, 0.0, 0.25)
    step(supervisor, 1.0, a=1.0)
    for stamp in (1.0, 0.75, math.nan, math.inf):
        with pytest.raises(SignalError, match='stamp'):
            step(supervisor, stamp, a=1.0)


@pytest.mark.parametrize('abs_tol, rel_tol, period', [(-1.0, 0.0, 0.1), (0.0, -0.1, 0.1),
                                                      (math.nan, 0.0, 0.1), (0.0, 0.0, 0.0),
                                                      (0.0, 0.0, -0.1), (0.0, 0.0, math.inf)])
def test_supervisor_refuses_meaningless_tolerances_and_periods(abs_tol, rel_tol, period):
    with pytest.raises(ValueError):
        Supervisor(load(two_mode()), abs_tol, rel_tol, period)


# --- the configurations -----------------------------------------------------------------------

def test_scheme1_loads_as_the_papers_two_mode_automaton():
    values, automaton = load_file(CONFIG / 'supervisor_1.yaml')
    assert automaton.initial_mode == 'track'
    assert {m: mode.controller for m, mode in automaton.modes.items()} == {
        'track': 'position_controller', 'turn': 'heading_controller'}
    assert automaton.controllers == ('position_controller', 'heading_controller')
    corner, aligned = automaton.edges
    assert (corner.name, corner.source, corner.target, corner.priority, corner.guard_text,
            corner.reset) == ('corner', 'track', 'turn', 0,
                              ('reference_heading_rate > 10.0', 'mlf'), ('hold_reference',))
    assert (aligned.name, aligned.source, aligned.target, aligned.guard_text, aligned.reset) == (
        'aligned', 'turn', 'track',
        ('abs_heading_error < 0.01', 'abs_heading_rate < 0.05', 'speed < 0.02', 'mlf'),
        ('release_reference',))
    assert (values['mlf.abs_tolerance'], values['mlf.rel_tolerance'],
            values['service_timeout']) == (1e-4, 1e-2, 10.0)

    supervisor = Supervisor(automaton, values['mlf.abs_tolerance'], values['mlf.rel_tolerance'],
                            0.005)
    base = {name: 0.0 for name in SIGNALS}
    corner_step = dict(base, abs_heading_error=1.5708, reference_heading_rate=1570.8,
                       **{'V.track': 0.1, 'V.turn': 2.0})
    assert supervisor.step(0.0, corner_step).next_mode == 'turn'
    turning = dict(base, abs_heading_error=0.005, abs_heading_rate=0.5,
                   **{'V.track': 0.1, 'V.turn': 0.5})
    assert supervisor.step(0.005, turning).next_mode == 'turn'  # still rotating
    done = dict(turning, abs_heading_rate=0.01)
    d = supervisor.step(0.01, done)
    assert d.next_mode == 'track' and d.resets == ('release_reference',)


def test_scheme2_loads_as_one_mode_without_edges():
    values, automaton = load_file(CONFIG / 'supervisor_2.yaml')
    assert list(automaton.modes) == ['track'] and automaton.edges == ()
    assert automaton.controllers == ('position_controller',)
    assert (values['mlf.abs_tolerance'], values['mlf.rel_tolerance']) == (1e-6, 1e-3)
    supervisor = Supervisor(automaton, 1e-6, 1e-3, 0.005)
    for k in range(5):
        d = supervisor.step(0.005 * k, dict({n: 3.0 for n in SIGNALS}, **{'V.track': float(k)}))
        assert d.next_mode == 'track' and d.transition is None


def test_schema_of_scheme1_is_the_static_part_plus_one_entry_per_mode_and_edge():
    raw = load_parameter_files([str(CONFIG / 'supervisor_1.yaml')], 'supervisor')
    schema = supervisor_schema(raw)
    names = [p.name for p in schema]
    assert names[:len(SUPERVISOR_STATIC_SCHEMA)] == [p.name for p in SUPERVISOR_STATIC_SCHEMA]
    assert set(names) == {
        'automaton.initial_mode', 'automaton.modes', 'automaton.edges', 'mlf.abs_tolerance',
        'mlf.rel_tolerance', 'service_timeout',
        'automaton.mode.track.controller', 'automaton.mode.turn.controller',
        *(f'automaton.edge.{e}.{part}' for e in ('corner', 'aligned')
          for part in ('from', 'to', 'priority', 'guard', 'reset'))}
    defaults = {p.name: p.default for p in schema}
    assert defaults['automaton.edge.corner.priority'] == 0
    assert defaults['automaton.edge.corner.reset'] == []
    assert defaults['automaton.mode.track.controller'] is None
    assert (defaults['mlf.abs_tolerance'], defaults['mlf.rel_tolerance'],
            defaults['service_timeout']) == (1e-6, 1e-3, 2.0)


def test_priority_and_reset_defaults_apply():
    raw = two_mode(automaton__edge__go__reset=DELETE)
    automaton = load(raw)
    go = automaton.edges[0]
    assert go.priority == 0 and go.reset == ()


def test_three_mode_automaton_from_config_runs_through_every_mode():
    values, automaton = load_file(CONFIG / 'supervisor_three_mode.yaml')
    assert list(automaton.modes) == ['track', 'turn', 'settle']
    assert automaton.controllers == ('position_controller', 'heading_controller')
    supervisor = Supervisor(automaton, values['mlf.abs_tolerance'], values['mlf.rel_tolerance'],
                            0.25)
    base = {name: 0.0 for name in SIGNALS}
    # (stamp, abs_heading_error, position_error, V of every mode) -> expected (mode, next, resets)
    script = [
        (0.0, 0.1, 0.0, 2.0, ('track', 'track', ())),            # heading error small
        (0.25, 1.5, 0.0, 2.0, ('track', 'turn', ('hold_reference',))),  # corner, first exit
        (0.5, 0.3, 0.0, 1.0, ('turn', 'turn', ())),              # still turning
        (0.75, 0.04, 0.0, 1.0, ('turn', 'settle', ('release_reference',))),
        (1.0, 0.0, 0.01, 0.5, ('settle', 'settle', ())),         # time_in_mode 0
        (1.25, 0.0, 0.01, 0.5, ('settle', 'settle', ())),        # time_in_mode 0.25
        (1.5, 0.0, 0.1, 0.5, ('settle', 'settle', ())),          # 0.5 s, but too far
        (1.75, 0.0, 0.02, 0.5, ('settle', 'track', ())),         # 0.75 s and close
        # track again: left last at V = 2, bound 2 + 1e-6 + 2e-3 = 2.002001; 3 blocks the corner.
        (2.0, 1.5, 0.0, 3.0, ('track', 'track', ())),
        (2.25, 1.5, 0.0, 2.001, ('track', 'turn', ('hold_reference',))),
    ]
    for stamp, heading, position, v, expected in script:
        signals = dict(base, abs_heading_error=heading, position_error=position,
                       **{f'V.{m}': v for m in automaton.modes})
        d = supervisor.step(stamp, signals)
        assert (d.mode, d.next_mode, d.resets) == expected, stamp
    assert [(r.edge, r.source, r.target, r.v_end, r.v_prev_end) for r in supervisor.history] == [
        ('corner', 'track', 'turn', 2.0, None), ('aligned', 'turn', 'settle', 1.0, None),
        ('settled', 'settle', 'track', 0.5, None), ('corner', 'track', 'turn', 2.001, 2.0)]
    assert supervisor.mode == 'turn'


# --- bad configuration: one ConfigError naming the parameter ---------------------------------

BAD = [
    # unknown keys
    (dict(automaton__edge__go__priorty=1), 'automaton.edge.go.priorty', 'unknown'),
    (dict(automaton__mode__c__controller='cc'), 'automaton.mode.c.controller', 'unknown'),
    (dict(mlf__abs_tol=0.1), 'mlf.abs_tol', 'unknown'),
    # modes
    (dict(automaton__mode__b__controller=DELETE), 'automaton.mode.b.controller', 'missing'),
    (dict(automaton__mode__b__controller=''), 'automaton.mode.b.controller', 'no controller'),
    (dict(automaton__modes=['a', 'a'], automaton__mode__b__controller=DELETE,
          automaton__edges=[]), 'automaton.modes', 'twice'),
    (dict(automaton__modes=['a', 'b.c']), 'automaton.modes', 'not a valid name'),
    (dict(automaton__modes='a'), 'automaton.modes', 'type string_array'),
    # initial mode
    (dict(automaton__initial_mode=DELETE), 'automaton.initial_mode', 'no initial mode'),
    (dict(automaton__initial_mode=''), 'automaton.initial_mode', 'no initial mode'),
    (dict(automaton__initial_mode='z'), 'automaton.initial_mode', "'z' is not one of the modes"),
    # edges
    (dict(automaton__edge__go__to='z'), 'automaton.edge.go.to', "'z' is not one of the modes"),
    (dict(automaton__edge__back__from='z'), 'automaton.edge.back.from', 'not one of the modes'),
    (dict(automaton__edge__go__to=DELETE), 'automaton.edge.go.to', 'missing'),
    (dict(automaton__edges=['go', 'back', 'go']), 'automaton.edges', 'twice'),
    (dict(automaton__edge__go__priority=0.5), 'automaton.edge.go.priority', 'type integer'),
    # guards
    (dict(automaton__edge__go__guard=['speeed > 1', 'mlf']), 'automaton.edge.go.guard',
     "unknown signal 'speeed'"),
    (dict(automaton__edge__go__guard=['V.z < 1']), 'automaton.edge.go.guard',
     "unknown signal 'V.z'"),
    (dict(automaton__edge__go__guard=['go >> 1']), 'automaton.edge.go.guard', 'malformed'),
    (dict(automaton__edge__go__guard=[]), 'automaton.edge.go.guard', 'empty'),
    (dict(automaton__edge__go__guard=DELETE), 'automaton.edge.go.guard', 'missing'),
    (dict(automaton__edge__go__guard='go > 1'), 'automaton.edge.go.guard', 'type string_array'),
    # resets
    (dict(automaton__edge__go__reset=['hold_referense']), 'automaton.edge.go.reset',
     "unknown reset 'hold_referense'"),
    # tolerances and timeout
    (dict(mlf__abs_tolerance=-1.0), 'mlf.abs_tolerance', '>= 0'),
    (dict(mlf__rel_tolerance=-0.5), 'mlf.rel_tolerance', '>= 0'),
    (dict(service_timeout=0.0), 'service_timeout', '> 0'),
]


@pytest.mark.parametrize('changes, parameter, reason', BAD,
                         ids=[f'{b[1]}:{b[2]}' for b in BAD])
def test_bad_configuration_is_refused_naming_the_parameter(tmp_path, changes, parameter, reason):
    # Through a real parameter file, so an empty list reaches the loader as an unset value.
    path = tmp_path / 'supervisor.yaml'
    path.write_text(yaml.safe_dump({'supervisor': {'ros__parameters': nested(two_mode(**changes))}}))
    with pytest.raises(ConfigError) as info:
        load_file(path, signals=TEST_SIGNALS)
    assert info.value.parameter == parameter
    assert reason in info.value.reason
    assert info.value.node == 'supervisor'
    assert parameter in str(info.value)


def test_an_automaton_without_modes_is_refused():
    raw = {'automaton.initial_mode': 'a', 'automaton.modes': None, 'automaton.edges': None}
    with pytest.raises(ConfigError) as info:
        load(raw)
    assert info.value.parameter == 'automaton.modes' and 'no mode' in info.value.reason


def test_empty_lists_read_as_none_are_empty():
    raw = {'automaton.initial_mode': 'a', 'automaton.modes': ['a'],
           'automaton.mode.a.controller': 'ca', 'automaton.edges': None}
    automaton = load(raw)
    assert automaton.edges == () and automaton.edges_from('a') == ()


def test_the_core_does_not_import_rclpy():
    code = 'import sys, wmr_supervisor.automaton; sys.exit(1 if "rclpy" in sys.modules else 0)'
    assert subprocess.run([sys.executable, '-c', code]).returncode == 0
