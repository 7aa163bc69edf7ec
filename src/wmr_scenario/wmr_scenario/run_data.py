"""The per-step record of one run (no rclpy): what the offline runner writes and the bag analysis
reads back from a bag, the input of every figure (``wmr_analysis.metrics``)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from wmr_common.shared import Limits


@dataclass
class RunData:
    """The per-step record of one run. Arrays have one row per step, in stamp order.

    t [s]; pose of P_o (x, y, yaw) and twist (v, omega) as on /odom; pc: P_c (N, 2);
    ref: reference point (N, 2); progress [s] of the reference; mode: active mode per step;
    lyapunov: mode -> V per step; tau: applied wheel torques (N, 2) (NaN where unknown);
    transitions: the supervisor's transition records (dicts); path (M, 2), corners [(x, y)],
    goal (x, y), length [m] and duration [s] of the trajectory; ref_yaw: heading of the reference
    per step [rad] (None if unknown); limits: the motion limits the run used
    (``wmr_common.shared.Limits``, None if unknown); torque_bound: the bound on |tau| of each wheel
    [N m] if one was configured, else None; v_measured, omega_measured: the twist the controllers
    received, noise included (None if not recorded). The figures draw the limits they are given.
    """

    trajectory: str
    scheme: str
    period: float
    d: float
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    ref: np.ndarray
    progress: np.ndarray
    mode: list
    lyapunov: dict
    tau: np.ndarray
    transitions: list
    path: np.ndarray
    corners: list
    goal: tuple
    length: float
    duration: float
    faults: list = field(default_factory=list)
    ref_yaw: np.ndarray | None = None
    limits: Limits | None = None
    torque_bound: float | None = None
    v_measured: np.ndarray | None = None
    omega_measured: np.ndarray | None = None

    @property
    def pc(self) -> np.ndarray:
        return np.column_stack([self.x + self.d * np.cos(self.yaw), self.y + self.d * np.sin(self.yaw)])
