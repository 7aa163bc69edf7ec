"""The model's step rules, compiled (numba): the one home of the arithmetic that the plant node, the
offline runner and the batch runner's kernel (``wmr_robustness.kernel``) all run, so that they
agree bit for bit because they run the same machine code, not because one copies the other.

Everything takes plain floats, tuples of floats and float64 arrays. A robot's plant is one row
(:func:`plant_params`, columns ``PP_*``); the state is the 7-tuple of ``wmr_dynamics_sim.model``,
(x, y, phi, theta_r, theta_l, omega_r, omega_l). The controllers' rules are compiled the same way
in ``wmr_controllers.core``.

A function here is called from Python as any function (numba compiles it on first use for the
argument types it sees and caches the machine code next to this file, or in a per-user cache
directory where that is not writable). A division by zero gives inf or NaN, as in numpy, instead
of raising.
"""
from __future__ import annotations

import ast
import hashlib
import importlib.util
import inspect
import math
import os
import types

import numpy as np
from numba import njit

from wmr_common.conventions import wrap_angle

__all__ = ['jit', 'compiled', 'clip', 'wrap', 'coriolis', 'plant_params', 'friction_torque',
           'wheel_accelerations', 'derivative', 'rk4', 'integrate']

_njit = njit(cache=True, error_model='numpy')


def jit(fn):
    """``fn`` compiled by numba (no Python objects, a division by zero inf or NaN as in numpy),
    its machine code cached on disk and valid only while its sources are unchanged.

    numba's own cache checks only the file that defines ``fn``: a compiled function that calls
    one from another file (``wmr_controllers.core`` calls this module's, the batch kernel both)
    would load the machine code of the old callee after an edit there. So each function's cache
    stamp here also holds :attr:`dependency_stamp`: a digest of its own file, of the project
    modules that file imports, and of the stamps of the compiled functions it can call."""
    dispatcher = _njit(fn)
    stamp = _dependency_stamp(fn)
    dispatcher.dependency_stamp = stamp
    cache_file = dispatcher._cache._cache_file  # numba 0.68 (pinned): the index's stamp
    cache_file._source_stamp = (cache_file._source_stamp, stamp)
    return dispatcher


_COMPILED: dict = {}


def compiled(fn):
    """The compiled twin of the plain Python function ``fn``: :func:`jit` of the same code, with
    the plain ``wmr_*`` functions it calls replaced by their compiled twins (recursively).

    For a rule whose Python callers live in processes that do not otherwise load numba (the
    trajectory generator's progress and reference, the monitor's failure rule): they call ``fn``
    itself, the batch kernel calls ``compiled(fn)``, and both run one source. ``fn`` must be
    compilable: plain floats, ints, tuples and arrays, no Python objects."""
    twin = _COMPILED.get(fn)
    if twin is None:
        names = dict(fn.__globals__)
        for name in fn.__code__.co_names:
            callee = names.get(name)
            if (inspect.isfunction(callee) and callee.__module__.startswith('wmr_')
                    and not hasattr(callee, 'py_func')):
                names[name] = compiled(callee)
        plain = types.FunctionType(fn.__code__, names, fn.__name__, fn.__defaults__, fn.__closure__)
        plain.__module__, plain.__qualname__, plain.__doc__ = fn.__module__, fn.__qualname__, fn.__doc__
        twin = _COMPILED[fn] = jit(plain)
    return twin


_FILE_DIGESTS: dict[str, str] = {}


def _file_digest(path: str) -> str:
    if path not in _FILE_DIGESTS:
        with open(path, 'rb') as f:
            _FILE_DIGESTS[path] = hashlib.sha256(f.read()).hexdigest()
    return _FILE_DIGESTS[path]


def _imported_project_files(path: str) -> list[str]:
    """The files of the ``wmr_*`` modules that the module at ``path`` imports from (their
    constants are compiled into its functions)."""
    with open(path, 'rb') as f:
        tree = ast.parse(f.read(), path)
    names = {node.module for node in ast.walk(tree)
             if isinstance(node, ast.ImportFrom) and node.module and node.level == 0}
    names |= {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import)
              for alias in node.names}
    files = []
    for name in sorted(n for n in names if n.split('.')[0].startswith('wmr_')):
        spec = importlib.util.find_spec(name)
        if spec is not None and spec.origin and os.path.isfile(spec.origin):
            files.append(spec.origin)
    return files


def _dependency_stamp(fn) -> str:
    own = inspect.getsourcefile(fn) or ''
    digest = hashlib.sha256(_file_digest(own).encode())
    for path in _imported_project_files(own):
        digest.update(_file_digest(path).encode())
    for stamp in sorted({value.dependency_stamp for value in fn.__globals__.values()
                         if isinstance(getattr(value, 'dependency_stamp', None), str)}):
        digest.update(stamp.encode())
    return digest.hexdigest()


# a plant: wheel radius, c = r / 2b, M_c d, M^-1 (row-major 2x2), whether friction acts, its
# Coulomb level, viscous coefficient and smoothing rate (wmr_dynamics_sim.model.Friction)
(PP_R, PP_C, PP_MD, PP_M00, PP_M01, PP_M10, PP_M11, PP_FRICTION, PP_COUL, PP_VISC,
 PP_SMOOTH) = range(11)
PP_SIZE = 11


@jit
def clip(value, low, high):
    """``value`` within [low, high] (``low`` if it is below, ``high`` if above)."""
    return low if value < low else high if value > high else value


# the angle in [-pi, pi): wmr_common.conventions.wrap_angle, compiled
wrap = compiled(wrap_angle)


@jit
def coriolis(r, c, md, omega_r, omega_l):
    """(C_r, C_l) = C(Theta') of eq. (2) = J^T (-md omega^2, md v omega) for wheel radius ``r``,
    c = r/(2b) and md = M_c d, with v = r/2 (omega_r + omega_l), omega = c (omega_r - omega_l)."""
    v = 0.5 * r * (omega_r + omega_l)
    omega = c * (omega_r - omega_l)
    f_v, f_w = -md * omega * omega, md * v * omega
    return 0.5 * r * f_v + c * f_w, 0.5 * r * f_v - c * f_w


def plant_params(r: float, c: float, md: float, mass_inverse, friction=None) -> np.ndarray:
    """A plant's row (``PP_*``): the robot's r, c and M_c d, M^-1 (2x2), and the friction (an object
    with ``enabled``, ``coulomb``, ``viscous`` and ``coulomb_smoothing``; None: none)."""
    row = np.zeros(PP_SIZE)
    row[PP_R], row[PP_C], row[PP_MD] = r, c, md
    row[PP_M00:PP_M11 + 1] = np.asarray(mass_inverse, dtype=float).ravel()
    if friction is not None and friction.enabled:
        row[PP_FRICTION] = 1.0
        row[PP_COUL], row[PP_VISC] = friction.coulomb, friction.viscous
        row[PP_SMOOTH] = friction.coulomb_smoothing
    return row


@jit
def friction_torque(pp, omega):
    """The friction torque at a wheel turning at ``omega``: -(coulomb tanh(omega / smoothing) +
    viscous omega), zero without friction."""
    if pp[PP_FRICTION] == 0.0:
        return 0.0
    return -(pp[PP_COUL] * math.tanh(omega / pp[PP_SMOOTH]) + pp[PP_VISC] * omega)


@jit
def wheel_accelerations(pp, omega_r, omega_l, tau_r, tau_l):
    """Theta'' = M^-1 (tau + tau_friction - C(Theta'))."""
    c_r, c_l = coriolis(pp[PP_R], pp[PP_C], pp[PP_MD], omega_r, omega_l)
    rhs_r = tau_r + friction_torque(pp, omega_r) - c_r
    rhs_l = tau_l + friction_torque(pp, omega_l) - c_l
    return pp[PP_M00] * rhs_r + pp[PP_M01] * rhs_l, pp[PP_M10] * rhs_r + pp[PP_M11] * rhs_l


@jit
def derivative(pp, s, tau_r, tau_l):
    """s' of the 7-tuple state ``s`` under the wheel torques (tau_r, tau_l)."""
    phi, omega_r, omega_l = s[2], s[5], s[6]
    v = 0.5 * pp[PP_R] * (omega_r + omega_l)
    acc_r, acc_l = wheel_accelerations(pp, omega_r, omega_l, tau_r, tau_l)
    return (v * math.cos(phi), v * math.sin(phi), pp[PP_C] * (omega_r - omega_l), omega_r, omega_l,
            acc_r, acc_l)


@jit
def _axpy(s, a, k):
    return (s[0] + a * k[0], s[1] + a * k[1], s[2] + a * k[2], s[3] + a * k[3], s[4] + a * k[4],
            s[5] + a * k[5], s[6] + a * k[6])


@jit
def rk4(pp, s, tau_r, tau_l, h):
    """One classical Runge-Kutta step of length ``h`` of the state ``s``, the torques constant."""
    k1 = derivative(pp, s, tau_r, tau_l)
    k2 = derivative(pp, _axpy(s, 0.5 * h, k1), tau_r, tau_l)
    k3 = derivative(pp, _axpy(s, 0.5 * h, k2), tau_r, tau_l)
    k4 = derivative(pp, _axpy(s, h, k3), tau_r, tau_l)
    g = h / 6.0
    return (s[0] + g * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
            s[1] + g * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
            s[2] + g * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
            s[3] + g * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
            s[4] + g * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]),
            s[5] + g * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]),
            s[6] + g * (k1[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6]))


@jit
def integrate(pp, s, tau_r, tau_l, h, substeps):
    """``substeps`` RK4 steps of length ``h`` from ``s`` under torques held constant (one control
    period under a zero-order hold)."""
    for _ in range(substeps):
        s = rk4(pp, s, tau_r, tau_l, h)
    return s
