"""``ros2 run wmr_analysis compare BAG...``: recorded runs side by side with the paper's figures."""
from __future__ import annotations

import argparse
import sys

from wmr_bag.errors import BagReadError
from wmr_common.params import ConfigError

from .analyze import analyze_bag
from .report import comparison_table, print_table
from .scenario import default_config_dir


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='compare', description=__doc__.split(':', 1)[1].strip())
    parser.add_argument('bags', nargs='+', help='bag directories')
    parser.add_argument('--markdown', action='store_true', help='print a Markdown table')
    parser.add_argument('--config', default=None, help='config directory (default $WMR_ROOT/config)')
    args = parser.parse_args(argv)
    metrics = []
    for bag in args.bags:
        try:
            metrics.append(analyze_bag(bag, args.config or default_config_dir())[1])
        except (BagReadError, ConfigError) as exc:
            print(f'compare: error: {bag}: {exc}', file=sys.stderr)
            return 2
    print(comparison_table(metrics) if args.markdown else print_table(metrics))
    return 0


if __name__ == '__main__':
    sys.exit(main())
