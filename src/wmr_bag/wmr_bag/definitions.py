"""Message definitions as rosbag2 stores them in an MCAP schema, without rclpy.

A schema named ``pkg/msg/Type`` holds, in ``ros2msg`` encoding, the type's ``.msg`` text
followed by that of every type it uses (:func:`message_definition`); where a ``.msg`` is missing,
the ``.idl`` texts instead (``ros2idl``). This follows rosbag2_cpp's ``local_message_definition_source.cpp``;
``docs/recording.md`` describes the result.
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass
from typing import Callable, Optional

from .errors import DefinitionNotFoundError

SEPARATOR = '=' * 80                      # line between two definitions in a schema
MAX_DEFINITION_DEPTH = 50                 # rosbag2's limit on nested definitions

# Field types in a .msg ("foo_msgs/Bar" in "foo_msgs/Bar[] bar"), as rosbag2 matches them.
_MSG_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+', re.ASCII)
# Included types in an .idl ("foo_msgs/msg/Bar" in #include "foo_msgs/msg/Bar.idl").
_IDL_INCLUDE = re.compile(r'(?:^|\n)#include\s+(?:"|<)([a-zA-Z0-9_/]+)\.idl(?:"|>)', re.ASCII)
PRIMITIVE_TYPES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string'})
_ROS_NAME = '[a-zA-Z][a-zA-Z0-9_]*'
_TYPE_2 = re.compile(f'({_ROS_NAME})/({_ROS_NAME})')
_TYPE_3 = re.compile(f'({_ROS_NAME})/({_ROS_NAME})/({_ROS_NAME})')

# lookup(package, interface folder, type, extension) -> the file's text, or None if it is absent.
Lookup = Callable[[str, str, str, str], Optional[str]]


@dataclass(frozen=True)
class MessageDefinition:
    """The schema of one message type: ``encoding`` is ``ros2msg``, ``ros2idl`` or ``unknown``
    (no definition found; ``text`` is then empty)."""

    type_name: str
    encoding: str
    text: str


def parse_type_name(type_name: str) -> tuple[str, str, str]:
    """``(package, interface folder, type)`` of ``pkg/Type`` (folder ``msg``) or ``pkg/msg/Type``.

    Raises DefinitionNotFoundError for any other form.
    """
    match = _TYPE_2.fullmatch(type_name)
    if match:
        return match.group(1), 'msg', match.group(2)
    match = _TYPE_3.fullmatch(type_name)
    if match:
        return match.group(1), match.group(2), match.group(3)
    raise DefinitionNotFoundError(f'not a ROS interface type name: {type_name!r}')


def msg_dependencies(text: str, package: str) -> list[str]:
    """The non-primitive field types of a ``.msg`` text, sorted, as ``pkg/Type``; a type without a
    package is taken from ``package``."""
    found = set()
    for match in _MSG_FIELD_TYPE.finditer(text):
        name = match.group(1)
        if name in PRIMITIVE_TYPES:
            continue
        found.add(name if '/' in name else f'{package}/{name}')
    return sorted(found)


def idl_dependencies(text: str) -> list[str]:
    """The types an ``.idl`` text includes, sorted, as ``pkg/msg/Type``."""
    return sorted({match.group(1) for match in _IDL_INCLUDE.finditer(text)})


def delimiter(type_name: str, fmt: str) -> str:
    """The two lines that introduce a dependency: 80 ``=`` then ``MSG: type`` (or ``IDL:``)."""
    return f"{SEPARATOR}\n{'MSG' if fmt == 'msg' else 'IDL'}: {type_name}\n"


def message_definition(type_name: str, lookup: Lookup) -> MessageDefinition:
    """The full definition text of ``type_name`` as rosbag2 stores it in an MCAP schema.

    The type's own ``.msg`` text comes first; then, depth first in sorted order, each dependency
    not yet written, as ``"\\n" + 80 '=' + "\\nMSG: pkg/Type\\n" + its text (and its own
    dependencies)``. When a ``.msg`` is missing anywhere in the tree, the whole definition is made
    of ``.idl`` files instead (encoding ``ros2idl``, every part introduced by ``IDL: pkg/msg/Type``).
    Without either, the encoding is ``unknown`` and the text empty.
    """
    try:
        return MessageDefinition(type_name, 'ros2msg', _full_text(type_name, 'msg', lookup))
    except DefinitionNotFoundError:
        pass
    try:
        text = delimiter(type_name, 'idl') + _full_text(type_name, 'idl', lookup)
        return MessageDefinition(type_name, 'ros2idl', text)
    except DefinitionNotFoundError:
        return MessageDefinition(type_name, 'unknown', '')


def _full_text(root: str, fmt: str, lookup: Lookup) -> str:
    seen: set[str] = set()
    cache: dict[str, tuple[str, list[str]]] = {}

    def spec(name: str) -> tuple[str, list[str]]:
        if name not in cache:
            package, folder, base = parse_type_name(name)
            text = lookup(package, folder, base, '.' + fmt)
            if text is None:
                raise DefinitionNotFoundError(f'no .{fmt} definition for {name}')
            deps = msg_dependencies(text, package) if fmt == 'msg' else idl_dependencies(text)
            cache[name] = (text, deps)
        return cache[name]

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise DefinitionNotFoundError(f'definition of {root} nests deeper than {MAX_DEFINITION_DEPTH}')
        text, deps = spec(name)
        out = [text]
        for dep in deps:
            if dep not in seen:
                seen.add(dep)
                out.append('\n' + delimiter(dep, fmt) + append(dep, depth - 1))
        return ''.join(out)

    return append(root, MAX_DEFINITION_DEPTH)


def share_lookup(share_directory: Callable[[str], Optional[str]]) -> Lookup:
    """A :data:`Lookup` reading ``<share>/<folder>/<Type><ext>``, where ``share_directory(pkg)``
    gives a package's share directory (or None if the package is unknown)."""
    def lookup(package: str, folder: str, base: str, ext: str) -> Optional[str]:
        share = share_directory(package)
        if share is None:
            return None
        path = os.path.join(share, folder, base + ext)
        try:
            with open(path, encoding='utf-8', newline='') as stream:
                return stream.read()
        except OSError:
            return None
    return lookup


def installed_share_directory(package: str) -> Optional[str]:
    """A package's share directory from the ament index (None if it is not installed)."""
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    try:
        return get_package_share_directory(package)
    except (PackageNotFoundError, ValueError, LookupError):
        return None


def installed_lookup() -> Lookup:
    """:func:`share_lookup` over the installed packages (the ament index)."""
    return share_lookup(installed_share_directory)
