"""The rules of a step (wmr_common.protocol) on hand-derived cases."""
import numpy as np
import pytest

from wmr_common.protocol import (RESETS, ReferenceProgress, ResetError, reference_finished,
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
    assert RESETS == ('hold_reference', 'release_reference')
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
