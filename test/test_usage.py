"""What a user meets first (issue 11): every script and every executable answers ``-h`` and
``--help`` with its usage and exit status 0, without starting anything, and a parameter file
section that names no node of the graph is refused with one line and exit 2."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from scenario_process import ROOT, domain_id, ros_env

# env.sh is sourced, not run.
SCRIPTS = sorted(p.name for p in (ROOT / 'scripts').glob('*.sh') if p.name != 'env.sh')
# Every console script of the workspace's packages (setup.py entry points), with a word its usage
# must show.
EXECUTABLES = [
    ('wmr_dynamics_sim', 'plant', 'realtime_factor'),
    ('wmr_trajectory', 'trajectory_generator', 'trajectory'),
    ('wmr_controllers', 'controller', 'kind'),
    ('wmr_controllers', 'position_controller', 'kp'),
    ('wmr_controllers', 'heading_controller', 'kd'),
    ('wmr_supervisor', 'supervisor', 'scheme'),
    ('wmr_bag', 'recorder', 'output'),
    ('wmr_tools', 'scenario_monitor', 'wall_timeout'),
    ('wmr_tools', 'live_view', 'port'),
    ('wmr_tools', 'foxglove_layout', '--check'),
    ('wmr_analysis', 'offline', '--trajectory'),
    ('wmr_analysis', 'analyze', '--json'),
    ('wmr_analysis', 'compare', 'usage'),
    ('wmr_robustness', 'monte_carlo', '--study'),
    ('wmr_robustness', 'tune', '--space'),
    ('wmr_bringup', 'run', '--layout'),
    ('wmr_bringup', 'loop', '--wait-for'),
    ('wmr_bringup', 'stress', '--hogs'),
]


def test_every_script_is_listed():
    listed = {s for s in SCRIPTS}
    assert {'setup.sh', 'test.sh', 'experiment.sh', 'offline_experiment.sh', 'benchmark.sh',
            'run_scenario.sh', 'run_plant.sh'} <= listed


def test_every_console_script_is_listed():
    import re
    declared = set()
    for setup in (ROOT / 'src').glob('*/setup.py'):
        scripts = re.search(r"'console_scripts': \[(.*?)\]", setup.read_text(), re.S)
        declared |= {(setup.parent.name, name) for name in
                     re.findall(r"'(\w+) = [\w.]+:\w+'", scripts.group(1) if scripts else '')}
    assert declared == {(p, e) for p, e, _ in EXECUTABLES}


@pytest.mark.parametrize('flag', ['--help', '-h'])
@pytest.mark.parametrize('script', SCRIPTS)
def test_script_answers_help_without_doing_anything(script, flag, tmp_path):
    # A fresh HOME and no venv on PATH: a script that did its work (setup, a run) instead of
    # answering would take far longer than the timeout or write into the tree.
    result = subprocess.run(['bash', str(ROOT / 'scripts' / script), flag], capture_output=True,
                            text=True, timeout=60, cwd=tmp_path,
                            env=dict(ros_env(domain_id()), WMR_VENV=str(tmp_path / 'no-venv')))
    assert result.returncode == 0, result.stderr
    assert len(result.stdout.splitlines()) >= 2, result.stdout
    assert 'Traceback' not in result.stdout + result.stderr
    assert not (tmp_path / 'no-venv').exists()  # setup.sh --help set nothing up


@pytest.mark.parametrize('package,executable,word', EXECUTABLES)
def test_executable_answers_help_without_starting_a_node(package, executable, word):
    for flag in ('--help', '-h'):
        result = subprocess.run(['ros2', 'run', package, executable, flag], capture_output=True,
                                text=True, timeout=60, env=ros_env(domain_id()))
        assert result.returncode == 0, result.stdout + result.stderr
        assert word in result.stdout and 'usage' in result.stdout.lower(), result.stdout
        assert 'Traceback' not in result.stdout + result.stderr
        # a node that started would log its start-up line or its summary
        assert '[INFO]' not in result.stdout + result.stderr


def test_a_misspelt_section_is_refused_before_anything_starts(tmp_path):
    typo = tmp_path / 'typo.yaml'
    typo.write_text('positon_controller:\n  ros__parameters:\n    kp: [1.0, 1.0]\n')
    commands = {
        'run_scenario': ['bash', str(ROOT / 'scripts' / 'run_scenario.sh'), '--trajectory', 'dense',
                         '--scheme', '2', '--out', str(tmp_path / 'run'), '--params-file', str(typo)],
        'offline': [sys.executable, '-m', 'wmr_analysis.offline', '--trajectory', 'dense',
                    '--params-file', str(typo)],
        'offline_experiment': ['bash', str(ROOT / 'scripts' / 'offline_experiment.sh'), '--out',
                               str(tmp_path / 'off'), '--params-file', str(typo)],
    }
    for name, command in commands.items():
        result = subprocess.run(command, capture_output=True, text=True, timeout=120,
                                env=ros_env(domain_id()))
        assert result.returncode == 2, (name, result.stdout, result.stderr)
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and "section 'positon_controller' applies to no node" in lines[0], (
            name, result.stderr)
        assert 'position_controller' in lines[0]  # the names it could have meant
    assert not (tmp_path / 'run').exists() and not (tmp_path / 'off').exists()
    # a section for a controller the configuration defines, though not in this scheme, is fine
    ok = subprocess.run([sys.executable, '-m', 'wmr_scenario.scenario', 'check', '--scheme', '2',
                         '--params-file', str(ROOT / 'config' / 'variants' / 'paper_controllers.yaml')],
                        capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0, ok.stderr
