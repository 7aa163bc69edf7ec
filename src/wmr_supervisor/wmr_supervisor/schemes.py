"""The supervisor's schemes by name (no rclpy).

A scheme is one automaton file ``supervisor_<NAME>.yaml`` in the config directory, and NAME is the
scheme's name: ``supervisor_1.yaml`` is Scheme 1 of the paper, ``supervisor_2.yaml`` Scheme 2,
``supervisor_three_mode.yaml`` the scheme ``three_mode``. This module is the one place that maps a
name to its file; the offline runner, the analysis and the scripts ask it.

A package installs schemes of its own the way ROS packages announce resources, through the ament
resource index: a marker ``share/ament_index/resource_index/wmr_schemes/<package>`` whose lines
are its scheme files' paths under ``share/<package>/`` (``config/supervisor_<NAME>.yaml``). Such a
scheme is then named like one of the config directory (which wins on a clash):
:func:`installed_schemes`.

A scheme can also come from any file (``--scheme-file PATH`` of the bring-up and the offline
runner):
:func:`scheme_path` checks it and gives its absolute path, which then stands where a NAME would,
and is the scheme's name in the records.

On the command line, for the shell scripts (one value per line; exit status 2 and a one-line error
for an unknown scheme)::

    python -m wmr_supervisor.schemes names [--config DIR]
    python -m wmr_supervisor.schemes file NAME [--config DIR]
    python -m wmr_supervisor.schemes controllers NAME [--config DIR] [--params-file FILE ...]
"""
from __future__ import annotations

import argparse
import os
import sys
from typing import Sequence

from wmr_common.params import SHARED_FILES, ConfigError, default_config_dir, load_parameter_files

from .schema import SUPERVISOR_STATIC_SCHEMA

__all__ = ['scheme_names', 'scheme_file', 'scheme_path', 'installed_schemes', 'controllers_of',
           'main']

_PREFIX, _SUFFIX = 'supervisor_', '.yaml'
RESOURCE_TYPE = 'wmr_schemes'  # the ament resource index's type for a package's schemes
_MODES = next(p for p in SUPERVISOR_STATIC_SCHEMA if p.name == 'automaton.modes')


def _name_of(file_name: str) -> str | None:
    """NAME of a file name ``supervisor_<NAME>.yaml``, or None."""
    if (file_name.startswith(_PREFIX) and file_name.endswith(_SUFFIX)
            and len(file_name) > len(_PREFIX) + len(_SUFFIX)):
        return file_name[len(_PREFIX):-len(_SUFFIX)]
    return None


def _config_schemes(config_dir: str) -> list[str]:
    try:
        files = os.listdir(config_dir)
    except OSError:
        return []
    return sorted(name for f in files if (name := _name_of(f)) is not None
                  and os.path.isfile(os.path.join(config_dir, f)))


def installed_schemes() -> dict[str, str]:
    """NAME -> absolute path of each scheme that an installed package announces in the ament
    resource index (resource type ``wmr_schemes``; module docstring), for the packages on
    ``AMENT_PREFIX_PATH``. A listed file that is absent or not named ``supervisor_<NAME>.yaml`` is
    left out; of two packages with the same NAME, the first on the path wins."""
    try:
        from ament_index_python import get_resource, get_resources
    except ImportError:  # no ROS environment: the config directory's schemes only
        return {}
    found: dict[str, str] = {}
    try:
        packages = get_resources(RESOURCE_TYPE)
    except (EnvironmentError, ValueError):  # AMENT_PREFIX_PATH unset
        return {}
    order = {prefix: i for i, prefix in
             enumerate(os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep))}
    for package in sorted(packages, key=lambda p: (order.get(packages[p], len(order)), p)):
        content, prefix = get_resource(RESOURCE_TYPE, package)
        for line in content.splitlines():
            relative = line.strip()
            name = _name_of(os.path.basename(relative))
            path = os.path.join(prefix, 'share', package, relative)
            if relative and name is not None and os.path.isfile(path):
                found.setdefault(name, os.path.abspath(path))
    return found


def scheme_names(config_dir: str, installed: bool = True) -> list[str]:
    """The names of the schemes: NAME for each file ``supervisor_<NAME>.yaml`` in ``config_dir``,
    sorted (an absent directory has none), then (``installed``) those of the installed packages
    that the config directory does not name, sorted."""
    names = _config_schemes(config_dir)
    if installed:
        names += sorted(set(installed_schemes()) - set(names))
    return names


def scheme_path(path: str) -> str:
    """The absolute path of a scheme's automaton file given by its path (``--scheme-file``).

    Raises ConfigError (parameter ``scheme``) when ``path`` is not a readable file.
    """
    if not isinstance(path, str) or not os.path.isfile(path) or not os.access(path, os.R_OK):
        raise ConfigError('scheme', f'--scheme-file {path!r} is not a readable file')
    return os.path.abspath(path)


def scheme_file(name: str, config_dir: str) -> str:
    """The path of the automaton file of scheme ``name``: ``<config_dir>/supervisor_<name>.yaml``,
    else an installed package's scheme of that name (:func:`installed_schemes`), or ``name``
    itself when it is an absolute path (:func:`scheme_path`).

    Raises
    ------
    ConfigError (parameter ``scheme``) when ``name`` is neither an absolute path of a readable file
    nor a non-empty string without ``/``, or there is no such file; the message lists the schemes
    there are.
    """
    if isinstance(name, str) and os.path.isabs(name):
        return scheme_path(name)
    if not isinstance(name, str) or not name or '/' in name or any(c.isspace() for c in name):
        raise ConfigError('scheme', f'{name!r} is not a scheme name (a non-empty string '
                          'without /)')
    path = os.path.join(config_dir, f'{_PREFIX}{name}{_SUFFIX}')
    if os.path.isfile(path):
        return path
    installed = installed_schemes()
    if name in installed:
        return installed[name]
    names = scheme_names(config_dir)
    raise ConfigError('scheme', f'unknown scheme {name!r} (no {_PREFIX}{name}{_SUFFIX} in '
                      f"{config_dir} nor in an installed package; the schemes: "
                      f"{', '.join(names) or 'none'})")


def controllers_of(name: str, config_dir: str, extra_files: Sequence[str] = ()) -> list[str]:
    """The controller node names the modes of scheme ``name`` use, in the order of the modes that
    first use them, each once.

    The supervisor's parameters are read as the supervisor node gets them: ``SHARED_FILES``, the
    scheme's file, then ``extra_files`` (later files win), merged by
    :func:`wmr_common.params.load_parameter_files` for node ``supervisor``; the names are the
    values of ``automaton.mode.<m>.controller`` for the modes ``m`` of ``automaton.modes``. Nothing
    else of the automaton is checked here (the supervisor refuses the rest itself).

    Raises
    ------
    ConfigError for an unknown scheme (:func:`scheme_file`), a parameter file that cannot be read,
    an ``automaton.modes`` that is not a list of strings, or a mode without a controller name.
    """
    files = [os.path.join(config_dir, f) for f in SHARED_FILES]
    files += [scheme_file(name, config_dir), *extra_files]
    values = load_parameter_files(files, 'supervisor')
    modes = _MODES.check(values.get(_MODES.name), 'supervisor')
    controllers = []
    for mode in modes:
        key = f'automaton.mode.{mode}.controller'
        controller = values.get(key)
        if not isinstance(controller, str) or not controller:
            raise ConfigError(key, f'mode {mode!r} has no controller', 'supervisor')
        controllers.append(controller)
    return list(dict.fromkeys(controllers))


def main(argv: Sequence[str] | None = None) -> int:
    """The command line (module docstring); returns the exit status."""
    parser = argparse.ArgumentParser(allow_abbrev=False, prog='python -m wmr_supervisor.schemes',
                                     description='The supervisor schemes of a config directory.')
    parser.add_argument('--config', default=None,
                        help='config directory (default: $WMR_ROOT/config)')
    sub = parser.add_subparsers(dest='command', required=True)
    sub.add_parser('names', allow_abbrev=False, help='the scheme names, one a line')
    file_cmd = sub.add_parser('file', allow_abbrev=False,
                              help="the path of a scheme's automaton file")
    file_cmd.add_argument('name')
    ctrl_cmd = sub.add_parser('controllers', allow_abbrev=False,
                              help="the controller nodes of a scheme's modes")
    ctrl_cmd.add_argument('name')
    ctrl_cmd.add_argument('--params-file', action='append', default=[],
                          help='a further parameter file, after the scheme file (repeatable)')
    for command in (sub.choices['names'], file_cmd, ctrl_cmd):
        command.add_argument('--config', default=argparse.SUPPRESS,
                             help='config directory (default: $WMR_ROOT/config)')
    args = parser.parse_args(argv)
    config_dir = args.config or default_config_dir()
    try:
        if args.command == 'names':
            lines = scheme_names(config_dir)
        elif args.command == 'file':
            lines = [scheme_file(args.name, config_dir)]
        else:
            lines = controllers_of(args.name, config_dir, args.params_file)
    except ConfigError as exc:
        message = exc.reason if exc.parameter == 'scheme' else str(exc)
        print(f'schemes: error: {message}', file=sys.stderr)
        return 2
    for line in lines:
        print(line)
    return 0


if __name__ == '__main__':
    sys.exit(main())
