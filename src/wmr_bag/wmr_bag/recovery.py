"""Salvaging a bag whose recorder was killed: ``python -m wmr_bag.recovery BROKEN OUTDIR``.

A recorder killed with SIGKILL leaves an ``.mcap`` file without its summary. :func:`recover`
copies every complete chunk of it into a new, finalized bag directory with ``metadata.yaml``;
what was being written at the moment of the kill is lost.

The command: ``BROKEN`` is the ``.mcap`` file left behind (or the bag directory holding it);
``OUTDIR`` is the new bag directory to write (it must not exist, or be empty). Exit status 0 on
success, 1 if the input cannot be salvaged, 2 on bad usage.
"""
from __future__ import annotations

import argparse
import os
import struct
import sys
from dataclasses import dataclass, field

from .definitions import MessageDefinition
from .errors import BagFormatError, BagReadError
from .qos import parse_qos_profiles
from .reader import mcap_path
from .writer import (CHANNEL_QOS_KEY, CHANNEL_TYPE_HASH_KEY, COMPRESSIONS, BagWriter,
                     check_new_bag_directory)

PROG = 'python -m wmr_bag.recovery'


@dataclass
class RecoveryReport:
    """What :func:`recover` kept: ``complete`` is True if the source had its footer (it was not
    truncated); ``stopped`` says where and why reading ended otherwise."""

    source: str
    bag_dir: str
    chunks: int = 0
    counts: dict[str, int] = field(default_factory=dict)
    complete: bool = False
    stopped: str = ''
    bytes_used: int = 0
    bytes_total: int = 0

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())


def recover(src_mcap: str, dst_dir: str, compression: str = 'zstd',
            chunk_size: int = 1024 * 1024) -> RecoveryReport:
    """Copy every complete chunk of ``src_mcap`` into a new bag directory ``dst_dir``.

    The source is read record by record from the start; reading stops at the first record that
    is cut short or fails its CRC (the chunk being written when the recorder was killed). Every
    message of the chunks before it is written, in order, with its log and publish times, to
    ``dst_dir/<name>_0.mcap`` with the source's schemas and channels; the new file is finalized and
    ``metadata.yaml`` written. ``dst_dir`` must not exist or be empty.

    Raises BagReadError if the source is not an MCAP file or ``dst_dir`` cannot be created.
    """
    from mcap.exceptions import EndOfFile, InvalidMagic
    from mcap.records import Channel, Chunk, DataEnd, Footer, Header, Message, Schema
    from mcap.stream_reader import StreamReader, breakup_chunk

    if not os.path.isfile(src_mcap):
        raise BagReadError(f"'{src_mcap}' is not a file")
    try:
        stream = open(src_mcap, 'rb')
    except OSError as exc:
        raise BagReadError(f"cannot open '{src_mcap}': {exc.strerror}") from None
    with stream:
        records = StreamReader(stream, emit_chunks=True, record_size_limit=2**31).records
        try:
            header = next(records)
        except (InvalidMagic, StopIteration):
            raise BagReadError(f"'{src_mcap}' is not an MCAP file (bad magic)") from None
        except Exception as exc:  # noqa: BLE001 - any error of the reader: no readable header
            raise BagReadError(f"'{src_mcap}' has no readable MCAP header ({exc})") from None
        if not isinstance(header, Header):
            raise BagReadError(f"'{src_mcap}' does not start with an MCAP header")
        try:
            check_new_bag_directory(dst_dir)
            writer = BagWriter(dst_dir, compression=compression, chunk_size=chunk_size)
        except (BagFormatError, OSError) as exc:
            raise BagReadError(f'cannot create the recovered bag: {exc}') from None
        report = RecoveryReport(os.path.abspath(src_mcap), writer.path,
                                bytes_total=os.path.getsize(src_mcap))
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}

        def add_channel(channel: Channel) -> None:
            channels[channel.id] = channel
            if writer.has_topic(channel.topic):
                return
            schema = schemas.get(channel.schema_id)
            definition = (MessageDefinition(schema.name, schema.encoding,
                                            schema.data.decode('utf-8', errors='replace'))
                          if schema else MessageDefinition('', 'unknown', ''))
            try:
                profiles = parse_qos_profiles(channel.metadata.get(CHANNEL_QOS_KEY, ''))
            except BagFormatError:
                profiles = []
            writer.add_topic(channel.topic, definition.type_name, definition, profiles,
                             channel.metadata.get(CHANNEL_TYPE_HASH_KEY, ''))

        def take(record) -> None:
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                add_channel(record)
            elif isinstance(record, Message):
                channel = channels.get(record.channel_id)
                if channel is None:
                    return  # a message without its channel cannot be typed
                writer.write(channel.topic, record.data, record.log_time, record.publish_time,
                             record.sequence)

        try:
            while True:
                try:
                    record = next(records)
                except StopIteration:
                    break
                if isinstance(record, Chunk):
                    contents = breakup_chunk(record, validate_crc=True)  # raises if damaged
                    for inner in contents:
                        take(inner)
                    report.chunks += 1
                    report.bytes_used = stream.tell()
                elif isinstance(record, (DataEnd, Footer)):
                    report.complete = True
                    report.bytes_used = stream.tell()
                    break
                else:
                    take(record)
                    report.bytes_used = stream.tell()
        except Exception as exc:  # noqa: BLE001 - any damage ends the salvage at that point
            if isinstance(exc, (EndOfFile, struct.error)):
                why = 'the file ends inside the next record (it was being written)'
            else:
                why = f'{type(exc).__name__}: {exc}'
            report.stopped = f'kept bytes 0-{report.bytes_used} of {report.bytes_total}; {why}'
        summary = writer.close()
    report.counts = {t.name: t.message_count for t in summary.topics}
    return report


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        allow_abbrev=False, prog=PROG,
        description='Copy the complete chunks of a truncated MCAP bag (a recorder '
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
