"""What a recording lost, per topic, and why (no rclpy).

A recorder knows of two kinds of loss:

* **reported by DDS** (``lost_dds``): the middleware's sample-lost events (``message_lost`` in
  rclpy): samples the publisher's writer no longer held when this reader asked for them (its
  KEEP_LAST history overwrote them before they were acknowledged);
* **skipped** (``skipped``): gaps in the publication sequence numbers of the messages taken. A
  topic's one writer numbers its samples 1, 2, 3, ...; a sample missing between two taken ones was
  either reported lost (above) or dropped from the *recorder's own* KEEP_LAST history (the
  subscription's ``history_depth``) because the recorder fell further behind than that, which DDS
  does not report. With several writers on a topic, their numbers interleave and no gap can be
  told: ``skipped`` is then None. The first sample's number less one (``before_first``) is what
  the writer had published before this reader received anything (transient local: more than its
  history depth ago).

:class:`LossCount` keeps these counts; :func:`custom_data` is their text in the bag's
``metadata.yaml`` (``custom_data``, a map of strings in rosbag2's version 9), and
:func:`read_custom_data` reads it back.
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from typing import Mapping, Optional

CUSTOM_DATA_KEY = 'wmr_bag.loss'  # metadata.yaml custom_data key: JSON of {topic: counts}


@dataclass
class TopicLoss:
    """One topic's counts (see the module docstring)."""

    depth: int = 0                    # the subscription's KEEP_LAST depth
    taken: int = 0                    # messages taken from the subscription
    unwritten: int = 0                # taken, but not written (the bag had failed)
    lost_dds: int = 0                 # DDS sample-lost events, total
    skipped: Optional[int] = 0        # sequence gaps between taken messages (None: several writers)
    before_first: Optional[int] = None  # the first taken sequence number - 1
    last_sequence: int = 0            # internal: the newest sequence number taken

    def reason(self) -> str:
        """One line: why messages are missing, from what the recorder saw ('' if nothing)."""
        parts = []
        dropped = (self.skipped or 0) - self.lost_dds
        if self.lost_dds:
            parts.append(f'{self.lost_dds} reported lost by DDS (the publisher\'s history '
                         'overwrote them before the recorder acknowledged them)')
        if dropped > 0:
            parts.append(f'{dropped} dropped from the recorder\'s subscription history (depth '
                         f'{self.depth}): it fell further behind than that')
        if self.unwritten:
            parts.append(f'{self.unwritten} received after the bag failed, not written')
        return '; '.join(parts)


class LossCount:
    """Per-topic counts of what was taken and what was missed (see the module docstring)."""

    def __init__(self):
        self.topics: dict[str, TopicLoss] = {}

    def add(self, topic: str, depth: int) -> None:
        self.topics.setdefault(topic, TopicLoss()).depth = int(depth)

    def taken(self, topic: str, sequence: Optional[int]) -> None:
        """A message of ``topic`` was taken, with its publication sequence number (None or <= 0:
        the middleware gives none)."""
        t = self.topics.setdefault(topic, TopicLoss())
        t.taken += 1
        if not sequence or sequence <= 0 or t.skipped is None:
            if not sequence or sequence <= 0:
                t.skipped = None
            return
        if t.last_sequence == 0:
            t.before_first = sequence - 1
        elif sequence <= t.last_sequence:
            t.skipped = None  # a second writer (or a restarted one): gaps cannot be told
            return
        else:
            t.skipped += sequence - t.last_sequence - 1
        t.last_sequence = sequence

    def lost(self, topic: str, count: int) -> None:
        """DDS reported ``count`` more samples of ``topic`` lost."""
        self.topics.setdefault(topic, TopicLoss()).lost_dds += int(count)

    def unwritten(self, topic: str) -> None:
        self.topics.setdefault(topic, TopicLoss()).unwritten += 1

    def table(self, recorded: Mapping[str, int]) -> dict[str, dict]:
        """{topic: {depth, recorded, lost_dds, skipped, before_first, unwritten, reason}}."""
        out = {}
        for name, t in self.topics.items():
            row = asdict(t)
            row.pop('last_sequence')
            row.pop('taken')
            row['recorded'] = int(recorded.get(name, 0))
            row['reason'] = t.reason()
            out[name] = row
        return out


def custom_data(table: Mapping[str, Mapping]) -> dict[str, str]:
    """The bag's ``custom_data`` entries (strings) for a :meth:`LossCount.table`."""
    return {CUSTOM_DATA_KEY: json.dumps(table, sort_keys=True)}


def read_custom_data(info: Mapping) -> Optional[dict[str, dict]]:
    """The loss table of a ``rosbag2_bagfile_information`` mapping, or None without one."""
    data = info.get('custom_data') or {}
    text = data.get(CUSTOM_DATA_KEY) if isinstance(data, Mapping) else None
    if not text:
        return None
    try:
        table = json.loads(text)
    except ValueError:
        return None
    return table if isinstance(table, dict) else None
