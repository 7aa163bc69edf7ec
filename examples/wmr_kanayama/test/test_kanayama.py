"""Kanayama's law against its closed form (Kanayama et al., ICRA 1990), and the kind found the
way any process finds it: through the entry point, in a controller process of its own.

The expectations are the formula's, v = v_r cos(e_theta) + k_x e_x and
omega = omega_r + v_r (k_y e_y + k_theta sin(e_theta)), for a robot placed so that one error alone
is non-zero."""
import math
import os
import subprocess
from importlib.metadata import entry_points
from pathlib import Path

import pytest

from wmr_common.conventions import Measurement, Reference
from wmr_controllers.registry import GROUP, controller_class, controller_values, make_controller
from wmr_kanayama.kanayama import KanayamaController

PACKAGE = Path(__file__).resolve().parents[1]
ROOT = PACKAGE.parents[1]
SCHEME = PACKAGE / 'config' / 'supervisor_kanayama.yaml'
K_X, K_Y, K_THETA = 2.0, 9.0, 5.0
D = 0.01          # the robot's d (config/robot.yaml)
V_R, OMEGA_R, THETA_R = 0.8, 0.3, 0.6


def controller(**values):
    return make_controller(controller_values({'kind': 'kanayama', 'robot.d': D, 'k_x': K_X,
                                              'k_y': K_Y, 'k_theta': K_THETA, **values}))


def reference() -> Reference:
    """The reference of P_c at (1, 2), heading THETA_R, speed V_R, heading rate OMEGA_R."""
    return Reference(1.0, 2.0, THETA_R, V_R * math.cos(THETA_R), V_R * math.sin(THETA_R), OMEGA_R,
                     0.0, 0.0, 0.0, stamp=0.0, progress=0.0)


def robot_at(forward: float = 0.0, left: float = 0.0, yaw_error: float = 0.0) -> Measurement:
    """A robot whose P_o is ``forward`` ahead of and ``left`` to the left of the reference posture
    of P_o (d behind P_c's reference, along its heading), at heading THETA_R - yaw_error."""
    c, s = math.cos(THETA_R), math.sin(THETA_R)
    x0, y0 = 1.0 - D * c, 2.0 - D * s
    return Measurement(0.0, x0 + forward * c - left * s, y0 + forward * s + left * c,
                       THETA_R - yaw_error, 0.0, 0.0)


def test_zero_error_commands_the_reference_twist():
    assert controller().twist(robot_at(), reference()) == pytest.approx((V_R, OMEGA_R), abs=1e-12)


def test_a_lateral_error_alone_turns_at_omega_r_plus_v_r_k_y_e_y():
    e_y = 0.05  # the reference 5 cm to the robot's left
    v, omega = controller().twist(robot_at(left=-e_y), reference())
    assert v == pytest.approx(V_R, abs=1e-12)
    assert omega == pytest.approx(OMEGA_R + V_R * K_Y * e_y, abs=1e-12)


def test_a_longitudinal_error_alone_speeds_up_by_k_x_e_x():
    e_x = 0.1  # the reference 10 cm ahead
    v, omega = controller().twist(robot_at(forward=-e_x), reference())
    assert v == pytest.approx(V_R + K_X * e_x, abs=1e-12)
    assert omega == pytest.approx(OMEGA_R, abs=1e-12)


def test_a_heading_error_alone_gives_v_r_cos_and_k_theta_sin():
    e_theta = 0.4
    v, omega = controller().twist(robot_at(yaw_error=e_theta), reference())
    assert v == pytest.approx(V_R * math.cos(e_theta), abs=1e-12)
    assert omega == pytest.approx(OMEGA_R + V_R * K_THETA * math.sin(e_theta), abs=1e-12)


def test_lyapunov_is_kanayamas_plus_the_inner_loop_error():
    e_y, e_theta = 0.05, 0.4
    m = robot_at(left=-e_y, yaw_error=e_theta)  # at rest: the loop's error is the whole twist
    # the errors in the robot frame, rotated by e_theta from the reference's
    e_x_r, e_y_r = -e_y * math.sin(e_theta), e_y * math.cos(e_theta)
    v_c = V_R * math.cos(e_theta) + K_X * e_x_r
    w_c = OMEGA_R + V_R * (K_Y * e_y_r + K_THETA * math.sin(e_theta))
    expected = (0.5 * e_y * e_y + (1.0 - math.cos(e_theta)) / K_Y
                + 0.5 * (0.05 * v_c) ** 2 + 0.5 * (0.05 * w_c) ** 2)
    assert controller().lyapunov(m, reference()) == pytest.approx(expected, rel=1e-12)


def test_the_kind_comes_from_this_packages_entry_point_and_nothing_under_src_names_it():
    found = {ep.name: ep for ep in entry_points(group=GROUP)}
    assert found['kanayama'].value == 'wmr_kanayama.kanayama:KanayamaController'
    assert controller_class('kanayama') is KanayamaController
    named = subprocess.run(['grep', '-rlE', 'wmr_kanayama|KanayamaController|kanayama_controller|'
                            "kind: kanayama|'kanayama'", str(ROOT / 'src'), str(ROOT / 'config')],
                           capture_output=True, text=True)
    assert named.stdout == ''


def run_controller(*ros_args, env=None):
    """``ros2 run wmr_controllers controller`` as a process of its own, for a few seconds."""
    return subprocess.run(['ros2', 'run', 'wmr_controllers', 'controller', '--ros-args',
                           *ros_args], capture_output=True, text=True, timeout=60,
                          env=env or os.environ)


def test_a_controller_process_finds_the_kind_and_lists_it_for_an_unknown_one():
    out = run_controller('-p', 'kind:=no_such_kind')
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and 'no_such_kind' in lines[0], out.stderr
    assert all(k in lines[0] for k in ('kanayama', 'nav2_peer', 'position', 'heading'))


def test_a_plugin_that_fails_to_import_is_one_line_naming_its_entry_point_and_distribution(
        tmp_path):
    dist = tmp_path / 'broken_plugin-0.3.dist-info'
    dist.mkdir()
    (dist / 'METADATA').write_text('Metadata-Version: 2.1\nName: broken-plugin\nVersion: 0.3\n')
    (dist / 'entry_points.txt').write_text(
        f'[{GROUP}]\nbroken = broken_plugin_module_absent:Controller\n')
    env = dict(os.environ, PYTHONPATH=f"{tmp_path}:{os.environ.get('PYTHONPATH', '')}")
    out = run_controller('-p', 'kind:=broken', env=env)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert 'broken = broken_plugin_module_absent:Controller' in lines[0]
    assert 'broken-plugin 0.3' in lines[0] and 'ModuleNotFoundError' in lines[0]


def test_the_scheme_is_named_kanayama_through_the_ament_resource_index(tmp_path):
    """The package announces its scheme file in the ament resource index (type wmr_schemes), so
    ``kanayama`` names it wherever a scheme is named: the scheme list, its file (the installed copy
    of this package's), and the offline experiment, which runs it beside Scheme 1 and tables it."""
    def schemes(*args):
        out = subprocess.run(['python3', '-m', 'wmr_supervisor.schemes', *args],
                             capture_output=True, text=True, timeout=60, cwd=ROOT)
        assert out.returncode == 0, out.stderr
        return out.stdout.splitlines()
    assert 'kanayama' in schemes('names')
    [path] = schemes('file', 'kanayama')
    assert Path(path).parts[-4:] == ('share', 'wmr_kanayama', 'config', 'supervisor_kanayama.yaml')
    assert Path(path).read_text() == SCHEME.read_text()
    out = tmp_path / 'report'
    run = subprocess.run(['python3', '-m', 'wmr_analysis.experiment', 'offline', '--scheme', '1',
                          '--scheme', 'kanayama', '--trajectory', 'polyline', '--no-variants',
                          '--out', str(out)], capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert run.returncode == 0, run.stderr[-3000:]
    rows = [line for line in (out / 'table.md').read_text().splitlines()
            if line.startswith('| polyline |')]
    assert [row.split('|')[2].strip() for row in rows] == ['1', 'kanayama'], rows


def test_the_batch_runner_runs_the_kind_compiled_each_run_the_scalar_run_of_its_sample():
    """The kind's compiled step in a kernel of its own (wmr_robustness.kernels): every run of a
    batch of perturbed plants (noise, delay and the torque bound included) has the scalar
    offline runner's true pose at every step, exactly, and its figures; the kernel is a file of
    the kernel cache that calls this package's step."""
    import numpy as np

    from wmr_analysis.metrics import compute_metrics
    from wmr_scenario.offline_runner import simulate
    from wmr_scenario.perturbation import Perturbation
    from wmr_scenario.scenario import load_scenario
    from wmr_robustness.batch import BatchRunner, unsupported
    from wmr_robustness.study import load_study
    cfg = load_scenario('polyline', str(SCHEME))
    assert unsupported(cfg) is None
    study = load_study(str(ROOT / 'config' / 'studies' / 'robustness.yaml'))
    perturbations = [Perturbation(), study.sample(3), study.sample(8)]
    runner = BatchRunner(cfg, perturbations)
    assert 'wmr_kanayama.kanayama import kanayama_control' in Path(runner.kernel.__file__).read_text()
    batch = runner.run(record=True)
    for index, p in enumerate(perturbations):
        scalar = simulate(cfg, perturbation=p).data
        assert np.array_equal(batch.poses[index], np.column_stack([scalar.x, scalar.y, scalar.yaw]))
        want, got = compute_metrics(scalar, cfg.scenario), batch.metrics[index]
        assert got['completed'] == want['completed'] and got['completed']
        for key in ('completion_time_s', 'max_corner_overshoot_m', 'max_angular_accel_radps2'):
            assert got[key] == want[key], key


def test_a_kernel_cache_that_cannot_be_created_falls_back_to_the_temporary_directory(monkeypatch):
    import tempfile

    from wmr_robustness import kernels
    monkeypatch.setenv('WMR_KERNEL_CACHE', '/proc/wmr-kernels')  # no folder can be made there
    monkeypatch.setattr(kernels, '_KERNELS', {})
    kernel = kernels.kernel_for([('wmr_kanayama.kanayama', 'kanayama_control')])
    assert Path(kernel.__file__).parent == Path(tempfile.gettempdir()) / f'wmr-kernels-{os.getuid()}'
    assert hasattr(kernel, 'advance')
