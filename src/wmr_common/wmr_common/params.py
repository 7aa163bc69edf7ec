"""Parameter schemas, parameter-file loading and validation, without rclpy.

Every node and the offline runner read their configuration through this module, so a value means
the same in both and a bad value is refused with the same message by both:

* a node declares its schema's parameters (``wmr_common.node_support.declare_schema``) and passes
  the values it received to :func:`validate`;
* the offline runner loads the same ROS 2 parameter files with :func:`load_parameter_files`,
  which merges sections the way ``rcl`` does, and passes the result to :func:`validate`.

A schema is a tuple of :class:`Param`. Names are the dotted ROS parameter names
(``robot.d``), values SI.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any, Iterable, Mapping, Sequence

import yaml


# The files of the shared ``/**`` sections, given to every node before its own (scripts/lib/run_node.sh).
SHARED_FILES = ('robot.yaml', 'scenario.yaml')


def default_config_dir() -> str:
    """``$WMR_ROOT/config`` (set by scripts/env.sh), else ``config`` in the working directory:
    where the parameter files are when no directory is given."""
    root = os.environ.get('WMR_ROOT')
    return os.path.join(root, 'config') if root else os.path.abspath('config')


class ConfigError(ValueError):
    """A parameter is missing, unknown, of the wrong type or physically meaningless."""

    def __init__(self, parameter: str, reason: str, node: str = ''):
        self.parameter = parameter
        self.reason = reason
        self.node = node
        where = f" of node '{node}'" if node else ''
        super().__init__(f"parameter '{parameter}'{where}: {reason}")


DOUBLE, INTEGER, BOOL, STRING = 'double', 'integer', 'bool', 'string'
DOUBLE_ARRAY, STRING_ARRAY = 'double_array', 'string_array'
TYPES = (DOUBLE, INTEGER, BOOL, STRING, DOUBLE_ARRAY, STRING_ARRAY)


@dataclass(frozen=True)
class Param:
    """One parameter: name, type, default, meaning and admissible values.

    ``low``/``high`` bound numbers (and every element of a ``double_array``); ``low_open`` makes
    the lower bound strict (``> low``). ``choices`` restricts strings. ``length`` fixes an
    array's length. ``read_only`` parameters cannot be changed once the node runs.
    """

    name: str
    type: str
    default: Any
    description: str
    unit: str = ''
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    choices: tuple | None = None
    length: int | None = None
    read_only: bool = True

    def __post_init__(self):
        if self.type not in TYPES:
            raise ValueError(f'{self.name}: unknown parameter type {self.type!r}')

    def describe(self) -> str:
        text = self.description
        if self.unit:
            text += f' [{self.unit}]'
        if self.choices:
            text += f" (one of: {', '.join(self.choices)})"
        return text

    def check(self, value: Any, node: str = '') -> Any:
        """Return ``value`` converted to this parameter's type, or raise :class:`ConfigError`."""
        value = _coerce(self, value, node)
        items = value if self.type == DOUBLE_ARRAY else [value] if self.type in (DOUBLE, INTEGER) else []
        for item in items:
            if isinstance(item, float) and math.isnan(item):
                raise ConfigError(self.name, 'must be a number, not NaN', node)
            if self.low is not None:
                if self.low_open and not item > self.low:
                    raise ConfigError(self.name, f'must be > {self.low:g} (got {item:g})', node)
                if not self.low_open and not item >= self.low:
                    raise ConfigError(self.name, f'must be >= {self.low:g} (got {item:g})', node)
            if self.high is not None and not item <= self.high:
                raise ConfigError(self.name, f'must be <= {self.high:g} (got {item:g})', node)
        if self.choices is not None and value not in self.choices:
            raise ConfigError(self.name, f"must be one of {', '.join(self.choices)} (got {value!r})", node)
        if self.length is not None and len(value) != self.length:
            raise ConfigError(self.name, f'must have {self.length} elements (got {len(value)})', node)
        return value


def _coerce(param: Param, value: Any, node: str) -> Any:
    def wrong():
        return ConfigError(param.name, f'must be of type {param.type} (got {type(value).__name__} {value!r})', node)

    if param.type == DOUBLE:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise wrong()
        return float(value)
    if param.type == INTEGER:
        if isinstance(value, bool) or not isinstance(value, int):
            raise wrong()
        return int(value)
    if param.type == BOOL:
        if not isinstance(value, bool):
            raise wrong()
        return value
    if param.type == STRING:
        if not isinstance(value, str):
            raise wrong()
        return value
    if value is None:  # rcl gives an empty YAML list as an unset value
        return []
    if not isinstance(value, (list, tuple)):
        raise wrong()
    if param.type == DOUBLE_ARRAY:
        if any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value):
            raise wrong()
        return [float(v) for v in value]
    if any(not isinstance(v, str) for v in value):
        raise wrong()
    return [str(v) for v in value]


# Names every node may receive without declaring them (rclpy declares use_sim_time itself).
IMPLICIT = frozenset({'use_sim_time', 'start_type_description_service'})


def validate(schema: Sequence[Param], values: Mapping[str, Any], node: str = '',
             allowed_extra: Iterable[str] = ()) -> dict[str, Any]:
    """Check ``values`` against ``schema`` and return every schema parameter's value.

    Parameters
    ----------
    schema : the parameters this consumer reads.
    values : given values by dotted name (from a node's overrides or a parameter file).
    node : the node name, used in error messages.
    allowed_extra : names that may be present without being in ``schema`` (parameters meant for
        other consumers of a shared ``/**`` section).

    Returns
    -------
    dict mapping each schema name to its checked value (the default where none was given).

    Raises
    ------
    ConfigError for an unknown name, a wrong type or an inadmissible value.
    """
    known = {p.name: p for p in schema}
    extra = set(allowed_extra) | IMPLICIT
    for name in values:
        if name not in known and name not in extra:
            raise ConfigError(name, 'unknown parameter (not in this node\'s schema; check the spelling)', node)
    out = {}
    for name, param in known.items():
        out[name] = param.check(values[name], node) if name in values else param.default
    return out


def _flatten(tree: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    flat = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            flat.update(_flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


def nested(flat: Mapping[str, Any]) -> dict:
    """{'friction.enabled': True} -> {'friction': {'enabled': True}}.

    A parameter file's shape; the inverse of how :func:`read_parameter_file` flattens a section.
    """
    tree: dict = {}
    for name, value in flat.items():
        *parents, leaf = name.split('.')
        branch = tree
        for part in parents:
            branch = branch.setdefault(part, {})
        branch[leaf] = value
    return tree



WILDCARDS = ('/**', '**')


def _tokens_match(pattern: list[str], name: list[str]) -> bool:
    if not pattern:
        return not name
    head, rest = pattern[0], pattern[1:]
    if head == '**':  # zero or more tokens
        return any(_tokens_match(rest, name[i:]) for i in range(len(name) + 1))
    return bool(name) and (head == '*' or head == name[0]) and _tokens_match(rest, name[1:])


def section_matches(section: str, node_name: str, namespace: str = '/') -> bool:
    """Whether a parameter-file section applies to the node ``namespace``/``node_name``, as rcl
    decides it: the section is a fully qualified node name (a leading ``/`` is implied) whose
    tokens may be ``*`` (one token) or ``**`` (any number, none included). So ``plant`` and
    ``/plant`` apply to /plant only, ``/**/plant`` to a node named plant in any namespace, ``/**``
    to every node."""
    fqn = [t for t in namespace.split('/') if t] + [node_name]
    return _tokens_match([t for t in section.split('/') if t], fqn)


def yaml_problem(exc: yaml.YAMLError) -> str:
    """A YAML parser's error in one line: what is wrong and where ("expected ',' or ']', but got
    '<stream end>' at line 2, column 1")."""
    problem = getattr(exc, 'problem', None) or str(exc).strip().splitlines()[0]
    mark = getattr(exc, 'problem_mark', None)
    return f'{problem} at line {mark.line + 1}, column {mark.column + 1}' if mark else problem


def file_error(path: str, reason: str) -> ConfigError:
    """A ConfigError for the parameter file ``path`` as a whole, its message naming the file."""
    error = ConfigError(str(path), reason)
    error.args = (f'parameter file {path}: {reason}',)
    return error


class YamlFileError(ValueError):
    """A YAML file that cannot be read, is not text or is not YAML; the message is the reason
    alone (the caller names the file as its own kind: parameter file, study, space)."""


def load_yaml_file(path: str) -> Any:
    """The YAML document of the file ``path``; YamlFileError with the reason in one line."""
    try:
        with open(path, encoding='utf-8') as stream:
            return yaml.safe_load(stream)
    except OSError as exc:
        raise YamlFileError(f'cannot read it ({exc.strerror})') from None
    except UnicodeDecodeError as exc:
        raise YamlFileError(f'not a text file (byte {exc.start} is not UTF-8)') from None
    except yaml.YAMLError as exc:
        raise YamlFileError(f'not valid YAML ({yaml_problem(exc)})') from None


def read_parameter_file(path: str) -> dict[str, dict[str, Any]]:
    """Read a ROS 2 parameter file: ``{section: {dotted name: value}}`` (sections as written)."""
    try:
        document = load_yaml_file(path)
    except YamlFileError as exc:
        raise file_error(path, str(exc)) from None
    if document is None:
        return {}
    if not isinstance(document, Mapping):
        raise file_error(path, 'a parameter file must map node names to sections')
    sections = {}
    for section, body in document.items():
        if not isinstance(body, Mapping) or set(body) != {'ros__parameters'}:
            raise ConfigError(f'{path}:{section}', "each node section must hold exactly 'ros__parameters'")
        params = body['ros__parameters']
        sections[str(section)] = _flatten(params) if params else {}
    return sections


def load_parameter_files(paths: Sequence[str], node_name: str, namespace: str = '/') -> dict[str, Any]:
    """The parameter values that node ``node_name`` in ``namespace`` would receive from
    ``--params-file`` ``paths``.

    Follows rcl (checked against rclpy in the tests): sections are kept by name in the order in
    which a name first appears across the files, a later file's values overriding the same
    section's; the sections that match the node (:func:`section_matches`) are then
    applied in that order, so a section that appeared later overrides one that appeared earlier.
    An empty list (``[]``) reaches the node as an unset value, read here as ``None``.
    """
    sections: dict[str, dict[str, Any]] = {}
    for path in paths:
        for section, values in read_parameter_file(path).items():
            sections.setdefault(section, {}).update(
                {k: (None if v == [] else v) for k, v in values.items()})
    merged: dict[str, Any] = {}
    for section, values in sections.items():
        if section_matches(section, node_name, namespace):
            merged.update(values)
    return merged


def check_sections_apply(paths: Sequence[str], nodes: Sequence[str], namespace: str = '/') -> None:
    """Refuse a section of the parameter files ``paths`` that applies to none of the nodes named
    ``nodes`` in ``namespace`` (:func:`section_matches`): rcl would give it to no node, so a misspelt
    node name (``positon_controller:``) or a pattern that matches nothing would be ignored in
    silence. Raises :class:`ConfigError` naming the file and the section."""
    for path in paths:
        for section in read_parameter_file(path):
            if not any(section_matches(section, node, namespace) for node in nodes):
                where = f' in namespace {namespace}' if namespace.strip('/') else ''
                error = ConfigError(section, f"applies to no node{where}; the nodes are "
                                    f"{', '.join(nodes)} (a misspelt node name?)")
                error.args = (f'{path}: section {section!r} {error.reason}',)
                raise error
