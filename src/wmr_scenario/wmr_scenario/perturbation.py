"""What a perturbed run changes: the plant's parameters, its start, what the controllers measure and
the torque the wheels get (no rclpy).

A :class:`Perturbation` acts on the *plant* only: the controllers, the supervisor's Lyapunov
copies and the trajectory keep the nominal model of ``config/``. The plant of a perturbed run

* has the robot mass M_c, the yaw inertia J_c, the wheel radius r and the half track b of the
  nominal robot multiplied by ``mass_scale``, ``inertia_scale``, ``wheel_radius_scale`` and
  ``track_width_scale``, and the Coulomb and viscous wheel friction multiplied by
  ``coulomb_scale`` and ``viscous_scale``;
* starts at the configured initial pose of P_o plus (``initial_x``, ``initial_y``,
  ``initial_yaw``), at rest;
* applies to both wheels over step k the command of step k - ``torque_delay`` (zero before the
  first command), each wheel's torque clipped to [-``torque_bound``, ``torque_bound``] N m; the
  effort it reports on /wheel_states (what the controllers' disturbance observers read) is the
  torque it applied;
* reports its true state, to which :class:`MeasurementNoise` adds zero-mean Gaussian noise with
  standard deviations ``noise_position`` (x and y of /odom), ``noise_heading`` (its yaw),
  ``noise_speed`` (v), ``noise_yaw_rate`` (omega) and ``noise_wheel_rate`` (each wheel rate of
  /wheel_states), independent at every step. The controllers and the supervisor see the noisy
  numbers; the run's record and its figures are the true state.

The noise of a run is drawn from its own ``numpy.random.Generator`` seeded with ``noise_key`` (the
study's seed and the sample's index, ``wmr_robustness.study``), in blocks of
:data:`NOISE_BLOCK` steps, so the scalar offline runner and the batch runner draw the same numbers.

The default Perturbation is the nominal plant: a run with it gives the same numbers, bit for bit,
as a run without one.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from wmr_common.shared import RobotParams
from wmr_dynamics_sim.model import Friction

# Order of the noise channels: x, y, yaw of /odom, v, omega of /odom, the two wheel rates.
NOISE_CHANNELS = ('x', 'y', 'yaw', 'v', 'omega', 'omega_r', 'omega_l')
NOISE_BLOCK = 1024  # steps of noise drawn at a time from a run's generator

FIELDS = ('mass_scale', 'inertia_scale', 'coulomb_scale', 'viscous_scale', 'wheel_radius_scale',
          'track_width_scale', 'initial_x', 'initial_y', 'initial_yaw', 'noise_position',
          'noise_heading', 'noise_speed', 'noise_yaw_rate', 'noise_wheel_rate', 'torque_delay',
          'torque_bound')


@dataclass(frozen=True)
class Perturbation:
    """The plant's deviation from the nominal model for one run (see the module docstring)."""

    mass_scale: float = 1.0
    inertia_scale: float = 1.0
    coulomb_scale: float = 1.0
    viscous_scale: float = 1.0
    wheel_radius_scale: float = 1.0
    track_width_scale: float = 1.0
    initial_x: float = 0.0          # m
    initial_y: float = 0.0          # m
    initial_yaw: float = 0.0        # rad
    noise_position: float = 0.0     # m
    noise_heading: float = 0.0      # rad
    noise_speed: float = 0.0        # m/s
    noise_yaw_rate: float = 0.0     # rad/s
    noise_wheel_rate: float = 0.0   # rad/s
    torque_delay: int = 0           # steps
    torque_bound: float = math.inf  # N m per wheel
    noise_key: tuple = ()           # seeds the noise generator (study seed, sample index)

    def __post_init__(self):
        for name in FIELDS:
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or math.isnan(value):
                raise ValueError(f'perturbation {name} must be a number (got {value!r})')
        for name in FIELDS[:6]:
            if not (getattr(self, name) > 0.0 or (name in ('coulomb_scale', 'viscous_scale')
                                                  and getattr(self, name) == 0.0)):
                raise ValueError(f'perturbation {name} must be > 0 (got {getattr(self, name)!r})')
        for name in self.noise_sigma_names:
            if not getattr(self, name) >= 0.0:
                raise ValueError(f'perturbation {name} must be >= 0 (got {getattr(self, name)!r})')
        if int(self.torque_delay) != self.torque_delay or self.torque_delay < 0:
            raise ValueError(f'perturbation torque_delay must be a whole number of steps >= 0 '
                             f'(got {self.torque_delay!r})')
        if not self.torque_bound > 0.0:
            raise ValueError(f'perturbation torque_bound must be > 0 (got {self.torque_bound!r})')

    noise_sigma_names = ('noise_position', 'noise_heading', 'noise_speed', 'noise_yaw_rate',
                         'noise_wheel_rate')

    def values(self) -> dict:
        """The perturbation's figures by field name (without ``noise_key``)."""
        return {name: getattr(self, name) for name in FIELDS}

    def replace(self, **changes) -> 'Perturbation':
        return dataclasses.replace(self, **changes)

    def plant_robot(self, robot: RobotParams) -> RobotParams:
        """The plant's robot: the nominal ``robot`` with its mass, yaw inertia, wheel radius and
        half track scaled."""
        return dataclasses.replace(robot, mass=robot.mass * self.mass_scale,
                                   inertia=robot.inertia * self.inertia_scale,
                                   r=robot.r * self.wheel_radius_scale,
                                   b=robot.b * self.track_width_scale)

    def plant_friction(self, friction: Friction) -> Friction:
        """The plant's wheel friction: the nominal one with its two coefficients scaled."""
        return dataclasses.replace(friction, coulomb=friction.coulomb * self.coulomb_scale,
                                   viscous=friction.viscous * self.viscous_scale)

    def initial_state(self, nominal: np.ndarray) -> np.ndarray:
        """The plant's initial state: the nominal pose of P_o offset, at rest."""
        state = np.array(nominal, dtype=float)
        state[0] += self.initial_x
        state[1] += self.initial_y
        state[2] += self.initial_yaw
        return state

    @property
    def noise_sigma(self) -> tuple[float, ...]:
        """Standard deviation of each channel of :data:`NOISE_CHANNELS`."""
        p, h = self.noise_position, self.noise_heading
        return (p, p, h, self.noise_speed, self.noise_yaw_rate, self.noise_wheel_rate,
                self.noise_wheel_rate)

    @property
    def noisy(self) -> bool:
        return any(s > 0.0 for s in self.noise_sigma)


NOMINAL = Perturbation()


def noise_generator(key: tuple) -> np.random.Generator:
    """The generator of a run's measurement noise, from its ``noise_key`` (a tuple of integers
    >= 0): PCG64 seeded by ``SeedSequence(key)``; the same key gives the same noise anywhere."""
    return np.random.default_rng(np.random.SeedSequence([int(k) for k in key]))


class MeasurementNoise:
    """The measurement noise of one run, one step at a time: :meth:`next` returns the values to add
    to the channels :data:`NOISE_CHANNELS` at this step. Standard normal numbers are drawn in blocks
    of :data:`NOISE_BLOCK` steps x 7 channels (row-major) and scaled by the channel's standard
    deviation."""

    def __init__(self, perturbation: Perturbation):
        self._rng = noise_generator(perturbation.noise_key)
        self._sigma = np.array(perturbation.noise_sigma, dtype=float)
        self._block: np.ndarray | None = None
        self._row = NOISE_BLOCK

    def block(self) -> np.ndarray:
        """The next block of noise, (NOISE_BLOCK, 7)."""
        return self._sigma * self._rng.standard_normal((NOISE_BLOCK, len(NOISE_CHANNELS)))

    def next(self) -> tuple[float, ...]:
        if self._row == NOISE_BLOCK:
            self._block = self.block()
            self._row = 0
        assert self._block is not None  # drawn on the first call (_row starts at NOISE_BLOCK)
        row = self._block[self._row]
        self._row += 1
        return tuple(float(v) for v in row)


class TorqueChannel:
    """What the wheels get of the commands: the command of ``delay`` steps earlier (zero before
    the first), each wheel clipped to +-``bound`` N m."""

    def __init__(self, delay: int = 0, bound: float = math.inf):
        self.delay = int(delay)
        self.bound = float(bound)
        self._queue = [(0.0, 0.0)] * self.delay

    def apply(self, tau: tuple[float, float]) -> tuple[float, float]:
        """The torque applied over this step when ``tau`` is this step's command."""
        if self.delay:
            self._queue.append(tau)
            tau = self._queue.pop(0)
        bound = self.bound
        if bound == math.inf:
            return tau
        return (min(max(tau[0], -bound), bound), min(max(tau[1], -bound), bound))
