"""The supervisor's schemes by name (no rclpy).

A scheme is one automaton file ``supervisor_<NAME>.yaml`` in the config directory, and NAME is the
scheme's name: ``supervisor_1.yaml`` is Scheme 1 of the paper, ``supervisor_2.yaml`` Scheme 2,
``supervisor_three_mode.yaml`` the scheme ``three_mode``. This module is the one place that maps a
name to its file; the offline runner, the analysis and the scripts ask it.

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

from .automaton import SUPERVISOR_STATIC_SCHEMA

__all__ = ['scheme_names', 'scheme_file', 'controllers_of', 'main']

_PREFIX, _SUFFIX = 'supervisor_', '.yaml'
_MODES = next(p for p in SUPERVISOR_STATIC_SCHEMA if p.name == 'automaton.modes')


def scheme_names(config_dir: str) -> list[str]:
    """The names of the schemes in ``config_dir``: NAME for each file ``supervisor_<NAME>.yaml``,
    sorted. An absent directory has none."""
    try:
        files = os.listdir(config_dir)
    except OSError:
        return []
    return sorted(f[len(_PREFIX):-len(_SUFFIX)] for f in files
                  if f.startswith(_PREFIX) and f.endswith(_SUFFIX)
                  and len(f) > len(_PREFIX) + len(_SUFFIX)
                  and os.path.isfile(os.path.join(config_dir, f)))


def scheme_file(name: str, config_dir: str) -> str:
    """The path of the automaton file of scheme ``name``: ``<config_dir>/supervisor_<name>.yaml``.

    Raises
    ------
    ConfigError (parameter ``scheme``) when ``name`` is not a non-empty string without ``/``, or
    there is no such file; the message lists the schemes there are.
    """
    if not isinstance(name, str) or not name or '/' in name or any(c.isspace() for c in name):
        raise ConfigError('scheme', f'{name!r} is not a scheme name (a non-empty string '
                          'without /)')
    path = os.path.join(config_dir, f'{_PREFIX}{name}{_SUFFIX}')
    if not os.path.isfile(path):
        names = scheme_names(config_dir)
        raise ConfigError('scheme', f'unknown scheme {name!r} (no {_PREFIX}{name}{_SUFFIX} in '
                          f"{config_dir}; the schemes: {', '.join(names) or 'none'})")
    return path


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
    parser = argparse.ArgumentParser(prog='python -m wmr_supervisor.schemes',
                                     description='The supervisor schemes of a config directory.')
    parser.add_argument('--config', default=None,
                        help='config directory (default: $WMR_ROOT/config)')
    sub = parser.add_subparsers(dest='command', required=True)
    sub.add_parser('names', help='the scheme names, one a line')
    file_cmd = sub.add_parser('file', help="the path of a scheme's automaton file")
    file_cmd.add_argument('name')
    ctrl_cmd = sub.add_parser('controllers', help="the controller nodes of a scheme's modes")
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
