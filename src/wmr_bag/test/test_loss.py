"""The loss counts of a recording (:mod:`wmr_bag.loss`), on sequences written out by hand."""
from wmr_bag.loss import CUSTOM_DATA_KEY, LossCount, custom_data, read_custom_data


def counted(sequences, lost=0, depth=1000):
    count = LossCount()
    count.add('/odom', depth)
    for n in sequences:
        count.taken('/odom', n)
    if lost:
        count.lost('/odom', lost)
    return count.table({'/odom': len(sequences)})['/odom']


def test_an_unbroken_sequence_misses_nothing():
    assert counted([1, 2, 3, 4]) == {'depth': 1000, 'recorded': 4, 'lost_dds': 0, 'skipped': 0,
                                     'before_first': 0, 'unwritten': 0, 'reason': ''}


def test_gaps_are_split_into_what_dds_reported_and_what_the_history_dropped():
    row = counted([1, 2, 6, 7, 20], lost=3, depth=5)      # 3 + 12 missing
    assert row['skipped'] == 15 and row['lost_dds'] == 3
    assert row['reason'] == ("3 reported lost by DDS (the publisher's history overwrote them "
                             "before the recorder acknowledged them); 12 dropped from the "
                             "recorder's subscription history (depth 5): it fell further behind "
                             'than that')


def test_a_late_first_message_and_a_second_writer():
    assert counted([41, 42])['before_first'] == 40
    row = counted([1, 2, 1, 3])                             # a second writer's numbering
    assert row['skipped'] is None and row['recorded'] == 4
    assert counted([None, None])['skipped'] is None         # no numbers from the middleware


def test_custom_data_reads_back():
    count = LossCount()
    count.add('/clock', 1000)
    table = count.table({'/clock': 0})
    data = custom_data(table)
    assert list(data) == [CUSTOM_DATA_KEY] and isinstance(data[CUSTOM_DATA_KEY], str)
    assert read_custom_data({'custom_data': data}) == table
    assert read_custom_data({'custom_data': None}) is None
