"""The plant's parameters (config/plant.yaml) and the simulator they configure, without rclpy."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from wmr_common.params import BOOL, DOUBLE, INTEGER, ConfigError, Param
from wmr_common.shared import RobotParams, steps_of

from .model import Friction, Integrator, Model, initial_state

PLANT_SCHEMA = (
    Param('physics_substep', DOUBLE, 0.0005, 'RK4 integration step; control_period must be a whole '
          'number of substeps', 's', low=0.0, low_open=True),
    Param('friction.enabled', BOOL, True, 'apply wheel friction (a disturbance the controllers '
          'do not model)'),
    Param('friction.coulomb', DOUBLE, 0.01, 'Coulomb friction torque at each wheel', 'N m', low=0.0),
    Param('friction.viscous', DOUBLE, 0.0005, 'viscous friction coefficient at each wheel',
          'N m s/rad', low=0.0),
    Param('friction.coulomb_smoothing', DOUBLE, 0.5, 'wheel rate over which sign(omega) of the '
          'Coulomb term is smoothed by tanh', 'rad/s', low=0.0, low_open=True),
    Param('initial.x', DOUBLE, 0.0, 'initial x of P_o in odom', 'm'),
    Param('initial.y', DOUBLE, 0.0, 'initial y of P_o in odom', 'm'),
    Param('initial.yaw', DOUBLE, 0.0, 'initial heading', 'rad'),
    Param('realtime_factor', DOUBLE, 0.0, '0: lockstep (advance when the step\'s command and '
          'supervisor state have arrived); > 0: pace simulated time at this multiple of wall time',
          '', low=0.0, high=100.0),
    Param('command_timeout', DOUBLE, 0.1, 'real time: simulated time without a valid command after '
          'which zero torque is applied', 's', low=0.0, low_open=True),
    Param('lockstep_timeout', DOUBLE, 5.0, 'lockstep: wall time a step waits for its command and '
          'supervisor state before it proceeds with zero torque', 's', low=0.0, low_open=True),
    Param('recorder_max_lag', INTEGER, 500, 'lockstep: steps the recorder may fall behind (the '
          'newest clock it has taken, on recorder/progress) before a step waits for it, at most '
          'lockstep_timeout; below its history_depth nothing is lost; 0: never wait', 'steps',
          low=0),
    Param('failsafe.max_consecutive_misses', INTEGER, 200, 'real time: more deadlines missed in a '
          'row than this (steps without a punctual command, and periods by which a tick of the '
          'loop came late) stop the robot: zero torque, the run failed once at rest; 0: no limit',
          'steps', low=0),
    Param('failsafe.max_speed', DOUBLE, 3.0, 'real time: a forward speed |v| of P_o above this '
          'stops the robot (the envelope)', 'm/s', low=0.0, low_open=True),
    Param('failsafe.max_rate', DOUBLE, 20.0, 'real time: a turning rate |omega| above this stops '
          'the robot (the envelope)', 'rad/s', low=0.0, low_open=True),
    Param('failsafe.max_distance', DOUBLE, 1000.0, 'real time: P_o farther than this from its '
          'initial position stops the robot (the envelope)', 'm', low=0.0, low_open=True),
)


@dataclass(frozen=True)
class PlantConfig:
    robot: RobotParams
    friction: Friction
    period: float
    substeps: int
    initial: np.ndarray
    realtime_factor: float
    command_timeout: float
    lockstep_timeout: float
    max_consecutive_misses: int = 200
    max_speed: float = 3.0
    max_rate: float = 20.0
    max_distance: float = 1000.0

    @classmethod
    def from_values(cls, values: Mapping[str, Any], node: str = 'plant') -> 'PlantConfig':
        """From validated values of ``PLANT_SCHEMA`` plus the shared ones (robot, control_period)."""
        period = values['control_period']
        try:
            substeps = steps_of(period, values['physics_substep'], 'control_period')
        except ValueError as exc:
            raise ConfigError('physics_substep', f'{exc} (physics_substep = '
                              f"{values['physics_substep']:g} s)", node) from None
        friction = Friction(values['friction.enabled'], values['friction.coulomb'],
                            values['friction.viscous'], values['friction.coulomb_smoothing'])
        return cls(RobotParams.from_values(values), friction, period, substeps,
                   initial_state(values['initial.x'], values['initial.y'], values['initial.yaw']),
                   values['realtime_factor'], values['command_timeout'], values['lockstep_timeout'],
                   values['failsafe.max_consecutive_misses'], values['failsafe.max_speed'],
                   values['failsafe.max_rate'], values['failsafe.max_distance'])

    def integrator(self) -> Integrator:
        return Integrator(Model(self.robot, self.friction), self.period, self.substeps)
