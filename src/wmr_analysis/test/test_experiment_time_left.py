"""The main job's estimate of the time its remaining graph runs take (experiment.graph_time_left)."""
import pytest

from wmr_analysis.experiment import graph_time_left


def test_a_remaining_run_is_stretched_as_the_done_runs_of_its_trajectory():
    # done: a sparse run simulated 170 s of a 100 s reference, a dense one 36 s of 24 s; together
    # 206 s simulated in 412 s of wall time, 2 s of wall per simulated second.
    done = [('sparse', 100.0, 170.0), ('dense', 24.0, 36.0)]
    remaining = [('dense', 24.0), ('dense', 24.0)]
    assert graph_time_left(remaining, done, 412.0) == pytest.approx(2 * 24.0 * 1.5 * 2.0)


def test_a_trajectory_not_run_yet_is_stretched_as_all_done_runs():
    done = [('sparse', 100.0, 170.0), ('dense', 24.0, 36.0)]
    # 206 s simulated of 124 s of reference in all
    assert graph_time_left([('circle', 10.0)], done, 412.0) == pytest.approx(10.0 * 206 / 124 * 2.0)


def test_runs_that_simulate_their_reference_exactly_cost_the_wall_time_per_second_so_far():
    done = [('dense', 24.0, 24.0), ('dense', 24.0, 24.0)]
    assert graph_time_left([('dense', 24.0), ('sparse', 160.0)], done, 96.0) == pytest.approx(
        (24.0 + 160.0) * 2.0)


def test_nothing_left_takes_no_time():
    assert graph_time_left([], [('dense', 24.0, 30.0)], 40.0) == 0.0
