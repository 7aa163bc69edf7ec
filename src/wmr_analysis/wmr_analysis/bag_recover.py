"""Salvage a bag whose recorder was killed: ``python -m wmr_analysis.bag_recover BROKEN OUTDIR``.

``BROKEN`` is the ``.mcap`` file left behind (or the bag directory holding it); ``OUTDIR`` is the
new bag directory to write (it must not exist, or be empty). Every complete chunk is copied into a
finalized MCAP with its summary and a ``metadata.yaml``; what was being written at the moment of
the kill is lost. Exit status 0 on success, 1 if the input cannot be salvaged, 2 on bad usage.
"""
from __future__ import annotations

import argparse
import os
import sys

from .bag_format import COMPRESSIONS
from .bag_reader import BagReadError, mcap_path, recover

PROG = 'python -m wmr_analysis.bag_recover'


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG, description='Copy the complete chunks of a truncated MCAP bag (a recorder '
        'killed with SIGKILL leaves no summary) into a new, finalized rosbag2 bag directory.')
    parser.add_argument('source', help='the truncated .mcap file, or the bag directory holding it')
    parser.add_argument('output', help='the bag directory to create (must not exist, or be empty)')
    parser.add_argument('--compression', choices=COMPRESSIONS, default='zstd',
                        help='chunk compression of the new file (default: zstd)')
    parser.add_argument('--chunk-size', type=int, default=1024 * 1024, metavar='BYTES',
                        help='chunk size of the new file (default: 1048576)')
    return parser


def main(argv=None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.chunk_size <= 0:
        parser.error('--chunk-size must be a positive number of bytes')
    try:
        source = mcap_path(args.source) if os.path.isdir(args.source) else args.source
        report = recover(source, args.output, compression=args.compression,
                         chunk_size=args.chunk_size)
    except BagReadError as exc:
        print(f'{PROG}: error: {exc}', file=sys.stderr)
        return 1
    except OSError as exc:
        print(f'{PROG}: error: {exc.strerror or exc}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f'{PROG}: interrupted', file=sys.stderr)
        return 130
    state = ('the source was complete (it had its footer)' if report.complete
             else f'the source was truncated; {report.stopped}')
    print(f'recovered {report.message_count} messages from {report.chunks} complete chunks of '
          f"'{report.source}' into '{report.bag_dir}'")
    print(f'  {state}')
    for topic, count in report.counts.items():
        print(f'  {topic}: {count} messages')
    return 0


if __name__ == '__main__':
    sys.exit(main())
