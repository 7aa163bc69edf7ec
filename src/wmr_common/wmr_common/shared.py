"""The values every node shares, read from the ``/**`` sections of ``config/robot.yaml`` and
``config/scenario.yaml``: the robot (Table 2 of the paper), the motion limits, the control period
and what "done" means for a scenario.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar, Mapping

from .params import DOUBLE, Param

ROBOT = (
    Param('robot.d', DOUBLE, 0.01, 'distance from the axle midpoint P_o to the centre of mass P_c '
          '(Table 2: 1 cm); must be > 0, Phi_1 is singular at d = 0', 'm', low=0.0, low_open=True),
    Param('robot.b', DOUBLE, 0.10, 'half the wheel track: distance of either wheel from the axis of '
          'symmetry (Table 2: 10 cm)', 'm', low=0.0, low_open=True),
    Param('robot.r', DOUBLE, 0.03, 'wheel radius (Table 2: 3 cm)', 'm', low=0.0, low_open=True),
    Param('robot.mass', DOUBLE, 5.0, 'platform mass M_c (Table 2: 5 kg)', 'kg', low=0.0, low_open=True),
    Param('robot.inertia', DOUBLE, 0.01, 'platform moment of inertia J_c about the vertical axis '
          'through P_c (Table 2: 0.01 kg m^2)', 'kg m^2', low=0.0, low_open=True),
    Param('robot.wheel_mass', DOUBLE, 0.0, 'mass m_w of each driving wheel (ignored in the paper\'s '
          'simulations: 0)', 'kg', low=0.0),
    Param('robot.wheel_inertia', DOUBLE, 0.0, 'moment of inertia I_w of each wheel about its axle',
          'kg m^2', low=0.0),
    Param('robot.wheel_inertia_diameter', DOUBLE, 0.0, 'moment of inertia I_m of each wheel about '
          'a wheel diameter (vertical axis)', 'kg m^2', low=0.0),
)

LIMITS = (
    Param('limits.max_speed', DOUBLE, 1.0, 'limit on the forward speed |v| of P_o (paper: 1 m/s)',
          'm/s', low=0.0, low_open=True),
    Param('limits.max_lateral_accel', DOUBLE, 3.0, 'limit on the lateral (centripetal) '
          'acceleration |v omega| (paper: 3 m/s^2)', 'm/s^2', low=0.0, low_open=True),
    Param('limits.max_angular_accel', DOUBLE, 3.0, 'limit on the angular acceleration '
          '|d omega/dt| (paper: 3 rad/s^2)', 'rad/s^2', low=0.0, low_open=True),
)

TIMING = (
    Param('control_period', DOUBLE, 0.001, 'control period T: the plant advances T per step, '
          'torques are held over it', 's', low=0.0, low_open=True, high=1.0),
)

SCENARIO = (
    Param('scenario.goal_tolerance', DOUBLE, 0.02, 'the goal is reached when the reference has '
          'reached its end and P_c is within this distance of the goal', 'm', low=0.0, low_open=True),
    Param('scenario.rest_speed', DOUBLE, 0.01, 'a run is complete when, the goal reached, the '
          'robot is at rest: its forward speed |v| below this', 'm/s', low=0.0, low_open=True),
    Param('scenario.rest_rate', DOUBLE, 0.05, '... and its turning rate |omega| below this', 'rad/s',
          low=0.0, low_open=True),
    Param('scenario.settle_time', DOUBLE, 20.0, 'simulated time allowed after the reference ends '
          'for the robot to come to rest at the goal; later the run has failed', 's', low=0.0,
          low_open=True),
    Param('scenario.corner_window', DOUBLE, 1.5, 'corner overshoot is measured over the samples of '
          'P_c whose closest point of the path lies within this distance of a corner, along the '
          'path', 'm', low=0.0, low_open=True),
)

SHARED = ROBOT + LIMITS + TIMING + SCENARIO
SHARED_NAMES = frozenset(p.name for p in SHARED)


class _Section:
    """A dataclass holding one section of the shared parameters, ``_SCHEMA``: its fields are the
    parameters' names without the section prefix (``robot.d`` -> ``d``)."""

    _SCHEMA: ClassVar[tuple[Param, ...]] = ()

    @classmethod
    def from_values(cls, values: Mapping[str, Any]):
        """The section's dataclass from validated values by dotted name."""
        return cls(**{p.name.split('.', 1)[1]: values[p.name] for p in cls._SCHEMA})


@dataclass(frozen=True)
class RobotParams(_Section):
    """Geometry and inertia of the WMR (Table 1 of the paper), SI units."""

    _SCHEMA = ROBOT

    d: float = 0.01
    b: float = 0.10
    r: float = 0.03
    mass: float = 5.0
    inertia: float = 0.01
    wheel_mass: float = 0.0
    wheel_inertia: float = 0.0
    wheel_inertia_diameter: float = 0.0

    @property
    def c(self) -> float:
        """c = r / (2 b) (Table 1)."""
        return self.r / (2.0 * self.b)


@dataclass(frozen=True)
class Limits(_Section):
    """The paper's motion limits, applied alike to every controller (Section 4.2)."""

    _SCHEMA = LIMITS

    max_speed: float = 1.0
    max_lateral_accel: float = 3.0
    max_angular_accel: float = 3.0


@dataclass(frozen=True)
class ScenarioParams(_Section):
    """What "done" means for a run, and how corners are measured (config/scenario.yaml)."""

    _SCHEMA = SCENARIO

    goal_tolerance: float = 0.02
    rest_speed: float = 0.01
    rest_rate: float = 0.05
    settle_time: float = 20.0
    corner_window: float = 1.5


def steps_of(duration: float, period: float, what: str) -> int:
    """``duration / period`` as an integer, or ``ValueError`` if it is not a whole number."""
    steps = round(duration / period)
    if steps < 1 or not math.isclose(steps * period, duration, rel_tol=1e-9, abs_tol=1e-12):
        raise ValueError(f'{what}: {duration:g} s is not a whole number of {period:g} s periods')
    return steps
