"""The perturbed plant of the offline runner, against hand-made cases and the model's closed forms."""
import math

import numpy as np
import pytest

from wmr_scenario.offline_runner import simulate
from wmr_scenario.perturbation import (NOISE_BLOCK, MeasurementNoise, Perturbation, TorqueChannel,
                                       noise_generator)
from wmr_scenario.scenario import load_scenario


@pytest.fixture(scope='module')
def cfg():
    return load_scenario('dense', '1')


def test_the_torque_channel_delays_by_whole_steps_and_clips_each_wheel():
    channel = TorqueChannel(delay=2, bound=0.5)
    commands = [(0.1, -0.2), (0.7, 0.3), (-0.9, 0.4), (0.2, 0.2)]
    applied = [channel.apply(c) for c in commands]
    assert applied == [(0.0, 0.0), (0.0, 0.0), (0.1, -0.2), (0.5, 0.3)]
    assert [TorqueChannel().apply(c) for c in commands] == commands


def test_the_noise_is_the_generator_of_its_key_scaled_per_channel_in_blocks():
    p = Perturbation(noise_position=0.01, noise_heading=0.02, noise_speed=0.03, noise_yaw_rate=0.04,
                     noise_wheel_rate=0.05, noise_key=(7, 3, 1))
    noise = MeasurementNoise(p)
    drawn = np.array([noise.next() for _ in range(NOISE_BLOCK + 5)])
    rng = np.random.default_rng(np.random.SeedSequence([7, 3, 1]))
    sigma = np.array([0.01, 0.01, 0.02, 0.03, 0.04, 0.05, 0.05])
    expected = np.vstack([sigma * rng.standard_normal((NOISE_BLOCK, 7)),
                          sigma * rng.standard_normal((NOISE_BLOCK, 7))])[:NOISE_BLOCK + 5]
    assert np.array_equal(drawn, expected)
    other = np.array([MeasurementNoise(p.replace(noise_key=(7, 4, 1))).next() for _ in range(3)])
    assert not np.allclose(other, drawn[:3])
    assert noise_generator((1, 2)).random() == noise_generator((1, 2)).random()


def test_the_default_perturbation_is_the_nominal_run_bit_for_bit(cfg):
    nominal = simulate(cfg, max_steps=400).data
    default = simulate(cfg, max_steps=400, perturbation=Perturbation()).data
    for key in ('x', 'y', 'yaw', 'v', 'omega', 'tau'):
        assert np.array_equal(getattr(nominal, key), getattr(default, key)), key


def test_simulate_twice_on_one_configuration_gives_the_same_run(cfg):
    first = simulate(cfg, max_steps=300, perturbation=Perturbation(mass_scale=1.1)).data
    simulate(cfg, max_steps=200, perturbation=Perturbation(torque_bound=0.1))
    again = simulate(cfg, max_steps=300, perturbation=Perturbation(mass_scale=1.1)).data
    assert np.array_equal(first.x, again.x) and np.array_equal(first.tau, again.tau)


def test_a_heavier_plant_with_larger_wheels_accelerates_less_under_the_same_first_torque(cfg):
    """From rest on a straight line, v' = (tau_r + tau_l) / (r m) (no Coriolis at rest, no wheel
    inertia, friction zero at rest): the first step's speed scales as 1 / (r_scale m_scale)."""
    off = {'coulomb_scale': 0.0, 'viscous_scale': 0.0}
    nominal = simulate(cfg, max_steps=2, perturbation=Perturbation(**off)).data
    heavy = simulate(cfg, max_steps=2, perturbation=Perturbation(mass_scale=1.2,
                                                                 wheel_radius_scale=1.02, **off)).data
    assert nominal.tau[0, 0] == heavy.tau[0, 0]  # the same command: the controllers' model
    tau = nominal.tau[0]
    expected = (tau[0] + tau[1]) / (cfg.robot.r * 1.02 * cfg.robot.mass * 1.2) * cfg.period
    assert heavy.v[1] == pytest.approx(expected, rel=1e-9)
    assert heavy.v[1] / nominal.v[1] == pytest.approx(1.0 / (1.2 * 1.02), rel=1e-9)


def test_the_start_is_offset_and_the_record_is_the_true_state_while_the_controllers_see_noise(cfg):
    p = Perturbation(initial_x=0.05, initial_y=-0.02, initial_yaw=0.1, noise_position=0.01,
                     noise_key=(1, 0, 1))
    run = simulate(cfg, max_steps=3, perturbation=p).data
    assert (run.x[0], run.y[0]) == (0.05, -0.02)
    assert run.yaw[0] == pytest.approx(0.1, abs=1e-15)
    clean = simulate(cfg, max_steps=3, perturbation=p.replace(noise_position=0.0)).data
    assert np.array_equal(run.x[:1], clean.x[:1])  # the same true start
    assert not np.array_equal(run.tau[0], clean.tau[0])  # the controllers saw the noise


def test_a_delayed_torque_leaves_the_plant_at_rest_for_the_delay(cfg):
    run = simulate(cfg, max_steps=4, perturbation=Perturbation(torque_delay=2)).data
    assert run.v[1] == 0.0 and run.v[2] == 0.0 and run.v[3] > 0.0


@pytest.mark.parametrize('changes', [{'mass_scale': 0.0}, {'coulomb_scale': -1.0},
                                     {'noise_speed': -0.1}, {'torque_delay': 1.5},
                                     {'torque_bound': 0.0}, {'initial_x': math.nan}])
def test_meaningless_perturbations_are_refused(changes):
    with pytest.raises(ValueError, match=next(iter(changes))):
        Perturbation(**changes)
