"""The hybrid automaton's rules of a step, compiled (numba): a guard's predicate on one signal's
value, and the MLF condition for leaving a mode. Their one home: the supervisor's core
(``automaton.Predicate.holds``, ``automaton.Supervisor.mlf_holds``, so the supervisor node and the
offline runner) calls them from Python, and the batch kernel (``wmr_robustness.kernel``) inside its
compiled step.
"""
from __future__ import annotations

import math

from wmr_common.numeric import jit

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
