"""Scheme 3's one parameter, the corner rate, trades corner overshoot for time (offline runner, a
short polyline with one left and one right corner).

The physics (docs/results.md, "Scheme 3"): at corner rate r the robot turns over 2 h = 1.447 s at
about r m/s, so its path leaves the corner by about 0.18 r m (the arc of the bang-bang turn) and
the reference loses about 2 h (1 - r) s per corner. A lower rate must therefore give a smaller
overshoot and a later arrival, and every limit must hold within 2 % at either rate.
"""
from __future__ import annotations

from pathlib import Path

import yaml

from wmr_analysis.offline import run_metrics
from wmr_scenario.scenario import load_scenario

CONFIG = Path(__file__).resolve().parents[3] / 'config'
WAYPOINTS = [0.0, 0.0, 3.0, 0.0, 3.0, 3.0, 6.0, 3.0]


def run(tmp_path: Path, rate: float) -> dict:
    extra = tmp_path / f'rate_{rate}.yaml'
    extra.write_text(yaml.safe_dump({
        'trajectory_generator': {'ros__parameters': {'polyline': {'waypoints': WAYPOINTS}}},
        '/**/supervisor': {'ros__parameters': {'automaton': {'edge': {'slow': {
            'reset': [f'corner_rate {rate}']}}}}}}))
    metrics, _ = run_metrics(load_scenario('polyline', '3', str(CONFIG), [str(extra)]))
    return metrics


def test_a_lower_corner_rate_overshoots_less_and_takes_longer(tmp_path):
    slow, fast = run(tmp_path, 0.3), run(tmp_path, 0.9)
    for m in (slow, fast):
        assert m['completed'] and m['mlf_condition_held'] and m['switch_count'] == 8
        assert m['max_speed_mps'] <= 1.02 and m['max_lateral_accel_mps2'] <= 3.06
        assert m['max_angular_accel_radps2'] <= 3.06
    assert slow['max_corner_overshoot_m'] < fast['max_corner_overshoot_m']
    assert slow['completion_time_s'] > fast['completion_time_s']
    # each within the bang-bang arc at its speed (0.181 r m) plus 2 cm
    assert fast['max_corner_overshoot_m'] <= 0.181 * 0.9 + 0.02
    assert slow['max_corner_overshoot_m'] <= 0.181 * 0.3 + 0.02
    # the time the reference loses per corner, by hand: the window (2 h at rate r for 2 h r of
    # progress), the approach (it begins 0.2 s of progress before the window: the ramp from 1 to
    # r at 3/s, then rate r) and the ramp back to 1 after the window
    def lost(r):
        ramp = (1.0 - r) / 3.0
        covered = 0.5 * (1.0 + r) * ramp
        approach = ramp + (0.2 - covered) / r - 0.2
        return 2 * 0.72360 * (1.0 - r) + approach + (ramp - covered)

    # ... which is when the robot reaches the goal (with the reference); the arrival at rest
    # comes after it (the robot brakes from the reference's full speed at the goal)
    difference = slow['goal_reached_time_s'] - fast['goal_reached_time_s']
    assert abs(difference - 2 * (lost(0.3) - lost(0.9))) < 0.02
