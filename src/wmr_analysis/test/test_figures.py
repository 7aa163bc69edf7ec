"""The figures draw what they say: the limit lines at the configured values, the quantities against
time as hand-computed here, and the switch legend only when a switch happened (the matplotlib
Figure and Axes objects are inspected, not pixels)."""
import math

import numpy as np
import pytest

from wmr_analysis import report
from wmr_analysis.metrics import RunData
from wmr_common.shared import Limits

PERIOD = 0.01
ALPHA = 1.2       # rad/s^2: omega is a ramp, so d omega/dt is this constant
SPEED = 0.5       # m/s, constant


def make_run(transitions=(), limits=None, torque_bound=None, ref_yaw=None, scheme='1'):
    n = 201
    t = np.arange(n) * PERIOD
    omega = ALPHA * t
    yaw = 0.5 * ALPHA * t ** 2
    x = np.linspace(0.0, 1.0, n)
    y = np.zeros(n)
    modes = ['track'] * n
    return RunData(
        trajectory='hand', scheme=scheme, period=PERIOD, d=0.01, t=t, x=x, y=y, yaw=yaw,
        v=np.full(n, SPEED), omega=omega, ref=np.column_stack([x, y]), progress=t, mode=modes,
        lyapunov={'track': np.exp(-t), 'turn': np.exp(-2 * t)},
        tau=np.column_stack([np.full(n, 0.1), np.full(n, -0.1)]), transitions=list(transitions),
        path=np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]), corners=[(1.0, 0.0)], goal=(1.0, 1.0),
        length=2.0, duration=2.0, ref_yaw=ref_yaw, limits=limits, torque_bound=torque_bound)


def horizontal_lines(ax) -> list[float]:
    """The y of every axhline of ``ax`` (x data [0, 1] in axes coordinates, constant y)."""
    found = []
    for line in ax.get_lines():
        xs, ys = list(line.get_xdata()), list(line.get_ydata())
        if xs == [0, 1] and len(ys) == 2 and ys[0] == ys[1]:
            found.append(float(ys[0]))
    return sorted(found)


def vertical_lines(ax) -> list[float]:
    found = []
    for line in ax.get_lines():
        xs, ys = list(line.get_xdata()), list(line.get_ydata())
        if ys == [0, 1] and len(xs) == 2 and xs[0] == xs[1]:
            found.append(float(xs[0]))
    return sorted(found)


def texts(fig) -> list[str]:
    """Every title, suptitle and legend entry of ``fig``."""
    out = [fig.get_suptitle()]
    for ax in fig.axes:
        out.append(ax.get_title())
        if ax.get_legend() is not None:
            out += [t.get_text() for t in ax.get_legend().get_texts()]
    for legend in fig.legends:
        out += [t.get_text() for t in legend.get_texts()]
    return out


@pytest.fixture(autouse=True)
def close_figures():
    yield
    report._plt().close('all')


LIMITS = Limits(max_speed=0.7, max_lateral_accel=2.5, max_angular_accel=1.5)


def test_motion_figure_draws_each_limit_at_its_configured_value():
    fig = report.figure_motion(make_run(limits=LIMITS))
    speed, omega, lateral, angular = fig.axes
    assert horizontal_lines(speed) == [-0.7, 0.7]
    assert horizontal_lines(omega) == []  # omega has no limit of its own
    assert horizontal_lines(lateral) == [-2.5, 2.5]
    assert horizontal_lines(angular) == [-1.5, 1.5]


def test_motion_figure_plots_the_hand_computed_quantities():
    fig = report.figure_motion(make_run(limits=LIMITS))
    speed, omega, lateral, angular = fig.axes
    t = np.arange(201) * PERIOD
    curve = {ax: ax.get_lines()[0] for ax in fig.axes}  # the first line of each: the data
    np.testing.assert_allclose(curve[speed].get_ydata(), SPEED)
    np.testing.assert_allclose(curve[omega].get_ydata(), ALPHA * t)
    np.testing.assert_allclose(curve[lateral].get_ydata(), SPEED * ALPHA * t)
    # d omega/dt of a ramp: the slope, at the end of each period
    np.testing.assert_allclose(curve[angular].get_xdata(), t[1:])
    np.testing.assert_allclose(curve[angular].get_ydata(), ALPHA, rtol=1e-9)


def test_motion_figure_without_limits_says_so_and_draws_none():
    fig = report.figure_motion(make_run(limits=None))
    assert all(horizontal_lines(ax) == [] for ax in fig.axes)
    assert 'limits not known' in fig.get_suptitle()


def test_no_switch_legend_or_note_without_switches():
    run = make_run(limits=LIMITS)
    for fig in (report.figure_tracking([run]), report.figure_errors([run]),
                report.figure_motion(run), report.figure_heading(run), report.figure_torques(run)):
        joined = ' | '.join(texts(fig))
        assert 'switch' not in joined, joined
        assert all(vertical_lines(ax) == [] for ax in fig.axes)


def test_switches_are_marked_and_named_when_there_are_some():
    tr = {'stamp': 0.5, 'from': 'track', 'to': 'turn', 'mlf_held': True}
    run = make_run(transitions=[tr], limits=LIMITS)
    errors = report.figure_errors([run])
    assert errors.axes[1].get_title().endswith('(grey: switches)')
    assert vertical_lines(errors.axes[1]) == [0.5]
    tracking = report.figure_tracking([run])
    assert 'switches' in texts(tracking)
    motion = report.figure_motion(run)
    assert all(vertical_lines(ax) == [0.5] for ax in motion.axes)


def test_path_error_panel_has_a_title():
    fig = report.figure_errors([make_run()])
    assert 'distance of P_c from the reference path' in fig.axes[0].get_title()


def test_tracking_legend_is_outside_both_panels():
    fig = report.figure_tracking([make_run(), make_run(scheme='2')])
    assert all(ax.get_legend() is None for ax in fig.axes)
    assert len(fig.legends) == 1
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels[0] == 'reference' and len(labels) == 3


def test_torque_bound_drawn_when_configured_and_named_when_not():
    bounded = report.figure_torques(make_run(torque_bound=0.4))
    assert horizontal_lines(bounded.axes[0]) == [-0.4, 0.4]
    assert '0.4 N m' in bounded.axes[0].get_title()
    free = report.figure_torques(make_run(torque_bound=None))
    assert horizontal_lines(free.axes[0]) == []
    assert 'no torque bound configured' in free.axes[0].get_title()


def test_heading_error_is_wrapped_to_half_a_turn():
    run = make_run(ref_yaw=None)
    run.yaw = np.full(len(run.t), 3.1)
    run.ref_yaw = np.full(len(run.t), -3.1)
    fig = report.figure_heading(run)
    error = fig.axes[1].get_lines()[0].get_ydata()
    # 3.1 - (-3.1) = 6.2 rad, which is 6.2 - 2 pi = -0.0832 rad the short way round
    np.testing.assert_allclose(error, math.degrees(6.2 - 2 * math.pi), rtol=1e-12)


def test_heading_without_reference_heading_says_so():
    fig = report.figure_heading(make_run(ref_yaw=None))
    assert 'reference heading not known' in fig.axes[1].get_title()


def test_write_figures_writes_the_new_figures(tmp_path):
    names = report.write_figures([make_run(limits=LIMITS)], str(tmp_path))
    for name in ('motion_hand_scheme1.png', 'heading_hand_scheme1.png', 'torques_hand_scheme1.png'):
        assert name in names
        assert (tmp_path / name).stat().st_size > 1000


def test_modes_with_the_same_lyapunov_function_are_one_curve_named_for_each():
    """Scheme 3's track, approach and leave run the same controller: their V_i are equal at every
    step, so the figure draws one curve labelled with all three (not three curves over each other),
    and V.turn apart in another line style."""
    run = make_run()
    same = np.exp(-run.t)
    run.lyapunov = {'track': same, 'approach': same.copy(), 'turn': np.exp(-2 * run.t),
                    'leave': same.copy()}
    ax = report.figure_errors([run]).axes[1]
    labels = [line.get_label() for line in ax.get_lines() if not line.get_label().startswith('_')]
    assert labels == ['V.track = V.approach = V.leave (identical)', 'V.turn']
    lines = {line.get_label(): line for line in ax.get_lines()}
    assert lines[labels[0]].get_linestyle() != lines['V.turn'].get_linestyle()
    assert lines[labels[0]].get_zorder() > lines['V.turn'].get_zorder()
    assert list(lines['V.turn'].get_ydata()) == list(np.exp(-2 * run.t))
