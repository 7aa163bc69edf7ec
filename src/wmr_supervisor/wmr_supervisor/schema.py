"""The supervisor's fixed parameters (no numba): read by the node, the automaton's loader, and the
scheme files' reader (``wmr_supervisor.schemes``), which the bring-up imports before any node
starts."""
from __future__ import annotations

from wmr_common.params import DOUBLE, STRING, STRING_ARRAY, Param

SUPERVISOR_STATIC_SCHEMA = (
    Param('automaton.initial_mode', STRING, None,
          'Init: the mode active at the first step; one of automaton.modes (required)'),
    Param('automaton.modes', STRING_ARRAY, [],
          'Q: the names of the discrete modes; each needs automaton.mode.<name>.controller'),
    Param('automaton.edges', STRING_ARRAY, [],
          'E: the names of the edges, in declaration order; each needs '
          'automaton.edge.<name>.from/.to/.guard'),
    Param('mlf.abs_tolerance', DOUBLE, 1e-6,
          'MLF condition: a mode may be left when V_end <= V_prev_end + abs_tolerance + '
          'rel_tolerance * |V_prev_end|', low=0.0),
    Param('mlf.rel_tolerance', DOUBLE, 1e-3,
          'MLF condition: relative part of the tolerance (see mlf.abs_tolerance)', low=0.0),
    Param('service_timeout', DOUBLE, 2.0,
          'wall-clock time allowed for each controller transition / reference hold service call',
          's', low=0.0, low_open=True),
)
