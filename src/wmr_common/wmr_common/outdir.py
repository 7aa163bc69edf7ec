"""The output folder of a command, checked before anything runs (no rclpy).

``scripts/experiment.sh``, ``scripts/offline_experiment.sh`` and ``scripts/monte_carlo.sh`` write
their files into one folder. :func:`check_output_dir` refuses, with one line naming the folder and
the problem, a folder they cannot write (a path under a file, a read-only or virtual file system,
no permission) and, where asked, one that already holds files (they would be replaced silently
beside older ones). It leaves the file system as it found it: a folder it had to create to learn
whether it can is removed again, so a command refused later for another reason leaves nothing.
"""
from __future__ import annotations

import os

__all__ = ['OutputDirError', 'check_output_dir']


class OutputDirError(ValueError):
    """The output folder cannot be written, or already holds files."""


def check_output_dir(path: str, *, empty: bool, what: str = '--out') -> None:
    """Raise :class:`OutputDirError` unless ``path`` is a folder that can be created or written
    and, with ``empty``, holds nothing yet. ``what`` names the argument in the message."""
    path = os.path.abspath(path)
    if os.path.exists(path):
        if not os.path.isdir(path):
            raise OutputDirError(f'{what} {path}: exists and is not a folder')
        if empty:
            entries = sorted(os.listdir(path))
            if entries:
                shown = ', '.join(entries[:3]) + (', ...' if len(entries) > 3 else '')
                count = f'{len(entries)} entr{"y" if len(entries) == 1 else "ies"}'
                raise OutputDirError(f'{what} {path}: the folder is not empty ({count}: {shown}); '
                                     'give a new or empty folder')
        _probe_file(path, what)
        return
    created = []
    parent = path
    while not os.path.exists(parent):
        created.append(parent)
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent):
        raise OutputDirError(f'{what} {path}: cannot create the folder ({parent} is a file, '
                             'not a folder)')
    try:
        for folder in reversed(created):
            os.mkdir(folder)
        _probe_file(path, what)
    except OSError as exc:
        raise OutputDirError(f'{what} {path}: cannot create the folder '
                             f'({exc.strerror or exc}: {exc.filename or path})') from None
    finally:
        for folder in created:  # deepest first
            try:
                os.rmdir(folder)
            except OSError:
                pass


def _probe_file(folder: str, what: str) -> None:
    probe = os.path.join(folder, f'.wmr-write-probe-{os.getpid()}')
    try:
        with open(probe, 'w', encoding='utf-8'):
            pass
        os.remove(probe)
    except OSError as exc:
        raise OutputDirError(f'{what} {folder}: cannot write there ({exc.strerror or exc})') from None
