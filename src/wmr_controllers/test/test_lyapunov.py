"""P of the linear error systems (wmr_controllers.lyapunov) against a closed form and against the
meaning of P: for z' = A z, z^T P z = integral_0^inf |z(t)|^2 dt when A^T P + P A = -I."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from wmr_controllers.lyapunov import (channel_lyapunov_matrix, error_matrix, lyapunov_matrix,
                                      quadratic)

gain = st.floats(0.05, 200.0, allow_nan=False, allow_infinity=False)


def closed_form(kp, kd):
    """A = [[0, 1], [-kp, -kd]]; A^T P + P A = -I written out entry by entry:
        (1,1): -2 kp p12 = -1
        (2,2): 2 (p12 - kd p22) = -1
        (1,2): p11 - kd p12 - kp p22 = 0
    """
    p12 = 1.0 / (2.0 * kp)
    p22 = (1.0 + kp) / (2.0 * kp * kd)
    p11 = kd * p12 + kp * p22
    return np.array([[p11, p12], [p12, p22]])


@settings(max_examples=300)
@given(kp=gain, kd=gain)
def test_channel_matrix_is_the_closed_form(kp, kd):
    np.testing.assert_allclose(channel_lyapunov_matrix(kp, kd), closed_form(kp, kd), rtol=1e-9)


@settings(max_examples=300)
@given(kp=gain, kd=gain, q=st.floats(0.01, 100.0))
def test_channel_matrix_solves_the_lyapunov_equation(kp, kd, q):
    a = np.array([[0.0, 1.0], [-kp, -kd]])
    np.testing.assert_array_equal(error_matrix(kp, kd), a)
    p = channel_lyapunov_matrix(kp, kd, q)
    residual = a.T @ p + p @ a + q * np.eye(2)
    assert np.abs(residual).max() <= 1e-9 * (q + np.abs(a).max() * np.abs(p).max())
    np.testing.assert_allclose(p, p.T, rtol=1e-12, atol=0)
    assert np.all(np.linalg.eigvalsh(p) > 0.0)
    np.testing.assert_allclose(p, q * closed_form(kp, kd), rtol=1e-9)


@settings(deadline=None, max_examples=40)
@given(kp=st.floats(0.5, 50.0), kd=st.floats(0.5, 50.0), z0=st.tuples(st.floats(-2, 2), st.floats(-2, 2)))
def test_quadratic_form_is_the_integral_of_the_squared_error(kp, kd, z0):
    """V(z0) = integral of |z|^2 along the closed-loop response: V' = -|z|^2 and V(inf) = 0."""
    a = np.array([[0.0, 1.0], [-kp, -kd]])
    z0 = np.array(z0)
    # the slowest mode decays at least like exp(-min(kp/kd, kd/2) t); integrate to 60 of those,
    # the squared error alongside the state
    horizon = 60.0 / min(kp / kd, kd / 2.0)
    sol = solve_ivp(lambda t, y: [*(a @ y[:2]), y[0] ** 2 + y[1] ** 2], (0.0, horizon),
                    [z0[0], z0[1], 0.0], method='DOP853', rtol=1e-11, atol=1e-13)
    integral = sol.y[2, -1]
    expected = z0 @ channel_lyapunov_matrix(kp, kd) @ z0
    assert integral == pytest.approx(expected, rel=1e-6, abs=1e-10)


def test_critically_damped_example():
    """kp = 16, kd = 8 (the configured gains): P = [[21/16, 1/32], [1/32, 17/256]]."""
    p = channel_lyapunov_matrix(16.0, 8.0)
    np.testing.assert_allclose(p, [[21 / 16, 1 / 32], [1 / 32, 17 / 256]], rtol=1e-12)


@given(kp=st.tuples(gain, gain), kd=st.tuples(gain, gain),
       e=st.tuples(*[st.floats(-10, 10)] * 4))
def test_four_by_four_matrix_is_block_diagonal_in_the_channels(kp, kd, e):
    p = lyapunov_matrix(kp, kd)
    expected = np.zeros((4, 4))
    expected[:2, :2] = closed_form(kp[0], kd[0])
    expected[2:, 2:] = closed_form(kp[1], kd[1])
    np.testing.assert_allclose(p, expected, rtol=1e-9, atol=0)
    e = np.array(e)
    assert quadratic(p, e) == pytest.approx(
        sum(p[i, j] * e[i] * e[j] for i in range(4) for j in range(4)), rel=1e-12, abs=1e-12)


@pytest.mark.parametrize('kp, kd', [(0.0, 1.0), (1.0, 0.0), (-1.0, 2.0), (1.0, -3.0),
                                    (math.nan, 1.0)])
def test_non_hurwitz_gains_are_rejected(kp, kd):
    with pytest.raises(ValueError):
        channel_lyapunov_matrix(kp, kd)
