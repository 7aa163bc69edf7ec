"""Input-output linearising trajectory-tracking controllers (Section 3.3 and 4.0 of the paper).

Both controllers share one pipeline:

1. the outer loop nu = y_r'' + K_d (y_r' - y') + K_p (y_r - y) for the controller's output y;
2. eq. (8): the wheel accelerations U = Phi^-1 (nu - Phi' Theta') that give y'' = nu;
3. the limits (``limits.py``) on the body accelerations (v', omega') = J U;
4. eq. (6): the torques tau = G^-1 (U - F) = M U + C(Theta') of the nominal model (no friction).

Controller 1 (``PositionController``): y = P_c = (x_c, y_c), Phi_1 of eq. (9) (the first two rows
of S with d kept), Phi_1' Theta' = v omega h_perp - d omega^2 h, h = (cos phi, sin phi),
h_perp = (-sin phi, cos phi). det Phi_1 = -2 c^2 b d: it needs d > 0.

Controller 2 (``HeadingController``): y = (eta, phi) with eta' = v, Phi_2 of eq. (11) (constant,
Phi_2' = 0). Its reference comes from the same Cartesian reference: the error of eta is the
distance of the reference point ahead of P_c along the heading, (p_r - p_c) . h, with
eta_r' = p_r' . h and eta_r'' = p_r'' . h; the heading error is wrap(phi_r - phi). While the
reference is held (forward reference velocity zero) it turns on the spot.

Disturbance compensation (an addition to the paper, switchable): the wheel friction is not in the
model the controllers linearise, and with the paper's small yaw inertia (J_c + M_c d^2 =
0.0105 kg m^2) a Coulomb torque of 0.01 N m per wheel opposes a turn on the spot with about
6 rad/s^2 -- twice the angular-acceleration limit, so an uncompensated turn under the limit stalls.
``DisturbanceObserver`` estimates the lumped disturbance as body accelerations from the last
period -- the measured change of (v, omega) minus what the nominal model predicts for the torque
that was applied -- and the controller asks the nominal model for the limited acceleration minus
that estimate. Friction stays unmodelled; the estimate lags one period.

Lyapunov functions (Section 4.1): V_i = e_i^T P_i e_i + V~_i, P_i from ``lyapunov.py``;
V~_1 = 1 - cos(phi - phi_r) (heading, the internal dynamics of Controller 1) and
V~_2 = (x_e^2 + y_e^2) / 2 (Kanayama position error, the internal dynamics of Controller 2).
"""
from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from wmr_common.conventions import Measurement, Reference
from wmr_common.params import BOOL, DOUBLE, DOUBLE_ARRAY, Param
from wmr_common.shared import Limits, RobotParams

from . import core
from .interface import Controller
from .lyapunov import lyapunov_matrix


class DisturbanceObserver:
    """One-period estimate of the body-acceleration disturbance (friction and model error).

    ``update`` takes each step's wheel rates (from /wheel_states) and the torques applied over the
    period that ended then (its effort): residual = (v, omega)' measured over the period minus
    J M^-1 (tau - C(Theta'_prev)); the estimate moves towards it by ``gain`` (1: the last residual).
    The rule is :func:`core.observe`, on the controller's row ``params`` (``core.CP_*``).
    """

    def __init__(self, params: np.ndarray):
        self.params = params
        self.gain = float(params[core.CP_GAIN])
        self.state = np.zeros(core.O_SIZE)

    @property
    def estimate(self) -> tuple[float, float]:
        return float(self.state[core.O_EV]), float(self.state[core.O_EW])

    def update(self, stamp: float, omega_r: float, omega_l: float, applied: tuple[float, float]) -> None:
        core.observe(self.params, self.state, float(stamp), float(omega_r), float(omega_l),
                     float(applied[0]), float(applied[1]))


class VelocityLoop:
    """The inner loop of a kinematic controller (one that commands a twist (v_c, omega_c): the
    Nav2 peer, a kinematic tracking law): (v, omega) follow the command as a first-order system,
    v' = (v_c - v) / T_v, omega' = (omega_c - omega) / T_omega, through :func:`core.body_torques`,
    the last stage every controller kind shares (the limits, eq. (6) of the nominal model, the
    disturbance estimate of its own :class:`DisturbanceObserver` with compensation on); both are
    the compiled :func:`core.velocity_loop`, which a kind's compiled step calls too. Its
    parameters are :data:`VELOCITY_LOOP_SCHEMA`."""

    def __init__(self, robot: RobotParams, limits: Limits, period: float,
                 time_constant: Sequence[float] = (0.05, 0.05), compensation: bool = True,
                 observer_gain: float = 1.0, observer_bandwidth: float = 0.0):
        self.time_constant = (float(time_constant[0]), float(time_constant[1]))
        self.compensation = compensation
        self.params = core.controller_params(robot, limits, period, gain=observer_gain,
                                             compensation=compensation,
                                             bandwidth=observer_bandwidth)
        self.observer = DisturbanceObserver(self.params)

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> 'VelocityLoop':
        """The loop from the validated values of :data:`VELOCITY_LOOP_SCHEMA` and the shared ones."""
        return cls(RobotParams.from_values(values), Limits.from_values(values),
                   values['control_period'], values['inner_loop.time_constant'],
                   values['disturbance_compensation'], values['disturbance_gain'],
                   values['disturbance_bandwidth'])

    def observe(self, stamp: float, omega_r: float, omega_l: float, applied: tuple[float, float]) -> None:
        self.observer.update(stamp, omega_r, omega_l, applied)

    def torques(self, m: Measurement, v_c: float, omega_c: float) -> tuple[float, float]:
        """(tau_r, tau_l) [N m] asking v' = (v_c - v) / T_v and omega' = (omega_c - omega) / T_omega."""
        _, tau_r, tau_l = core.velocity_loop(self.params, self.observer.state, float(m.v),
                                             float(m.omega), float(v_c), float(omega_c),
                                             *self.time_constant, True)
        return tau_r, tau_l

    def lyapunov(self, m: Measurement, v_c: float, omega_c: float) -> float:
        """(T_v e_v)^2 / 2 + (T_omega e_omega)^2 / 2 of the loop's error (v_c - v, omega_c - omega)."""
        return core.velocity_loop(self.params, self.observer.state, float(m.v), float(m.omega),
                                  float(v_c), float(omega_c), *self.time_constant, False)[0]

    def describe(self) -> str:
        return (f'inner loop T={list(self.time_constant)} s, disturbance compensation '
                f'{"on" if self.compensation else "off"}')


DISTURBANCE_BANDWIDTH = Param(
    'disturbance_bandwidth', DOUBLE, 0.0, 'bandwidth of a second-order disturbance observer of the '
    'measured (v, omega), both poles of its error at exp(-bandwidth T) (0: the one-period residual '
    'weighted by disturbance_gain; docs/derivation.md)', 'rad/s', low=0.0)

VELOCITY_LOOP_SCHEMA = (
    Param('inner_loop.time_constant', DOUBLE_ARRAY, [0.05, 0.05], 'time constants T_v, T_omega '
          'of the first-order inner loop on (v, omega)', 's', low=0.0, low_open=True, length=2),
    Param('disturbance_compensation', BOOL, True, 'compensate the disturbance estimated from the '
          'last period (as the paper\'s controllers here)'),
    Param('disturbance_gain', DOUBLE, 1.0, 'weight of the newest residual in the disturbance '
          'estimate', '', low=0.0, low_open=True, high=1.0),
    DISTURBANCE_BANDWIDTH,
)


TRACKING_SCHEMA: tuple[Param, ...] = (
    Param('kp', DOUBLE_ARRAY, [16.0, 16.0], 'proportional gains K_p of the two output channels',
          '1/s^2', low=0.0, low_open=True, length=2),
    Param('kd', DOUBLE_ARRAY, [8.0, 8.0], 'derivative gains K_d of the two output channels',
          '1/s', low=0.0, low_open=True, length=2),
    Param('disturbance_compensation', BOOL, True, 'compensate the disturbance estimated from the '
          'last period (false: the paper\'s controller as printed)'),
    Param('disturbance_gain', DOUBLE, 1.0, 'weight of the newest residual in the disturbance '
          'estimate (1: the last period\'s residual)', '', low=0.0, low_open=True, high=1.0),
    DISTURBANCE_BANDWIDTH,
)


class TrackingController(Controller):
    """Common pipeline of the input-output linearising controllers; subclasses name their compiled
    rules in ``core``: ``_errors(params, m, ref)`` and the compiled step ``compiled(params,
    observer, m, ref, active)`` (V, and the torques when active; ``interface``)."""

    SCHEMA = TRACKING_SCHEMA
    _errors: Any

    def __init__(self, robot: RobotParams, limits: Limits, kp: Sequence[float], kd: Sequence[float],
                 period: float, compensation: bool = True, observer_gain: float = 1.0,
                 observer_bandwidth: float = 0.0):
        self.robot = robot
        self.limits = limits
        self.kp = (float(kp[0]), float(kp[1]))
        self.kd = (float(kd[0]), float(kd[1]))
        self.period = period
        self.p = lyapunov_matrix(self.kp, self.kd)
        self.compensation = compensation
        # the row of the compiled rules (core.CP_*), which the batch kernel reads as it is
        self.params = core.controller_params(robot, limits, period, self.kp, self.kd, self.p,
                                             observer_gain, compensation, observer_bandwidth)
        self.observer = DisturbanceObserver(self.params)

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> 'TrackingController':
        """A controller from the validated values of ``SCHEMA`` plus the shared robot, limits and
        control period (``wmr_common.shared.SHARED``)."""
        return cls(RobotParams.from_values(values), Limits.from_values(values), values['kp'],
                   values['kd'], values['control_period'], values['disturbance_compensation'],
                   values['disturbance_gain'], values['disturbance_bandwidth'])

    @property
    def needs_wheel_states(self) -> bool:  # type: ignore[override]  # the interface's default is a class attribute
        """Whether a step's torques need that step's wheel_states first (the observer's estimate
        enters them only with compensation on)."""
        return self.compensation

    def describe(self) -> str:
        """The gains, for the node's start-up line."""
        return (f'kp={list(self.kp)}, kd={list(self.kd)}, disturbance compensation '
                f'{"on" if self.compensation else "off"}')

    def observe(self, stamp: float, omega_r: float, omega_l: float, applied: tuple[float, float]) -> None:
        """Feed one step's wheel state (rates and the torques applied over the last period)."""
        self.observer.update(stamp, omega_r, omega_l, applied)

    def errors(self, m: Measurement, ref: Reference) -> tuple[float, float, float, float]:
        """e_i = (y_1 - y_1r, y_1' - y_1r', y_2 - y_2r, y_2' - y_2r') of Section 4.1."""
        return self._errors(self.params, core.measurement(m), core.reference(ref))

    def torques(self, m: Measurement, ref: Reference) -> tuple[float, float]:
        """(tau_r, tau_l) [N m] for this step: eqs. (8) and (6) under the limits."""
        _, tau_r, tau_l = self.compiled(self.params, self.observer.state, core.measurement(m),
                                        core.reference(ref), True)
        return tau_r, tau_l

    def lyapunov(self, m: Measurement, ref: Reference) -> float:
        """V_i = e_i^T P_i e_i + V~_i."""
        return self.compiled(self.params, self.observer.state, core.measurement(m),
                             core.reference(ref), False)[0]


class PositionController(TrackingController):
    """Controller 1: output P_c = (x_c, y_c), decoupling matrix Phi_1 (eq. 9)."""

    kind = 'position'
    _errors = staticmethod(core.position_errors)
    compiled = staticmethod(core.position_control)


class HeadingController(TrackingController):
    """Controller 2: output (eta, phi), decoupling matrix Phi_2 (eq. 11)."""

    kind = 'heading'
    _errors = staticmethod(core.heading_errors)
    compiled = staticmethod(core.heading_control)
