"""``ros2 run wmr_analysis analyze BAG``: the figures of a recorded run, without the graph running.

Prints the metrics table (the keys of the offline runner's ``results.json``), or one JSON object
with ``--json``; ``--plots DIR`` writes the figures. It re-checks the MLF condition at every
recorded switch from the values ``/supervisor/state`` carries, and says so.
"""
from __future__ import annotations

import argparse
import json
import os
import sys

from wmr_bag.errors import BagReadError
from wmr_common.params import SHARED_FILES, ConfigError, load_parameter_files, validate
from wmr_common.shared import SHARED, SHARED_NAMES, Limits, RobotParams, ScenarioParams
from wmr_supervisor.schemes import scheme_file, scheme_names

from .bag_analysis import load_run
from .metrics import compute_metrics
from .report import print_table, write_figures
from wmr_common.params import default_config_dir


def shared_values(config_dir: str) -> dict:
    files = [os.path.join(config_dir, f) for f in SHARED_FILES]
    return validate(SHARED, load_parameter_files(files, 'analyze'), 'analyze', SHARED_NAMES)


def check_mlf(transitions, abs_tol: float, rel_tol: float) -> tuple[bool, str]:
    """Re-check V_end <= V_prev_end + abs_tol + rel_tol |V_prev_end| at every recorded switch."""
    bad = [t for t in transitions if t['v_prev_end'] is not None
           and not t['v_end'] <= t['v_prev_end'] + abs_tol + rel_tol * abs(t['v_prev_end'])]
    flagged = [t for t in transitions if not t['mlf_held']]
    if not transitions:
        return True, 'no switches recorded: the MLF condition was never needed'
    if bad or flagged:
        return False, (f'MLF condition FAILED at {len(bad) + len(flagged)} of {len(transitions)} '
                       'switches: ' + ', '.join(f"t={t['stamp']:.3f}" for t in (bad or flagged)))
    return True, (f'MLF condition verified at all {len(transitions)} switches from the recorded '
                  f'V values (V_end <= V_prev_end + {abs_tol:g} + {rel_tol:g} |V_prev_end|)')


def analyze_bag(bag: str, config_dir: str, trajectory=None, scheme=None, namespace=None):
    values = shared_values(config_dir)
    robot, scenario = RobotParams.from_values(values), ScenarioParams.from_values(values)
    run = load_run(bag, robot.d, trajectory, scheme, namespace)
    run.limits = Limits.from_values(values)  # drawn in the figures
    metrics = compute_metrics(run, scenario)
    return run, metrics


def mlf_tolerances(config_dir: str, scheme: str) -> tuple[float, float]:
    """The MLF tolerances (abs, rel) of the scheme's file; the supervisor's defaults for a
    scheme that has no file in ``config_dir`` (a bag of an automaton given otherwise)."""
    raw = {}
    if scheme in scheme_names(config_dir):
        raw = load_parameter_files([scheme_file(scheme, config_dir)], 'supervisor')
    return float(raw.get('mlf.abs_tolerance', 1e-6)), float(raw.get('mlf.rel_tolerance', 1e-3))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        allow_abbrev=False, prog='analyze', description='The figures of a recorded run.')
    parser.add_argument('bag', help='bag directory (or .mcap file)')
    parser.add_argument('--json', action='store_true', help='print one JSON object')
    parser.add_argument('--plots', metavar='DIR', help='write the PNG figures into DIR')
    parser.add_argument('--trajectory', help='label (default: from scenario.yaml beside the bag)')
    parser.add_argument('--scheme', help='label (default: from scenario.yaml beside the bag)')
    parser.add_argument('--config', default=None, help='config directory (default $WMR_ROOT/config)')
    parser.add_argument('--namespace', help='the graph to read in a bag of several namespaced graphs '
                        '(default: the one the bag holds)')
    args = parser.parse_args(argv)
    config_dir = args.config or default_config_dir()
    try:
        run, metrics = analyze_bag(args.bag, config_dir, args.trajectory, args.scheme, args.namespace)
    except (BagReadError, ConfigError) as exc:
        print(f'analyze: error: {exc}', file=sys.stderr)
        return 2
    held, message = check_mlf(run.transitions, *mlf_tolerances(config_dir, run.scheme))
    metrics['mlf_verified'] = held
    metrics['faults'] = run.faults
    if args.plots:
        write_figures([run], args.plots)
    if args.json:
        print(json.dumps(metrics))
    else:
        print(print_table([metrics]))
        print(message)
        for fault in run.faults[:5]:
            print(f"fault at t={fault['stamp']:.3f}: {fault['message']}")
        if args.plots:
            print(f'figures: {args.plots}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
