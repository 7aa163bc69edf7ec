"""The rules of a step (wmr_common.protocol) on hand-derived cases."""
import numpy as np
import pytest

from wmr_common.protocol import (KNOWN_RESETS, RESETS, ReferenceProgress, ResetError,
                                 parse_rate_reset, reference_finished, resets_corner_rate,
                                 resets_hold, run_complete, run_failed)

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


def test_a_run_is_complete_once_finished_and_at_the_goal():
    assert run_complete(24.0, 24.0, 0.02, 0.02)
    assert not run_complete(24.0, 24.0, 0.0201, 0.02)   # not close enough
    assert not run_complete(23.9, 24.0, 0.0, 0.02)       # at the goal before the reference ended
    np.testing.assert_array_equal(
        run_complete(np.array([23.0, 24.0, 24.0]), 24.0, np.array([0.0, 0.5, 0.01]), 0.02),
        [False, False, True])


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
