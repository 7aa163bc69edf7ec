"""Lyapunov functions of the linearised subsystems (Section 4.1).

With the outer loop nu = y_r'' - K_d e' - K_p e, each output channel's tracking error
e = y - y_r obeys e'' + k_d e' + k_p e = 0, i.e. z' = A z with z = (e, e') and

    A = [[0, 1], [-k_p, -k_d]].

P solves the Lyapunov equation A^T P + P A = -Q (Q = identity), so that V = z^T P z decreases
along the unsaturated closed loop: V' = -z^T Q z. For two output channels the error vector
(e_1, e_1', e_2, e_2') of the paper has the block-diagonal P = diag(P_1, P_2).
"""
from __future__ import annotations

from typing import Sequence

import numpy as np
from scipy.linalg import solve_continuous_lyapunov


def error_matrix(kp: float, kd: float) -> np.ndarray:
    """A of one channel's error dynamics e'' = -k_d e' - k_p e."""
    return np.array([[0.0, 1.0], [-kp, -kd]])


def channel_lyapunov_matrix(kp: float, kd: float, q: float = 1.0) -> np.ndarray:
    """P (2x2, symmetric positive definite) with A^T P + P A = -q I.

    Raises ValueError unless k_p > 0 and k_d > 0 (A Hurwitz).
    """
    if not (kp > 0.0 and kd > 0.0):
        raise ValueError(f'gains must be positive for a Hurwitz error system (kp={kp}, kd={kd})')
    a = error_matrix(kp, kd)
    # scipy solves a X + X a^H = q_rhs; with a = A^T: A^T P + P A = -Q
    return solve_continuous_lyapunov(a.T, -q * np.eye(2))


def lyapunov_matrix(kp: Sequence[float], kd: Sequence[float]) -> np.ndarray:
    """P (4x4) for the error vector (e_1, e_1', e_2, e_2'): block-diagonal in the channels."""
    p = np.zeros((4, 4))
    for i in range(2):
        p[2 * i:2 * i + 2, 2 * i:2 * i + 2] = channel_lyapunov_matrix(kp[i], kd[i])
    return p


def quadratic(p: np.ndarray, e: Sequence[float]) -> float:
    """e^T P e."""
    v = np.asarray(e, dtype=float)
    return float(v @ p @ v)
