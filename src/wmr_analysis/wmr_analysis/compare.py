"""``ros2 run wmr_analysis compare INPUT...``: runs side by side with the paper's figures.

Each INPUT is a bag directory, an ``.mcap`` file or a ``results.json`` (the offline runner's, or
the experiment's); every row is labelled ``scheme (#i)`` with the number of the input it comes
from, listed under the table. An input that cannot be read is reported and skipped; the exit status
is then 1 (2 if no input could be read).
"""
from __future__ import annotations

import argparse
import json
import os
import sys

from wmr_bag.errors import BagReadError
from wmr_common.params import ConfigError

from .analyze import analyze_bag
from .metrics import METRIC_KEYS
from .report import comparison_table, print_table
from wmr_common.params import default_config_dir


class InputError(ValueError):
    """An input that is not a run this command can read."""


def results_rows(path: str) -> list[dict]:
    """The runs of a ``results.json`` (``{"runs": [...]}``), each checked for the figures' keys."""
    try:
        with open(path, encoding='utf-8') as f:
            document = json.load(f)
    except OSError as exc:
        raise InputError(f'cannot read it: {exc.strerror}') from None
    except json.JSONDecodeError as exc:
        raise InputError(f'not valid JSON ({exc})') from None
    runs = document.get('runs') if isinstance(document, dict) else None
    if not isinstance(runs, list) or not runs:
        raise InputError('not a results.json: it has no "runs" list')
    needed = ('trajectory', 'scheme', *METRIC_KEYS)
    for i, run in enumerate(runs):
        missing = [k for k in needed if not isinstance(run, dict) or k not in run]
        if missing:
            raise InputError(f'run {i} has no {", ".join(missing)}')
    return [dict(run, scheme=str(run['scheme'])) for run in runs]


def rows_of(path: str, config_dir: str, trajectory=None, scheme=None) -> list[dict]:
    """The figures of one input (see the module docstring)."""
    if os.path.isfile(path) and path.endswith('.json'):
        return results_rows(path)
    try:
        return [analyze_bag(path, config_dir, trajectory, scheme)[1]]
    except (BagReadError, ConfigError) as exc:
        raise InputError(str(exc)) from None


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        allow_abbrev=False, prog='compare',
        description=__doc__.split('\n\n')[0].split(':', 1)[1].strip())
    parser.add_argument('inputs', nargs='+', metavar='INPUT',
                        help='a bag directory, an .mcap file or a results.json')
    parser.add_argument('--markdown', action='store_true', help='print a Markdown table')
    parser.add_argument('--trajectory', help='label of the bags without scenario.yaml beside them '
                        '(default: from scenario.yaml)')
    parser.add_argument('--scheme', help='label of the bags without scenario.yaml beside them')
    parser.add_argument('--config', default=None, help='config directory (default $WMR_ROOT/config)')
    args = parser.parse_args(argv)
    config_dir = args.config or default_config_dir()
    metrics, legend, failed = [], [], 0
    for i, path in enumerate(args.inputs, 1):
        try:
            rows = rows_of(path, config_dir, args.trajectory, args.scheme)
        except InputError as exc:
            print(f'compare: error: {path}: {exc} (skipped)', file=sys.stderr)
            failed += 1
            continue
        metrics += [dict(m, variant=f'#{i}') for m in rows]
        legend.append(f'#{i}: {path}')
    if metrics:
        print(comparison_table(metrics) if args.markdown else print_table(metrics))
        print()
        print('\n'.join(('- ' if args.markdown else '') + line for line in legend))
    if failed:
        print(f'compare: {failed} of {len(args.inputs)} inputs could not be read', file=sys.stderr)
        return 2 if not metrics else 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
