"""The paper's comparison offline, against the claims it must reproduce and the stated limits
(not against recorded outputs of this code)."""
import math
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from wmr_analysis.offline import run_metrics
from wmr_scenario.scenario import load_scenario
from wmr_common.shared import Limits

LIMIT_MARGIN = 1.02  # measured maxima may exceed a limit by at most 2 %


@pytest.fixture(scope='module')
def results():
    """The four runs of the paper's comparison, two at a time (one per core)."""
    keys = [(trajectory, scheme) for trajectory in ('sparse', 'dense') for scheme in ('1', '2')]
    cfgs = [load_scenario(*key) for key in keys]
    with ProcessPoolExecutor(max_workers=2) as pool:
        runs = list(pool.map(run_metrics, cfgs))
    return {key: (cfg, metrics, run) for key, cfg, (metrics, run) in zip(keys, cfgs, runs)}


@pytest.mark.parametrize('trajectory', ['sparse', 'dense'])
def test_hybrid_scheme_cuts_the_worst_corner_overshoot_to_a_third(results, trajectory):
    hybrid = results[trajectory, '1'][1]['max_corner_overshoot_m']
    single = results[trajectory, '2'][1]['max_corner_overshoot_m']
    assert hybrid <= single / 3.0, (hybrid, single)


@pytest.mark.parametrize('key', [('sparse', '1'), ('sparse', '2'), ('dense', '1'), ('dense', '2')])
def test_every_run_completes_within_the_limits(results, key):
    cfg, metrics, _ = results[key]
    limits = cfg.limits
    assert metrics['completed']
    assert metrics['max_speed_mps'] <= limits.max_speed * LIMIT_MARGIN
    assert metrics['max_lateral_accel_mps2'] <= limits.max_lateral_accel * LIMIT_MARGIN
    assert metrics['max_angular_accel_radps2'] <= limits.max_angular_accel * LIMIT_MARGIN
    assert limits == Limits(1.0, 3.0, 3.0)  # the paper's limits, for both schemes alike


@pytest.mark.parametrize('trajectory', ['sparse', 'dense'])
def test_hybrid_switches_at_every_corner_and_back_and_the_mlf_condition_holds(results, trajectory):
    cfg, metrics, run = results[trajectory, '1']
    corners = cfg.trajectory.corners()
    transitions = run.data.transitions
    assert len(transitions) == 2 * len(corners)
    assert [t['target'] for t in transitions] == ['turn', 'track'] * len(corners)
    assert all(t['mlf_held'] for t in transitions)
    tol_abs, tol_rel = cfg.mlf_tolerances
    for t in transitions:  # the values the MLF condition compared, re-checked here
        if t['v_prev_end'] is not None:
            assert t['v_end'] <= t['v_prev_end'] + tol_abs + tol_rel * abs(t['v_prev_end'])
    assert metrics['mlf_condition_held']


@pytest.mark.parametrize('trajectory', ['sparse', 'dense'])
def test_controller_1_alone_never_switches(results, trajectory):
    assert results[trajectory, '2'][1]['switch_count'] == 0


@pytest.mark.parametrize('trajectory,length', [('sparse', 160.0), ('dense', 24.0)])
def test_average_speed_is_path_length_over_completion_time(results, trajectory, length):
    for scheme in ('1', '2'):
        m = results[trajectory, scheme][1]
        assert math.isclose(m['average_speed_mps'], length / m['completion_time_s'], rel_tol=1e-12)
        # the reference itself takes length / 1 m/s; nothing can finish earlier at 1 m/s
        assert m['completion_time_s'] >= length - 1e-9


def test_a_turn_on_the_spot_under_3_rad_s2_takes_at_least_the_bang_bang_time(results):
    # 90 degrees under |omega'| <= 3 rad/s^2 needs 2 sqrt((pi/2)/3) = 1.447 s at least
    bound = 2.0 * math.sqrt((math.pi / 2.0) / 3.0)
    for trajectory in ('sparse', 'dense'):
        transitions = results[trajectory, '1'][2].data.transitions
        for into, out in zip(transitions[0::2], transitions[1::2]):
            assert out['stamp'] - into['stamp'] >= bound


@pytest.mark.parametrize('key', [('sparse', '1'), ('sparse', '2'), ('dense', '1'), ('dense', '2')])
def test_a_run_ends_at_rest_at_the_goal_and_no_step_before_was(results, key):
    """The offline runner stops at the completion: its last step has P_c within the tolerance,
    |v| and |omega| below the rest thresholds; every earlier step after the reference ended with
    P_c within the tolerance was still moving (checked here on the record, not by the protocol's
    function). The goal is reached no later than that, and the average speed to it is the path
    length over its time."""
    cfg, m, run = results[key]
    sc, d = cfg.scenario, run.data
    pc = d.pc
    near = (np.hypot(pc[:, 0] - d.goal[0], pc[:, 1] - d.goal[1]) <= sc.goal_tolerance) \
        & (d.progress >= d.duration - 1e-9)
    still = (np.abs(d.v) < sc.rest_speed) & (np.abs(d.omega) < sc.rest_rate)
    assert m['completion_time_s'] == d.t[-1] and near[-1] and still[-1]
    assert not np.any(near[:-1] & still[:-1])
    assert m['goal_reached_time_s'] == d.t[np.flatnonzero(near)[0]] <= m['completion_time_s']
    assert math.isclose(m['goal_reached_average_speed_mps'],
                        d.length / m['goal_reached_time_s'], rel_tol=1e-12)
    assert m['goal_overshoot_m'] >= 0.0
