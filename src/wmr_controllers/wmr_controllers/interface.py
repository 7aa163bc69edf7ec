"""The interface of a controller kind (no rclpy): what the controller node, the supervisor's
Lyapunov copies and the offline runner call, whichever package the kind comes from.

A kind is a subclass of :class:`Controller` published under the entry-point group
``wmr_controllers.kinds`` (``wmr_controllers.registry``; docs/architecture.md, "Writing a
controller package"). Its optional needs are class or instance attributes with the defaults here:

* ``needs_wheel_states``: a step's torques need that step's ``/wheel_states`` first (the
  disturbance observer's estimate); the node waits for it before it answers;
* ``needs_path``: a path follower; ``set_path(points)`` gets the poses (x, y) of
  ``/reference_path`` before the first step (the node subscribes to the latched topic, the
  supervisor reads it for its copy, the offline runner gives
  ``trajectories.reference_path_points``);
* ``compiled``: the kind's step as one compiled function, which the batch runner
  (``wmr_robustness.batch``) runs inside its kernel; a kind without it runs in a study through the
  scalar offline runner, with one line that says so.

A compiled step is a module-level function compiled with ``wmr_common.numeric.jit``,

    compiled(params, observer, m, ref, active) -> (V, tau_r, tau_l)

of the instance's ``params`` (a float64 row: ``wmr_controllers.core.controller_params``' columns
first, which the shared disturbance observer and ``core.body_torques`` read, then the kind's own),
``observer`` the state of that observer (``core.O_*``; the caller feeds it with ``core.observe``),
``m`` and ``ref`` the tuples of ``core.measurement`` and ``core.reference``: the Lyapunov function,
and when ``active`` the torques (else zeros). The kind's ``torques`` and ``lyapunov`` call it, so
the nodes, the offline runner and the batch runner run the same machine code. It keeps no state of
its own besides the observer's.

A kind with a state of its own (a path follower, a controller that holds its command between its
ticks: the Nav2 peer) names, beside it, ``compiled_state``: a function of no arguments that gives
the state row (float64) of a run's start. Its compiled step then takes eight arguments,

    compiled(params, observer, state, path, stamp, m, ref, active) -> (V, tau_r, tau_l)

``state`` the row it updates in place, ``path`` the path table (``wmr_controllers.core.path_table``
of ``/reference_path``'s poses: x, y, arc length; no rows for a scheme without a path follower)
and ``stamp`` the step's time [s]. The kind calls it on its own state row; the batch runner keeps
one per run.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar, Mapping, Sequence

from wmr_common.conventions import Measurement, Reference
from wmr_common.params import Param

__all__ = ['Controller']


class Controller(ABC):
    """One controller kind: built from its validated parameters, fed every step's wheel state, asked
    for the torques of the steps it commands and for its Lyapunov function at every step."""

    kind: ClassVar[str] = ''
    """The kind's name: the ``kind`` parameter's value and the entry point's name."""
    SCHEMA: ClassVar[tuple[Param, ...]] = ()
    """Its own parameters, besides ``kind`` and the shared robot / limits / period ones
    (``wmr_common.shared.SHARED``)."""
    needs_wheel_states: bool = False
    needs_path: bool = False
    compiled: ClassVar[Any] = None
    """The compiled step (module docstring), or None."""
    compiled_state: ClassVar[Any] = None
    """For a compiled step with a state: the function giving its state row at a run's start."""

    @classmethod
    @abstractmethod
    def from_values(cls, values: Mapping[str, Any]) -> 'Controller':
        """An instance from the validated values of ``SCHEMA`` and the shared parameters; raises
        ``wmr_common.params.ConfigError`` for values that are valid alone but not together."""

    @abstractmethod
    def describe(self) -> str:
        """One line on its parameters, for the node's start-up line."""

    @abstractmethod
    def observe(self, stamp: float, omega_r: float, omega_l: float,
                applied: tuple[float, float]) -> None:
        """Feed one step's wheel state: the stamp [s], the wheel rates [rad/s] and the torques
        [N m] applied over the period that ended then (``/wheel_states``)."""

    @abstractmethod
    def torques(self, m: Measurement, ref: Reference) -> tuple[float, float]:
        """(tau_r, tau_l) [N m] for the step of measurement ``m`` and reference ``ref``."""

    @abstractmethod
    def lyapunov(self, m: Measurement, ref: Reference) -> float:
        """Its Lyapunov function at this step (the supervisor's ``V.<mode>``)."""

    def warm_up(self) -> None:
        """Run the compiled step once on scratch inputs of the types a step passes, so that numba
        compiles it (or loads it from its cache) now, when the kind is built, and not at the first
        step, which a lockstep plant waits for ``lockstep_timeout`` only. Nothing without a
        compiled step; the instance's own state is not touched."""
        step = type(self).compiled
        params = getattr(self, 'params', None)
        if step is None or params is None:
            return
        import numpy as np  # here: the registry's callers that build no kind do not load numpy

        from .core import O_SIZE, observe, path_table
        observer = np.zeros(O_SIZE)
        observe(params, observer, 0.0, 0.0, 0.0, 0.0, 0.0)
        m, ref = (0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0), (0.0,) * 9
        state = type(self).compiled_state
        if state is None:
            step(params, observer, m, ref, True)
        else:
            step(params, observer, state(), path_table([[0.0, 0.0], [1.0, 0.0]]), 0.0, m, ref,
                 True)

    def set_path(self, points: Sequence[Sequence[float]]) -> None:
        """The reference path (poses (x, y), start to goal); called only when ``needs_path``."""
        raise NotImplementedError(f'controller kind {self.kind!r} does not follow a path')
