"""An offline run's figures: the offline runner (``wmr_scenario.offline_runner``) and the figures of
its record (``metrics``).

``ros2 run wmr_analysis offline --trajectory dense --scheme 1`` prints them as JSON.
"""
from __future__ import annotations

import argparse
import json
import sys

from wmr_common.params import ConfigError
from wmr_scenario.offline_runner import OfflineRun, simulate
from wmr_scenario.scenario import ScenarioConfig, load_scenario
from wmr_supervisor.schemes import scheme_path

from .metrics import compute_metrics


def run_metrics(cfg: ScenarioConfig, **kwargs) -> tuple[dict, OfflineRun]:
    run = simulate(cfg, **kwargs)
    return compute_metrics(run.data, cfg.scenario), run


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        allow_abbrev=False, prog='offline',
        description='Run one scenario offline (no ROS) and print its figures as JSON.')
    parser.add_argument('--trajectory', required=True, help='trajectory name (config/trajectory.yaml)')
    parser.add_argument('--scheme', default='1', metavar='NAME',
                        help='the scheme config/supervisor_NAME.yaml: 1 (hybrid, the default), '
                        '2 (Controller 1 only) or another (python -m wmr_supervisor.schemes names)')
    parser.add_argument('--scheme-file', default=None, metavar='PATH',
                        help='instead of --scheme: the automaton file PATH, from anywhere (a '
                        "controller package's scheme)")
    parser.add_argument('--config', default=None, help='config directory (default: $WMR_ROOT/config)')
    parser.add_argument('--params-file', action='append', default=[],
                        help='extra parameter file applied to every node (repeatable)')
    args = parser.parse_args(argv)
    try:
        scheme = args.scheme if args.scheme_file is None else scheme_path(args.scheme_file)
        cfg = load_scenario(args.trajectory, scheme, args.config, args.params_file)
    except ConfigError as exc:
        print(f"offline: error: {exc.reason if exc.parameter == 'scheme' else exc}",
              file=sys.stderr)
        return 2
    metrics, _ = run_metrics(cfg)
    print(json.dumps(metrics, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
