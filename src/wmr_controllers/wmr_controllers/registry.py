"""The controller kinds: found through the entry-point group ``wmr_controllers.kinds`` (no rclpy).

Every installed distribution may publish kinds in its ``setup.py``, one entry point a kind, named
by the kind and pointing at its class, a subclass of :class:`~wmr_controllers.interface.Controller`
(the Python counterpart of pluginlib's plugin XML)::

    entry_points={'wmr_controllers.kinds': ['my_kind = my_package.my_module:MyController']}

The names are read from the installed metadata without importing anything; a kind's module is
imported when the kind is first asked for (:func:`controller_class`), so a broken plugin stops only
the nodes that run it, with one line naming its entry point and distribution. :func:`register`
adds a class to this process alone (a test's kind, a notebook's).
"""
from __future__ import annotations

from importlib.metadata import EntryPoint, entry_points
from typing import Any, Mapping

from wmr_common.params import DOUBLE, STRING, ConfigError, Param, validate
from wmr_common.shared import SHARED, SHARED_NAMES

from .interface import Controller

__all__ = ['GROUP', 'kinds', 'controller_class', 'register', 'kind_parameter', 'controller_schema',
           'controller_values', 'make_controller']

GROUP = 'wmr_controllers.kinds'
_REGISTERED: dict[str, type] = {}   # this process's own kinds (register)
_LOADED: dict[str, type] = {}       # kinds imported from their entry points


def _entry_points() -> dict[str, EntryPoint]:
    """Kind name -> its entry point, over every distribution on the path (a distribution found
    twice on the path counts once). ConfigError when two distributions give one name two
    classes."""
    found: dict[str, EntryPoint] = {}
    for ep in entry_points(group=GROUP):
        other = found.setdefault(ep.name, ep)
        if other.value != ep.value:
            raise ConfigError('kind', f'controller kind {ep.name!r} has two entry points in group '
                              f'{GROUP}: {other.value} ({_distribution(other)}) and {ep.value} '
                              f'({_distribution(ep)})')
    return found


def _distribution(ep: EntryPoint) -> str:
    dist = getattr(ep, 'dist', None)
    return f'distribution {dist.name} {dist.version}' if dist is not None else 'unknown distribution'


def kinds() -> tuple[str, ...]:
    """The controller kinds there are: the entry points' names and this process's registered
    kinds, sorted."""
    return tuple(sorted(set(_entry_points()) | set(_REGISTERED)))


def controller_class(kind: str) -> type[Controller]:
    """The class of ``kind``, imported from its entry point on first use.

    Raises ConfigError (parameter ``kind``) for an unknown kind (listing the kinds there are), an
    entry point that fails to import (naming it and its distribution) or one that is not a
    :class:`Controller` whose ``kind`` is its name.
    """
    if kind in _REGISTERED:
        return _REGISTERED[kind]
    if kind in _LOADED:
        return _LOADED[kind]
    ep = _entry_points().get(kind)
    if ep is None:
        raise ConfigError('kind', f"unknown controller kind {kind!r} (the kinds: "
                          f"{', '.join(kinds()) or 'none'})")
    where = f'entry point {ep.name} = {ep.value} of {_distribution(ep)} (group {GROUP})'
    try:
        cls = ep.load()
    except Exception as exc:  # noqa: BLE001 - any failure of a plugin's import is reported as one line
        raise ConfigError('kind', f'{where} failed to import: {type(exc).__name__}: '
                          f'{exc}') from None
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise ConfigError('kind', f'{where} is not a subclass of wmr_controllers.interface.Controller')
    if cls.kind != kind:
        raise ConfigError('kind', f'{where}: its class says kind {cls.kind!r}, the entry point '
                          f'{kind!r}')
    _LOADED[kind] = cls
    return cls


def register(cls: type) -> type:
    """Class decorator: make ``cls`` (a :class:`Controller`) a kind in this process, by its
    ``kind`` attribute. Other processes (a controller node of its own) find kinds only through
    the entry points."""
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise ValueError(f'{cls!r} is not a subclass of wmr_controllers.interface.Controller')
    if not cls.kind or not cls.kind.isidentifier():
        raise ValueError(f'controller kind {cls.kind!r} of {cls.__name__} is not a valid name')
    if cls.kind in _REGISTERED or cls.kind in _entry_points():
        raise ValueError(f'controller kind {cls.kind!r} is already registered')
    _REGISTERED[cls.kind] = cls
    return cls


def kind_parameter(default: str = '') -> Param:
    """The ``kind`` parameter: one of the kinds there are (the choices are read when called)."""
    return Param('kind', STRING, default, 'which controller this node runs', choices=kinds())


# What every controller node reads whatever its kind (the node's, not the core's).
NODE_SCHEMA = (
    Param('supervisor_timeout', DOUBLE, 0.5, 'simulated time without a new supervisor state '
          'after which the node stops commanding: no command for a step more than this after the '
          'step at which a new state last came (nor once graph_events reports the supervisor '
          'gone)', 's',
          low=0.0, low_open=True),
)


def controller_schema(kind: str) -> tuple[Param, ...]:
    """Every parameter a controller of ``kind`` reads besides the shared ones: ``kind`` (defaulting
    to ``kind``), the kind's own ``SCHEMA`` and the node's (``NODE_SCHEMA``). ConfigError for an
    unknown kind."""
    return (kind_parameter(kind),) + tuple(controller_class(kind).SCHEMA) + NODE_SCHEMA


def controller_values(raw: Mapping[str, Any], node: str = '', kind: str = '') -> dict[str, Any]:
    """Validate the parameters a controller node receives (``raw``, by dotted name): ``kind`` first
    (``kind`` here is its default), then the kind's own schema and the shared parameters.

    Raises ConfigError naming the node and the parameter (an unknown kind lists the known ones).
    """
    chosen = kind_parameter(kind).check(raw.get('kind', kind), node) if 'kind' in raw or kind else ''
    if not chosen:
        raise ConfigError('kind', f"required: which controller this node runs (one of: "
                          f"{', '.join(kinds())})", node)
    try:
        schema = controller_schema(chosen)
    except ConfigError as exc:
        raise ConfigError(exc.parameter, exc.reason, node) from None
    return validate(schema + SHARED, raw, node, SHARED_NAMES)


def make_controller(values: Mapping[str, Any]) -> Controller:
    """The controller of ``values['kind']`` from the validated values of
    ``controller_schema(kind) + SHARED``, its compiled step ready (``Controller.warm_up``);
    ConfigError for an unknown kind."""
    core = controller_class(values['kind']).from_values(values)
    core.warm_up()
    return core
