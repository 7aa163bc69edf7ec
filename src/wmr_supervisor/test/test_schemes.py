"""Schemes by name: the file of a name, the names of a config directory, the controllers of an
automaton (hand-made automaton files in tmp_path)."""
from pathlib import Path

import pytest
import yaml

from wmr_common.params import ConfigError
from wmr_supervisor.schemes import (controllers_of, installed_schemes, main, scheme_file,
                                    scheme_names)

CONFIG = Path(__file__).resolve().parents[3] / 'config'


def write(path: Path, sections: dict) -> Path:
    """A ROS 2 parameter file: {section: {name: value}} -> section: ros__parameters: ..."""
    path.write_text(yaml.safe_dump({s: {'ros__parameters': v} for s, v in sections.items()}),
                    encoding='utf-8')
    return path


def automaton(modes: dict, initial: str | None = None) -> dict:
    """The supervisor section of an automaton with ``modes`` (mode -> controller) and no edges."""
    return {'automaton': {'initial_mode': initial or next(iter(modes)), 'modes': list(modes),
                          'mode': {m: {'controller': c} for m, c in modes.items()}, 'edges': []}}


@pytest.fixture(autouse=True)
def no_installed_schemes(monkeypatch, tmp_path_factory):
    """No installed package announces a scheme (an empty ament prefix), unless a test sets one."""
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(tmp_path_factory.mktemp('empty_prefix')))


def announce(prefix: Path, package: str, lines: list[str]) -> None:
    """An installed package ``package`` under ``prefix`` whose ament resource index marker of type
    wmr_schemes lists ``lines`` (paths under share/<package>/)."""
    index = prefix / 'share' / 'ament_index' / 'resource_index'
    for kind in ('packages', 'wmr_schemes'):
        (index / kind).mkdir(parents=True, exist_ok=True)
    (index / 'packages' / package).write_text('')
    (index / 'wmr_schemes' / package).write_text(''.join(f'{line}\n' for line in lines))


@pytest.fixture
def config(tmp_path):
    """A config directory: the shared files, three schemes and a file that is not a scheme."""
    write(tmp_path / 'robot.yaml', {'/**': {'robot': {'d': 0.01}}})
    write(tmp_path / 'scenario.yaml', {'/**': {'control_period': 0.001}})
    write(tmp_path / 'supervisor_1.yaml',
          {'supervisor': automaton({'track': 'position_controller', 'turn': 'heading_controller'})})
    write(tmp_path / 'supervisor_solo.yaml',
          {'supervisor': automaton({'track': 'position_controller'})})
    write(tmp_path / 'supervisor_three.yaml', {'supervisor': automaton(
        {'track': 'position_controller', 'turn': 'heading_controller',
         'settle': 'position_controller'})})
    write(tmp_path / 'controllers.yaml', {'position_controller': {'kind': 'position'}})
    return tmp_path


def test_names_are_the_files_supervisor_name_yaml_sorted(config):
    (config / 'supervisor_.yaml').write_text('{}\n')      # no name
    (config / 'supervisor_x.yml').write_text('{}\n')      # not .yaml
    (config / 'supervisor_dir.yaml').mkdir()              # not a file
    assert scheme_names(str(config)) == ['1', 'solo', 'three']


def test_names_of_a_missing_directory_are_none(tmp_path):
    assert scheme_names(str(tmp_path / 'absent')) == []


def test_a_package_s_schemes_from_the_ament_resource_index(config, tmp_path, monkeypatch):
    """Two prefixes: pkg_z announces x (present), y (listed, absent) and a file not named
    supervisor_<NAME>.yaml; pkg_a, later on the path, announces x again and 'three', which the
    config directory also has: x is pkg_z's (the first on the path), three the config
    directory's."""
    first, second = tmp_path / 'prefix_a', tmp_path / 'prefix_b'
    announce(first, 'pkg_z', ['config/supervisor_x.yaml', 'config/supervisor_y.yaml',
                              'config/other.yaml'])
    announce(second, 'pkg_a', ['supervisor_x.yaml', 'schemes/supervisor_three.yaml'])
    x_z = first / 'share' / 'pkg_z' / 'config' / 'supervisor_x.yaml'
    for path in (x_z, first / 'share' / 'pkg_z' / 'config' / 'other.yaml',
                 second / 'share' / 'pkg_a' / 'supervisor_x.yaml',
                 second / 'share' / 'pkg_a' / 'schemes' / 'supervisor_three.yaml'):
        path.parent.mkdir(parents=True, exist_ok=True)
        write(path, {'supervisor': automaton({'track': 'position_controller'})})
    monkeypatch.setenv('AMENT_PREFIX_PATH', f'{first}:{second}')
    assert installed_schemes() == {'x': str(x_z), 'three': str(
        second / 'share' / 'pkg_a' / 'schemes' / 'supervisor_three.yaml')}
    assert scheme_names(str(config)) == ['1', 'solo', 'three', 'x']
    assert scheme_names(str(config), installed=False) == ['1', 'solo', 'three']
    assert scheme_file('x', str(config)) == str(x_z)
    assert scheme_file('three', str(config)) == str(config / 'supervisor_three.yaml')
    assert controllers_of('x', str(config)) == ['position_controller']
    with pytest.raises(ConfigError, match=r"unknown scheme 'y' .*nor in an installed package; "
                       r'the schemes: 1, solo, three, x\)'):
        scheme_file('y', str(config))


def test_file_of_a_name(config):
    assert scheme_file('1', str(config)) == str(config / 'supervisor_1.yaml')
    assert scheme_file('three', str(config)) == str(config / 'supervisor_three.yaml')


def test_unknown_name_is_refused_with_the_list_of_schemes(config):
    with pytest.raises(ConfigError) as info:
        scheme_file('3', str(config))
    assert info.value.parameter == 'scheme'
    assert "unknown scheme '3'" in str(info.value)
    assert 'supervisor_3.yaml' in str(info.value)
    assert 'schemes: 1, solo, three' in str(info.value)


@pytest.mark.parametrize('name', ['', '../config/supervisor_1', 'a/b', 1])
def test_a_name_that_is_empty_has_a_slash_or_is_not_a_string_is_refused(config, name):
    with pytest.raises(ConfigError, match='is not a scheme name'):
        scheme_file(name, str(config))


def test_controllers_in_mode_order(config):
    assert controllers_of('1', str(config)) == ['position_controller', 'heading_controller']
    assert controllers_of('solo', str(config)) == ['position_controller']


def test_three_modes_on_two_controllers_list_each_controller_once(config):
    assert controllers_of('three', str(config)) == ['position_controller', 'heading_controller']


def test_controllers_follow_the_order_of_the_modes_not_of_the_mode_table(config):
    write(config / 'supervisor_rev.yaml', {'supervisor': {'automaton': {
        'initial_mode': 'a', 'modes': ['b', 'a', 'c'],
        'mode': {'a': {'controller': 'first'}, 'b': {'controller': 'second'},
                 'c': {'controller': 'first'}}}}})
    assert controllers_of('rev', str(config)) == ['second', 'first']


def test_an_extra_file_overrides_the_scheme_file(config, tmp_path):
    extra = write(tmp_path / 'extra.yaml',
                  {'supervisor': {'automaton': {'mode': {'turn': {'controller': 'spin_controller'}}}},
                   'plant': {'automaton': {'modes': ['ignored']}}})  # another node's section
    assert controllers_of('1', str(config), [str(extra)]) == ['position_controller',
                                                              'spin_controller']


def test_a_mode_without_controller_is_refused_naming_the_parameter(config):
    write(config / 'supervisor_bad.yaml', {'supervisor': {'automaton': {
        'initial_mode': 'track', 'modes': ['track', 'turn'],
        'mode': {'track': {'controller': 'position_controller'}}}}})
    with pytest.raises(ConfigError) as info:
        controllers_of('bad', str(config))
    assert info.value.parameter == 'automaton.mode.turn.controller'


def test_modes_that_are_not_a_list_of_names_are_refused(config):
    write(config / 'supervisor_bad.yaml', {'supervisor': {'automaton': {'modes': 'track'}}})
    with pytest.raises(ConfigError) as info:
        controllers_of('bad', str(config))
    assert info.value.parameter == 'automaton.modes'


def test_unknown_scheme_has_no_controllers(config):
    with pytest.raises(ConfigError, match="unknown scheme 'nosuch'"):
        controllers_of('nosuch', str(config))


def test_the_schemes_of_this_workspace():
    """The paper's two schemes and the three-mode automaton (config/supervisor_*.yaml)."""
    assert {'1', '2', 'three_mode'} <= set(scheme_names(str(CONFIG)))
    assert controllers_of('1', str(CONFIG)) == ['position_controller', 'heading_controller']
    assert controllers_of('2', str(CONFIG)) == ['position_controller']
    assert controllers_of('three_mode', str(CONFIG)) == ['position_controller', 'heading_controller']


# --- the command line -------------------------------------------------------------------------------
def test_cli_prints_one_value_per_line(config, capsys):
    assert main(['names', '--config', str(config)]) == 0
    assert capsys.readouterr().out == '1\nsolo\nthree\n'
    assert main(['--config', str(config), 'file', 'solo']) == 0
    assert capsys.readouterr().out == f"{config / 'supervisor_solo.yaml'}\n"
    assert main(['controllers', 'three', '--config', str(config)]) == 0
    assert capsys.readouterr().out == 'position_controller\nheading_controller\n'


def test_cli_refuses_an_unknown_scheme_with_one_line_and_status_2(config, capsys):
    for command in ('file', 'controllers'):
        assert main([command, 'nosuch', '--config', str(config)]) == 2
        captured = capsys.readouterr()
        assert captured.out == ''
        lines = captured.err.splitlines()
        assert len(lines) == 1 and lines[0].startswith('schemes: error: '), captured.err
        assert 'schemes: 1, solo, three' in lines[0]
