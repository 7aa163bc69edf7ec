"""Scheme 3 (config/supervisor_3.yaml) on hand-made corners: its guards fire at the steps worked
out by hand from the corner's progress, the turn half-time sqrt(|turn| / alpha), the corner rate
and the ramp of the progress rate, its resets are the rate resets, and the MLF condition holds an
edge back until V has come down. No robot: the signals come from the reference progress alone
(wmr_common.protocol.ReferenceProgress, wmr_supervisor.signals.CornerSignals) and hand-made V."""
from __future__ import annotations

import math
from pathlib import Path

import pytest

from wmr_common.params import load_parameter_files, validate
from wmr_common.protocol import KNOWN_RESETS, ReferenceProgress
from wmr_supervisor.automaton import Supervisor, load_automaton, supervisor_schema
from wmr_supervisor.signals import CornerSignals, corner_rate_of, signal_names
from wmr_trajectory.trajectories import Polyline

CONFIG = Path(__file__).resolve().parents[3] / 'config'
T = 1e-3            # control period [s]
ALPHA = 3.0         # rad/s^2, the angular-acceleration limit (config/robot.yaml)
RATE_CHANGE = 3.0   # 1/s (config/trajectory.yaml)
H = math.sqrt((math.pi / 2) / ALPHA)   # half the time of a 90-degree turn under ALPHA


def scheme_3():
    raw = load_parameter_files([str(CONFIG / 'supervisor_3.yaml')], 'supervisor')
    values = validate(supervisor_schema(raw), raw, 'supervisor')
    automaton = load_automaton(values, signal_names(values['automaton.modes']), KNOWN_RESETS)
    return automaton, values


def drive(trajectory, steps, v=lambda mode, stamp: 0.0):
    """Step the supervisor on the reference progress alone: every transition as (step, edge,
    resets)."""
    automaton, values = scheme_3()
    rate = corner_rate_of(automaton)
    corners = CornerSignals(trajectory, ALPHA, rate)
    supervisor = Supervisor(automaton, values['mlf.abs_tolerance'], values['mlf.rel_tolerance'], T)
    progress = ReferenceProgress(rate_change=RATE_CHANGE)
    fired = []
    for k in range(steps):
        stamp = k * T
        signals = corners.compute(progress.progress, progress.corner_rate)
        signals.update({f'V.{m}': v(m, stamp) for m in automaton.modes})
        decision = supervisor.step(stamp, signals)
        if decision.transition is not None:
            fired.append((k, decision.transition.edge, decision.resets))
        progress.apply_resets(decision.resets)
        progress.advance(round(T * 1e9))
    return fired, rate


def first_step_at(t: float) -> int:
    """The first step k with k T >= t (t not within 1e-6 s of a step)."""
    return math.ceil(t / T)


def expected_steps(corner: float, rate: float) -> tuple[int, int, int, int]:
    """By hand, for a corner at progress ``corner`` reached at rate 1 from progress 0:
    slow when the window [corner - rate H, corner + rate H] begins 0.2 s ahead (at rate 1); the
    ramp from 1 to rate lasts (1 - rate) / RATE_CHANGE and covers its mean rate times that; then
    rate until the window begins (begin_turn), 2 H more (the window lasts 2 rate H of progress at
    rate) to its end (end_turn), and 0.5 s in leave (resume; leave is entered a step later)."""
    start = corner - rate * H
    k_slow = first_step_at(start - 0.2)
    ramp = (1.0 - rate) / RATE_CHANGE
    after_ramp = k_slow * T + ramp
    covered = k_slow * T + 0.5 * (1.0 + rate) * ramp
    t_start = after_ramp + (start - covered) / rate
    k_begin = first_step_at(t_start)
    k_end = first_step_at(t_start + 2 * H)
    return k_slow, k_begin, k_end, k_end + 1 + round(0.5 / T)


def test_scheme_3_switches_where_the_corner_and_the_rate_say():
    traj = Polyline([(0.0, 0.0), (3.0, 0.0), (3.0, 3.0)], 1.0)   # one left turn at progress 3
    fired, rate = drive(traj, 5000)
    assert rate == 0.75                                           # config/supervisor_3.yaml
    k_slow, k_begin, k_end, k_resume = expected_steps(3.0, rate)
    assert fired == [(k_slow, 'slow', ('corner_rate 0.75',)), (k_begin, 'begin_turn', ()),
                     (k_end, 'end_turn', ('full_rate',)), (k_resume, 'resume', ())]
    assert (k_slow, k_begin) == (2258, 2510)                      # the numbers, once, by hand


def test_the_mlf_condition_holds_the_end_of_the_second_turn_until_v_comes_down():
    """Two corners; V of the turn mode is 1 at the end of the first turn, 2 at the end of the
    second until stamp 8.0 s, then 0.5: end_turn of the second waits for 8.0 s (V_end 2 > 1 +
    1e-4 + 0.01)."""
    traj = Polyline([(0.0, 0.0), (3.0, 0.0), (3.0, 3.0), (6.0, 3.0)], 1.0)
    plain, _ = drive(traj, 12000, v=lambda mode, stamp: 1.0 if mode == 'turn' else 0.0)
    ends = [k for k, edge, _ in plain if edge == 'end_turn']
    assert len(ends) == 2 and ends[1] * T < 8.0

    def v(mode, stamp):
        if mode != 'turn':
            return 0.0
        return 1.0 if stamp < 5.0 else 2.0 if stamp < 8.0 else 0.5

    held, _ = drive(traj, 12000, v)
    ends = [k for k, edge, _ in held if edge == 'end_turn']
    assert ends[1] == first_step_at(8.0)


def test_a_corner_rate_outside_0_1_is_refused_when_the_automaton_is_loaded():
    from wmr_common.params import ConfigError
    raw = load_parameter_files([str(CONFIG / 'supervisor_3.yaml')], 'supervisor')
    raw['automaton.edge.slow.reset'] = ['corner_rate 1.5']
    values = validate(supervisor_schema(raw), raw, 'supervisor')
    with pytest.raises(ConfigError, match=r"automaton.edge.slow.reset.*'corner_rate 1.5': the "
                       r'corner rate must be in \(0, 1\]'):
        load_automaton(values, signal_names(values['automaton.modes']), KNOWN_RESETS)
    # two different corner rates: the corner signals would not know which windows to use
    raw['automaton.edge.slow.reset'] = ['corner_rate 0.5']
    raw['automaton.edge.begin_turn.reset'] = ['corner_rate 0.25']
    values = validate(supervisor_schema(raw), raw, 'supervisor')
    automaton = load_automaton(values, signal_names(values['automaton.modes']), KNOWN_RESETS)
    with pytest.raises(ValueError, match='exactly one corner_rate'):
        corner_rate_of(automaton)
