"""A robustness study: which schemes and trajectories to compare, how many perturbed samples, and
the distribution of every perturbation (no rclpy). The file format is documented in
``config/studies/robustness.yaml``.

Sampling: sample i of a study is drawn from its own generator, ``SeedSequence([seed, i, 0])``: one
uniform number u_j and one standard normal z_j for each field j of
:data:`wmr_scenario.perturbation.FIELDS`, in that order, whatever the distributions are. Field j
takes its value from u_j (``uniform``, ``integers``, ``choice``) or z_j (``normal``), so sample i
depends only on the seed and i -- not on how the study is split into batches, nor on how many
samples it has -- and changing one field's distribution leaves every other field's values as they
were. The measurement noise of sample i comes from ``SeedSequence([seed, i, 1])``
(``Perturbation.noise_key``). Each sample is run under every scheme on every trajectory (common
random numbers: the schemes are compared on the same perturbed plants).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from wmr_scenario.perturbation import FIELDS, NOMINAL, Perturbation
from wmr_common.params import YamlFileError, load_yaml_file

__all__ = ['StudyError', 'Distribution', 'Study', 'load_study', 'parse_study']

STUDY_KEYS = ('schemes', 'trajectories', 'samples', 'seed', 'batch_size', 'limit_tolerance',
              'perturbations')
KINDS = ('value', 'uniform', 'normal', 'integers', 'choice')

# The values each field admits: (low, low_open, whole number).
_POSITIVE = (0.0, True, False)
_NON_NEGATIVE = (0.0, False, False)
_ANY = (-math.inf, False, False)
DOMAINS = {name: _POSITIVE for name in FIELDS[:6]}
DOMAINS.update(coulomb_scale=_NON_NEGATIVE, viscous_scale=_NON_NEGATIVE,
               initial_x=_ANY, initial_y=_ANY, initial_yaw=_ANY,
               noise_position=_NON_NEGATIVE, noise_heading=_NON_NEGATIVE,
               noise_speed=_NON_NEGATIVE, noise_yaw_rate=_NON_NEGATIVE,
               noise_wheel_rate=_NON_NEGATIVE, torque_delay=(0.0, False, True),
               torque_bound=_POSITIVE)


class StudyError(ValueError):
    """The study file is missing, unreadable or holds a meaningless value."""


@dataclass(frozen=True)
class Distribution:
    """One field's distribution: ``value`` (fixed), ``uniform`` [low, high], ``normal`` (mean,
    std), ``integers`` [low, high] (each whole number of the range equally likely) or ``choice``
    (each listed value equally likely)."""

    kind: str
    args: tuple

    def draw(self, u: float, z: float) -> float:
        """The value for the uniform number ``u`` in [0, 1) and the standard normal ``z``."""
        a = self.args
        if self.kind == 'value':
            return a[0]
        if self.kind == 'uniform':
            return a[0] + (a[1] - a[0]) * u
        if self.kind == 'normal':
            return a[0] + a[1] * z
        if self.kind == 'integers':
            return int(min(a[0] + math.floor(u * (a[1] - a[0] + 1)), a[1]))
        return a[min(int(u * len(a)), len(a) - 1)]

    @property
    def varies(self) -> bool:
        return not (self.kind == 'value' or (self.kind in ('uniform', 'integers') and
                                             self.args[0] == self.args[1])
                    or (self.kind == 'normal' and self.args[1] == 0.0)
                    or (self.kind == 'choice' and len(set(self.args)) == 1))

    def describe(self) -> str:
        a = self.args
        if self.kind == 'value':
            return f'{a[0]:g}'
        if self.kind == 'normal':
            return f'normal(mean {a[0]:g}, std {a[1]:g})'
        if self.kind == 'choice':
            return 'one of ' + ', '.join(f'{v:g}' for v in a)
        return f'{self.kind} [{a[0]:g}, {a[1]:g}]'


@dataclass(frozen=True)
class Study:
    """A parsed, validated study file."""

    path: str
    schemes: tuple[str, ...]
    trajectories: tuple[str, ...]
    samples: int
    seed: int
    batch_size: int
    limit_tolerance: float
    distributions: dict[str, Distribution] = field(default_factory=dict)

    def sample(self, index: int) -> Perturbation:
        """The perturbation of sample ``index`` (see the module docstring)."""
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, int(index), 0]))
        u = rng.random(len(FIELDS))
        z = rng.standard_normal(len(FIELDS))
        values = {}
        for j, name in enumerate(FIELDS):
            dist = self.distributions.get(name)
            if dist is not None:
                values[name] = dist.draw(float(u[j]), float(z[j]))
        return NOMINAL.replace(noise_key=(self.seed, int(index), 1), **values)

    def samples_of(self, start: int, stop: int) -> list[Perturbation]:
        return [self.sample(i) for i in range(start, stop)]

    def varying(self) -> tuple[str, ...]:
        """The fields whose distribution is not a single value."""
        return tuple(name for name in FIELDS if name in self.distributions
                     and self.distributions[name].varies)


def _fail(path: str, key: str, reason: str):
    raise StudyError(f'study {path}: {key}: {reason}')


def _number(path, key, value, whole=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or math.isnan(value):
        _fail(path, key, f'{value!r} is not a number')
    if whole and (not math.isfinite(value) or int(value) != value):
        _fail(path, key, f'{value!r} is not a whole number')
    return int(value) if whole else float(value)


def _check_domain(path, key, name, value):
    low, low_open, whole = DOMAINS[name]
    if whole and (not math.isfinite(value) or int(value) != value):
        _fail(path, key, f'{value:g} is not a whole number')
    if (value <= low) if low_open else (value < low):
        _fail(path, key, f'{value:g} is out of range (must be {">" if low_open else ">="} {low:g})')


def _distribution(path: str, name: str, spec: Any) -> Distribution:
    key = f'perturbations.{name}'
    whole = DOMAINS[name][2]
    if not isinstance(spec, Mapping):
        spec = {'value': spec}
    if len(spec) != 1 or next(iter(spec)) not in KINDS:
        _fail(path, key, f'expected one of {{{", ".join(k + ": ..." for k in KINDS)}}} or a number '
              f'(got {dict(spec)!r})')
    kind, args = next(iter(spec.items()))
    if kind == 'value':
        args = [args]
    if not isinstance(args, (list, tuple)) or not args:
        _fail(path, key, f'{kind}: expected a list of numbers (got {args!r})')
    args = tuple(_number(path, key, a, whole and kind != 'normal') for a in args)
    if kind in ('uniform', 'normal', 'integers') and len(args) != 2:
        _fail(path, key, f'{kind}: expected two numbers (got {len(args)})')
    if kind == 'integers' and not DOMAINS[name][2]:
        _fail(path, key, 'integers: only for whole-number fields (torque_delay)')
    if kind == 'normal':
        if DOMAINS[name] != _ANY:
            _fail(path, key, 'normal: only for the unbounded fields (initial_x, initial_y, '
                  'initial_yaw); use uniform')
        if not (math.isfinite(args[0]) and math.isfinite(args[1]) and args[1] >= 0.0):
            _fail(path, key, f'normal: mean and std must be finite, std >= 0 (got {list(args)})')
        return Distribution(kind, args)
    if kind in ('uniform', 'integers'):
        if not args[0] <= args[1]:
            _fail(path, key, f'{kind}: low {args[0]:g} is above high {args[1]:g}')
        if kind == 'uniform' and not (math.isfinite(args[0]) and math.isfinite(args[1])):
            _fail(path, key, f'uniform: bounds must be finite (got {list(args)})')
    for a in args:
        if name != 'torque_bound' and not math.isfinite(a):
            _fail(path, key, f'{a!r} is not finite')
        _check_domain(path, key, name, a)
    return Distribution(kind, args)


def parse_study(data: Any, path: str = '<study>', config_dir: str | None = None) -> Study:
    """A :class:`Study` from the loaded YAML ``data``; StudyError naming the key for a bad value.
    With ``config_dir`` the schemes are checked to exist there."""
    if not isinstance(data, Mapping):
        raise StudyError(f'study {path}: expected a mapping of {", ".join(STUDY_KEYS)}')
    unknown = sorted(set(data) - set(STUDY_KEYS))
    if unknown:
        _fail(path, unknown[0], f'unknown key (known: {", ".join(STUDY_KEYS)})')
    for key in ('schemes', 'trajectories', 'samples', 'seed'):
        if key not in data:
            _fail(path, key, 'required key is missing')
    lists = {}
    for key in ('schemes', 'trajectories'):
        value = data[key]
        if not isinstance(value, list) or not value or not all(isinstance(v, (str, int)) and
                                                              not isinstance(v, bool) for v in value):
            _fail(path, key, f'expected a non-empty list of names (got {value!r})')
        names = tuple(str(v) for v in value)
        if len(set(names)) != len(names):
            _fail(path, key, f'a name is listed twice ({list(names)})')
        lists[key] = names
    from wmr_trajectory.trajectories import TRAJECTORY_NAMES
    for name in lists['trajectories']:
        if name not in TRAJECTORY_NAMES:
            _fail(path, 'trajectories', f'unknown trajectory {name!r} (known: '
                  f'{", ".join(TRAJECTORY_NAMES)})')
    if config_dir is not None:
        from wmr_common.params import ConfigError
        from wmr_supervisor.schemes import scheme_file
        for name in lists['schemes']:
            try:
                scheme_file(name, config_dir)
            except ConfigError as exc:
                _fail(path, 'schemes', exc.reason)
    samples = _number(path, 'samples', data['samples'], whole=True)
    if samples < 1:
        _fail(path, 'samples', f'must be >= 1 (got {samples})')
    seed = _number(path, 'seed', data['seed'], whole=True)
    if seed < 0:
        _fail(path, 'seed', f'must be >= 0 (got {seed})')
    batch_size = _number(path, 'batch_size', data.get('batch_size', 256), whole=True)
    if batch_size < 1:
        _fail(path, 'batch_size', f'must be >= 1 (got {batch_size})')
    tolerance = _number(path, 'limit_tolerance', data.get('limit_tolerance', 0.02))
    if not (math.isfinite(tolerance) and tolerance >= 0.0):
        _fail(path, 'limit_tolerance', f'must be finite and >= 0 (got {tolerance!r})')
    perturbations = data.get('perturbations') or {}
    if not isinstance(perturbations, Mapping):
        _fail(path, 'perturbations', 'expected a mapping of field: distribution')
    for name in perturbations:
        if name not in FIELDS:
            _fail(path, f'perturbations.{name}', f'unknown perturbation (known: {", ".join(FIELDS)})')
    distributions = {name: _distribution(path, name, perturbations[name]) for name in FIELDS
                     if name in perturbations}
    return Study(path, lists['schemes'], lists['trajectories'], samples, seed, batch_size,
                 tolerance, distributions)


def load_study(path: str, config_dir: str | None = None) -> Study:
    """Read and validate the study file ``path`` (see :func:`parse_study`)."""
    try:
        data = load_yaml_file(path)
    except YamlFileError as exc:
        raise StudyError(f'study {path}: {exc}') from None
    return parse_study(data, os.fspath(path), config_dir)
