"""The monitor's estimate of the time left: until the reference ends, then at most what is left of
the settle time (the run ends once the robot is at rest at the goal)."""
from wmr_tools.monitor_node import time_left


def test_before_the_end_of_the_reference_the_wall_time_to_it():
    assert time_left(10.0, 30.0, 30.0, 2.0) == 'about 10 s left'      # (30 - 10) / 2
    assert time_left(0.0, 200.0, 30.0, 1.0) == 'about 3 min 20 s left'


def test_after_it_at_most_the_rest_of_the_settle_time():
    settling = 'the reference at its end, settling (at most {} left)'
    assert time_left(30.0, 30.0, 30.0, 2.0) == settling.format('15 s')   # 30 / 2
    assert time_left(50.0, 30.0, 30.0, 1.0) == settling.format('10 s')   # 30 + 30 - 50
    assert time_left(70.0, 30.0, 30.0, 1.0) == settling.format('0 s')
