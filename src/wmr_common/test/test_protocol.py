"""The rules of a step (wmr_common.protocol) on hand-derived cases."""
import numpy as np
import pytest

from wmr_common.protocol import (KNOWN_RESETS, RESETS, ReferenceProgress, ResetError, at_rest,
                                 goal_reached, parse_rate_reset, reference_finished,
                                 resets_corner_rate, resets_hold, run_complete, run_failed)

MS = 1_000_000  # ns


def test_progress_follows_time_until_held_and_counts_the_hold():
    """1 ms steps: 3 running, then a hold decided at step 3 (3 steps held), then released."""
    p = ReferenceProgress()
    for _ in range(3):
        p.advance(MS)
    assert (p.progress_ns, p.held_ns, p.hold_ns) == (3 * MS, 0, 0)
    assert p.apply_resets(['hold_reference'])       # decided at step 3: from step 4 on
    assert p.progress_ns == 3 * MS                   # a reset does not move the progress itself
    for _ in range(3):
        p.advance(MS)
    assert (p.progress_ns, p.held_ns, p.hold_ns) == (3 * MS, 3 * MS, 3 * MS)
    assert p.apply_resets(['release_reference'])
    p.advance(MS)
    assert (p.progress_ns, p.held_ns, p.hold_ns) == (4 * MS, 3 * MS, 0)  # a new hold starts at 0
    assert p.progress == pytest.approx(0.004, abs=0.0)
    assert not p.apply_resets([])                    # no reset: no change
    assert not p.set_held(False)                     # releasing a running reference changes nothing


def test_resets_in_order_and_unknown_ones_refused():
    assert RESETS == ('hold_reference', 'release_reference', 'full_rate')
    assert resets_hold(['hold_reference'], False) is True
    assert resets_hold(['release_reference'], True) is False
    assert resets_hold(['hold_reference', 'release_reference'], False) is False  # the last wins
    assert resets_hold([], True) is True
    with pytest.raises(ResetError, match="unknown reset 'reset_odometry'"):
        resets_hold(['reset_odometry'], False)
    with pytest.raises(ResetError):
        ReferenceProgress().apply_resets(['hold', 'release'])


def test_the_reference_is_finished_at_its_duration_not_a_nanosecond_before():
    duration = 24.0
    assert reference_finished(24_000_000_000 * 1e-9, duration)    # 24.000000000000004 or 24.0
    assert reference_finished(24.001, duration)
    assert not reference_finished(23_999_999_999 * 1e-9, duration)
    assert not reference_finished(23.999, duration)
    np.testing.assert_array_equal(reference_finished(np.array([23.999, 24.0, 30.0]), duration),
                                  [False, True, True])


def test_the_goal_is_reached_once_finished_and_within_the_tolerance():
    assert goal_reached(24.0, 24.0, 0.02, 0.02)
    assert not goal_reached(24.0, 24.0, 0.0201, 0.02)   # not close enough
    assert not goal_reached(23.9, 24.0, 0.0, 0.02)       # at the goal before the reference ended
    np.testing.assert_array_equal(
        goal_reached(np.array([23.0, 24.0, 24.0]), 24.0, np.array([0.0, 0.5, 0.01]), 0.02),
        [False, False, True])


REST = dict(goal_tolerance=0.02, rest_speed=0.01, rest_rate=0.05)


def test_at_rest_means_both_rates_strictly_below_their_thresholds():
    assert at_rest(0.0099, -0.0499, 0.01, 0.05)
    assert at_rest(-0.0099, 0.0499, 0.01, 0.05)          # either sign
    assert not at_rest(0.01, 0.0, 0.01, 0.05)            # at the threshold: not below it
    assert not at_rest(0.0, 0.05, 0.01, 0.05)
    np.testing.assert_array_equal(at_rest(np.array([0.0, 0.02, 0.0]), np.array([0.0, 0.0, 0.1]),
                                          0.01, 0.05), [True, False, False])


def test_a_run_is_complete_only_at_rest_at_the_goal():
    assert run_complete(24.0, 24.0, 0.02, 0.0, 0.0, **REST)
    assert not run_complete(24.0, 24.0, 0.0, 0.85, 0.0, **REST)    # at the goal, driving through
    assert not run_complete(24.0, 24.0, 0.0, 0.0, 0.3, **REST)     # at the goal, still turning
    assert not run_complete(24.0, 24.0, 0.0201, 0.0, 0.0, **REST)  # at rest, not close enough
    assert not run_complete(23.9, 24.0, 0.0, 0.0, 0.0, **REST)     # before the reference ended


def _first(mask, t):
    hits = np.flatnonzero(mask)
    return t[hits[0]] if hits.size else None


T = 0.001  # s, the sampling period of the closed-form motions below
GOAL = 5.0


def _braking(stop_past_goal, t):
    """P_c on a line towards GOAL at v0 = 1 m/s from x0, braking at a = 2 m/s^2 so that it stops
    ``stop_past_goal`` beyond the goal (x0 = GOAL + stop_past_goal - v0^2 / 2a), then driven back
    at the same acceleration."""
    v0, a = 1.0, 2.0
    x0 = GOAL + stop_past_goal - v0 ** 2 / (2 * a)
    return x0 + v0 * t - 0.5 * a * t ** 2, v0 - a * t, v0, a, x0


def test_a_robot_braking_to_rest_within_the_tolerance_completes_when_slower_than_rest_speed():
    """It stops 1 cm past the goal. It reaches the goal (2 cm short of it) when
    x0 + v0 t - a t^2 / 2 = GOAL - 0.02, and is at rest from the first sample after
    v0 - a t = rest_speed, t = (v0 - rest_speed) / a = 0.495 s, 25 um short of its stop."""
    t = np.arange(0, 1001) * T
    x, v, v0, a, x0 = _braking(0.01, t)
    distance = np.abs(x - GOAL)
    omega = np.zeros_like(t)
    reached = _first(goal_reached(1.0, 1.0, distance, 0.02), t)
    complete = _first(run_complete(1.0, 1.0, distance, v, omega, **REST), t)
    t_reach = (v0 - np.sqrt(v0 ** 2 - 2 * a * (GOAL - 0.02 - x0))) / a
    assert t_reach <= reached < t_reach + T
    t_rest = (v0 - REST['rest_speed']) / a
    assert t_rest < complete <= t_rest + T


def test_a_robot_that_stops_beyond_the_tolerance_reaches_the_goal_but_never_completes():
    """It stops 5 cm past the goal and comes back through it at speed: the goal is reached, and
    the only steps at rest (|v| < 0.01 m/s: within 25 um of its stop) are 5 cm from it."""
    t = np.arange(0, 2001) * T
    x, v, v0, a, x0 = _braking(0.05, t)
    distance = np.abs(x - GOAL)
    assert _first(goal_reached(1.0, 1.0, distance, 0.02), t) is not None
    assert _first(run_complete(1.0, 1.0, distance, v, np.zeros_like(t), **REST), t) is None


def test_a_robot_turning_on_the_goal_is_at_rest_once_its_rate_has_fallen_below_rest_rate():
    """P_c on the goal, v = 0, omega = 1 - 4 t rad/s: complete from the first sample after
    t = (1 - rest_rate) / 4 = 0.2375 s."""
    t = np.arange(0, 501) * T
    omega = 1.0 - 4.0 * t
    complete = _first(run_complete(1.0, 1.0, np.zeros_like(t), np.zeros_like(t), omega, **REST), t)
    t_rest = (1.0 - REST['rest_rate']) / 4.0
    assert t_rest < complete <= t_rest + T


def test_a_run_fails_after_the_settle_time_or_a_hold_longer_than_it():
    # duration 24 s, held 5 s in all, settle 20 s: the last admissible stamp is 49 s
    assert not run_failed(49.0, 24.0, 5.0, 0.0, 20.0)
    assert run_failed(49.001, 24.0, 5.0, 0.0, 20.0)
    # a hold of exactly the settle time is admissible, one a step longer is not
    assert not run_failed(30.0, 24.0, 20.0, 20.0, 20.0)
    assert run_failed(30.001, 24.0, 20.001, 20.001, 20.0)
    p = ReferenceProgress()
    p.set_held(True)
    for _ in range(20_001):
        p.advance(MS)
    assert p.failed(20.001, 24.0, 20.0) and not ReferenceProgress().failed(20.001, 24.0, 20.0)


def test_rate_resets_are_parsed_and_bad_rates_refused():
    assert parse_rate_reset('corner_rate 0.5') == (True, 0.5)
    assert parse_rate_reset('corner_rate 1') == (True, 1.0)
    assert parse_rate_reset('full_rate') == (True, None)
    assert parse_rate_reset('hold_reference') == (False, None)
    for bad in ('corner_rate', 'corner_rate 0', 'corner_rate 1.5', 'corner_rate -0.5',
                'corner_rate fast', 'corner_rate 0.5 0.5'):
        with pytest.raises(ResetError):
            parse_rate_reset(bad)
        assert bad not in KNOWN_RESETS
    assert 'corner_rate 0.25' in KNOWN_RESETS and 'full_rate' in KNOWN_RESETS
    assert resets_corner_rate(['corner_rate 0.5', 'hold_reference'], None) == 0.5
    assert resets_corner_rate(['corner_rate 0.5', 'full_rate'], None) is None  # the last wins
    assert resets_corner_rate([], 0.3) == 0.3
    assert resets_hold(['corner_rate 0.5'], True) is True   # a rate reset leaves the hold


def test_a_corner_rate_ramps_the_progress_rate_and_the_progress_integrates_it():
    """rate_change 3/s from 1 to 0.5: the ramp lasts 1/6 s and covers (1 + 0.5) / 2 / 6 = 0.125 s
    of progress; each 1 ms step after it covers 0.5 ms."""
    p = ReferenceProgress(rate_change=3.0)
    p.advance(MS)
    assert (p.rate, p.rate_dot, p.progress_ns) == (1.0, 0.0, MS)
    assert p.apply_resets(['corner_rate 0.5'])       # decided at step 1: from step 2 on
    assert p.progress_ns == MS and p.rate == 1.0 and p.rate_dot == -3.0
    p.advance(MS)                                    # rate 1 -> 0.997: 0.9985 ms covered
    assert p.progress_ns == 2 * MS - 1_500 and p.rate == pytest.approx(0.997, abs=1e-12)
    for _ in range(999):                             # 1 s after the reset
        p.advance(MS)
    assert p.rate == 0.5 and p.rate_dot == 0.0
    assert p.progress == pytest.approx(0.001 + 0.125 + 0.5 * (1.0 - 1.0 / 6.0), abs=2e-9)
    assert p.apply_resets(['full_rate']) and p.rate_dot == 3.0
    for _ in range(1000):
        p.advance(MS)
    assert p.rate == 1.0 and p.corner_rate is None
    # the time the reference lost: 2.001 s elapsed in all, the progress 0.001 + 0.125 + 0.41667
    # (slowing) + 0.125 + 0.5 (the ramp back, 1/6 s, then rate 1): the settle deadline moves by it
    assert p.lost_ns * 1e-9 == pytest.approx(2.001 - p.progress, abs=1e-12)
    assert p.lost_ns * 1e-9 == pytest.approx(2.001 - (0.001 + 0.125 + 0.5 * 5 / 6 + 0.125 + 5 / 6),
                                             abs=2e-9)
    assert p.held_ns == 0
    before = p.progress_ns
    p.advance(MS)
    assert p.progress_ns - before == MS              # back at rate 1: the exact step again
    assert not p.apply_resets(['full_rate'])          # nothing changes
