"""The batch runner against the scalar offline runner, run by run: the same true pose at every step
(exactly), the same transitions at the same steps, the same figures; and the per-kind table
refusing a kind without a compiled step.

A short polyline (one corner, about 2.5 s simulated) and a quarter of a small circle keep the scalar
runs fast; the samples come from the repository's study (every perturbation, measurement noise and
torque delay included). The kernel's own bookkeeping -- runs in groups, a full transition buffer, a
step limit inside a block of steps -- is checked against the scalar runner too."""
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from wmr_analysis.metrics import compute_metrics
from wmr_scenario.offline_runner import simulate
from wmr_scenario.perturbation import Perturbation
from wmr_scenario.scenario import load_scenario
from wmr_controllers.controllers import PositionController
from wmr_robustness import batch as batch_module
from wmr_robustness.batch import BatchRunner, unsupported
from wmr_robustness.study import load_study

ROOT = Path(__file__).resolve().parents[3]
CONFIG = ROOT / 'config'
WAYPOINTS = [0.0, 0.0, 0.6, 0.0, 0.6, 0.4]
CIRCLE = {'radius': 0.5, 'laps': 0.25}
SAMPLES = (0, 1)


def short_config(tmp: Path) -> Path:
    config = tmp / 'config'
    shutil.copytree(CONFIG, config)
    traj = yaml.safe_load((config / 'trajectory.yaml').read_text())
    traj['/**/trajectory_generator']['ros__parameters']['polyline']['waypoints'] = WAYPOINTS
    traj['/**/trajectory_generator']['ros__parameters']['circle'] = CIRCLE
    (config / 'trajectory.yaml').write_text(yaml.safe_dump(traj))
    scenario = yaml.safe_load((config / 'scenario.yaml').read_text())
    scenario['/**']['ros__parameters']['scenario']['settle_time'] = 3.0  # a failed run ends soon
    (config / 'scenario.yaml').write_text(yaml.safe_dump(scenario))
    return config


@pytest.fixture(scope='module')
def config(tmp_path_factory):
    return short_config(tmp_path_factory.mktemp('batch'))


@pytest.fixture(scope='module')
def perturbations():
    study = load_study(str(CONFIG / 'studies' / 'robustness.yaml'))
    return [Perturbation()] + [study.sample(i) for i in SAMPLES]


def assert_runs_match_the_scalar_runs(cfg, perturbations, max_steps=None):
    """Each run of one batch of ``perturbations`` against the scalar run of its sample: the true
    pose at every step, the modes, the transitions, the figures. The first steps of the runs
    that switch."""
    batch = BatchRunner(cfg, perturbations).run(max_steps=max_steps, record=True)
    first_switches = set()
    for index, p in enumerate(perturbations):
        scalar = simulate(cfg, max_steps=max_steps, perturbation=p).data
        pose = batch.poses[index]
        assert len(pose) == len(scalar.t), (index, len(pose), len(scalar.t))
        assert np.array_equal(pose, np.column_stack([scalar.x, scalar.y, scalar.yaw]))
        assert batch.modes[index] == list(scalar.mode)
        steps = [(k, edge) for run, k, edge, _ in batch.transitions if run == index]
        expected = [(round(tr['stamp'] / cfg.period), tr['edge']) for tr in scalar.transitions]
        assert steps == expected
        if steps:
            first_switches.add(tuple(k for k, _ in steps))
        want = compute_metrics(scalar, cfg.scenario)
        got = batch.metrics[index]
        for key in ('completed', 'switch_count', 'mlf_condition_held', 'completion_time_s'):
            assert got[key] == want[key], key
        for key in ('max_corner_overshoot_m', 'rms_path_error_m', 'max_speed_mps',
                    'max_lateral_accel_mps2', 'max_angular_accel_radps2',
                    'measured_max_speed_mps', 'measured_max_lateral_accel_mps2',
                    'measured_max_angular_accel_radps2'):
            assert got[key] == pytest.approx(want[key], rel=1e-9, abs=1e-12), key
    return first_switches


@pytest.mark.parametrize('scheme', ['1', '2', '3', 'three_mode', 'nav2_peer'])
def test_every_run_of_a_batch_is_the_scalar_run_of_its_sample(config, perturbations, scheme):
    cfg = load_scenario('polyline', scheme, str(config))
    first_switches = assert_runs_match_the_scalar_runs(cfg, perturbations)
    if scheme == '3':  # guards on the reference's time to the corner: the same steps in every run
        assert len(first_switches) == 1 and len(first_switches.pop()) == 4
    elif scheme not in ('2', 'nav2_peer'):  # the perturbed runs switch at steps of their own
        assert len(first_switches) == len(perturbations)


def test_a_whole_dense_staircase_run_is_the_scalar_run_bit_for_bit():
    """The study's own scenario over a whole dense staircase (27-36 s, 14 switches under
    Scheme 1), for perturbed samples that a rounding difference of 1e-16 per step carries away
    from the scalar run (0.13 mm under Scheme 1, 0.38 m under the saturated Scheme 2): the same
    true pose and mode at every step, exactly, the same transitions and the same figures."""
    study = load_study(str(CONFIG / 'studies' / 'robustness.yaml'))
    for scheme, index in (('1', 26), ('2', 31), ('3', 26), ('nav2_peer', 26)):
        cfg = load_scenario('dense', scheme, str(CONFIG))
        p = study.sample(index)
        batch = BatchRunner(cfg, [p]).run(record=True)
        scalar = simulate(cfg, perturbation=p).data
        assert np.array_equal(batch.poses[0], np.column_stack([scalar.x, scalar.y, scalar.yaw]))
        assert batch.modes[0] == list(scalar.mode)
        assert [(k, edge) for _, k, edge, _ in batch.transitions] == \
            [(round(tr['stamp'] / cfg.period), tr['edge']) for tr in scalar.transitions]
        want = compute_metrics(scalar, cfg.scenario)
        got = batch.metrics[0]
        assert got['completed']
        for key, value in want.items():  # the RMS error: a sum in another order (numpy's pairwise)
            if key in got:
                assert got[key] == (pytest.approx(value, rel=1e-12)
                                    if key == 'rms_path_error_m' else value), key


def test_runs_split_over_kernel_calls_are_the_scalar_runs(config, perturbations, monkeypatch):
    """Runs advanced in groups of two, a transition buffer of one entry (the kernel returns at
    every transition and is called again), the second switches in the second block of steps and
    a step limit that ends the runs inside the third."""
    monkeypatch.setattr(batch_module, 'GROUP', 2)
    monkeypatch.setattr(batch_module, 'TX_CAPACITY', 1)
    cfg = load_scenario('polyline', 'three_mode', str(config))
    first_switches = assert_runs_match_the_scalar_runs(cfg, perturbations, max_steps=2200)
    assert len(first_switches) == len(perturbations)


@pytest.mark.parametrize('scheme', ['1', '2', '3', 'nav2_peer'])
def test_every_run_on_a_circle_is_the_scalar_run_of_its_sample(config, perturbations, scheme):
    cfg = load_scenario('circle', scheme, str(config))
    assert_runs_match_the_scalar_runs(cfg, perturbations)


def test_a_run_gives_the_same_numbers_in_any_batch(config, perturbations):
    cfg = load_scenario('polyline', '1', str(config))
    together = BatchRunner(cfg, perturbations).run(max_steps=800)
    alone = BatchRunner(cfg, perturbations[2:3]).run(max_steps=800)
    assert together.metrics[2] == alone.metrics[0]


def test_a_failed_run_stops_when_the_settle_time_has_passed(config):
    """A torque bound far below what the robot needs: it cannot reach the goal and the run fails
    at duration + settle_time (nothing held, Scheme 2), as the scalar runner's does."""
    cfg = load_scenario('polyline', '2', str(config))
    p = Perturbation(torque_bound=1e-4)
    batch = BatchRunner(cfg, [p]).run()
    m = batch.metrics[0]
    assert not m['completed'] and m['completion_time_s'] is None
    failed_at = cfg.trajectory.duration + cfg.scenario.settle_time
    assert m['simulated_time_s'] == pytest.approx(failed_at, abs=1.5 * cfg.period)


def test_kinds_without_a_compiled_step_are_refused_in_one_line(config):
    """A kind runs in the batch by its compiled step (wmr_controllers.interface), whatever its
    name; one without a step, or one that computes its torques otherwise below the class naming
    the step, is refused with one line naming the controller and the kind."""
    cfg = load_scenario('polyline', '1', str(config))
    assert unsupported(cfg) is None
    core = cfg.controllers['position_controller']

    def replace(cls):
        cfg.controllers['position_controller'] = cls(core.robot, core.limits, core.kp, core.kd,
                                                     core.period)
        return unsupported(cfg)

    class Renamed(PositionController):  # another name, the same step
        kind = 'renamed_position'

    assert replace(Renamed) is None

    class Uncompiled(PositionController):
        kind = 'custom_position'
        compiled = None

    reason = replace(Uncompiled)
    assert "controller 'position_controller' is of kind 'custom_position'" in reason
    assert 'no compiled step' in reason and '\n' not in reason
    with pytest.raises(ValueError, match='custom_position'):
        BatchRunner(cfg, [Perturbation()])

    class Overriding(PositionController):  # its torques are not the step's
        kind = 'overriding_position'

        def torques(self, m, ref):
            return 0.0, 0.0

    assert 'overrides torques' in replace(Overriding)

    class Stateful(PositionController):  # a state row named, but a step of five arguments
        kind = 'stateful_position'
        compiled_state = staticmethod(lambda: np.zeros(3))

    assert 'do not match its compiled_state' in replace(Stateful)

    class PathFollowing(PositionController):  # a path follower whose step takes no path
        kind = 'path_position'
        needs_path = True

    assert 'follows a path' in replace(PathFollowing)
