"""The hybrid automaton's rules of a step, compiled (numba): the base signals of a step, the corner
signals, a guard's predicate on one signal's value, and the MLF condition for leaving a mode. Their one home: the
supervisor's core (``signals.SignalComputer`` and ``signals.CornerSignals``, ``automaton.Predicate.holds``,
``automaton.Supervisor.mlf_holds``, so the supervisor node and the offline runner) calls them from
Python, and the batch kernel (``wmr_robustness.kernel``) inside its compiled step.
"""
from __future__ import annotations

import math

import numpy as np

from wmr_common.numeric import jit, wrap

# a predicate's operator: a bare signal (non-zero), then <, <=, >, >=, ==, !=
OP_BARE, OP_LT, OP_LE, OP_GT, OP_GE, OP_EQ, OP_NE = range(7)
OP_CODES = {None: OP_BARE, '<': OP_LT, '<=': OP_LE, '>': OP_GT, '>=': OP_GE, '==': OP_EQ,
            '!=': OP_NE}


@jit
def predicate(op, x, value):
    """Whether ``x op value`` holds (a bare signal: ``x`` non-zero); false on a NaN ``x``."""
    if math.isnan(x):
        return False
    if op == OP_BARE:
        return x != 0.0
    if op == OP_LT:
        return x < value
    if op == OP_LE:
        return x <= value
    if op == OP_GT:
        return x > value
    if op == OP_GE:
        return x >= value
    if op == OP_EQ:
        return x == value
    return x != value


@jit
def mlf_holds(has_previous, v_end, previous, abs_tolerance, rel_tolerance):
    """The MLF condition for leaving a mode whose V is now ``v_end``: true the first time (no
    ``previous`` end value), else V_end <= previous + abs_tolerance + rel_tolerance |previous|."""
    return (not has_previous
            or v_end <= previous + abs_tolerance + rel_tolerance * abs(previous))


# what base_signals returns, in order (signals.py describes each)
BASE_SIGNAL_NAMES = ('heading_error', 'abs_heading_error', 'reference_heading_rate',
                     'abs_heading_rate', 'speed', 'position_error', 'reference_held')


@jit
def base_signals(d, period, has_previous, previous_yaw, x, y, yaw, v, omega, ref_x, ref_y,
                 ref_yaw, ref_yaw_rate, held):
    """The signals of :data:`BASE_SIGNAL_NAMES` for the measurement (x, y, yaw, v, omega) of P_o
    and the reference point, heading and heading rate, ``previous_yaw`` the previous step's
    reference heading (if ``has_previous``), ``d`` the offset of P_c and ``period`` the step."""
    heading_error = wrap(ref_yaw - yaw)
    rate = abs(ref_yaw_rate)
    if has_previous:
        rate = max(rate, abs(wrap(ref_yaw - previous_yaw)) / period)
    position_error = math.hypot(x + d * math.cos(yaw) - ref_x, y + d * math.sin(yaw) - ref_y)
    return (heading_error, abs(heading_error), rate, abs(omega), abs(v), position_error,
            1.0 if held else 0.0)


@jit
def corner_times(starts, ends, progress, rate):
    """(time_to_turn, time_past_turn) at reference ``progress`` [s] with the progress running at
    ``rate``: ``starts`` and ``ends`` are the turn windows' first and last progress, in order
    (``signals.CornerSignals``); NaN where there is no such window."""
    i = np.searchsorted(starts, progress, side='right')  # windows begun: 0 .. i-1
    j = np.searchsorted(ends, progress, side='right')    # windows ended: 0 .. j-1
    to_turn = (starts[j] - progress) / rate if j < starts.size else math.nan
    past = (progress - ends[i - 1]) / rate if i > 0 else math.nan
    return to_turn, past
