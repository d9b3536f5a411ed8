"""Velocity evaluators for the two basis fields v_c, v_b, behind one interface.

An evaluator packs its data into a fixed record of arrays, :class:`Packed`
``(kind, f, a, g, i)``, that the compiled integrator passes to :func:`squidflow.fields.dispatch.basis_at`;
one compiled integrator therefore serves every evaluator.

- ``"direct"``: the exact sum over every Stokeslet (the reference);
- ``"grid"``: cubic interpolation on a refined precomputed grid (the default;
  ``lazy=True`` evaluates its leaves on first use, for single runs);
- ``"local"``: the exact sum over nearby sources plus a far-field series per box,
  built on first use (for flows that few sets use: a study's one-off flows).

Modules, bottom to top: :mod:`~squidflow.fields.base` (the interface, the kinds,
the registry); one module per evaluator with its compiled kernel
(:mod:`~squidflow.fields.direct`, :mod:`~squidflow.fields.grid`,
:mod:`~squidflow.fields.linear`, an analytic one for tests), each importing only
``base`` (the grid also the direct sum it falls back to);
:mod:`~squidflow.fields.dispatch` (:func:`basis_at` over every kind, and
:func:`basis` at many points) and :mod:`~squidflow.fields.gradients` (the
velocity gradients of the motile path).
"""

from .base import EVALUATORS, Evaluator, Packed, make_evaluator, single_threaded
from .direct import DirectEvaluator
from .dispatch import basis
from .grid import GridEvaluator
from .linear import LinearEvaluator
from .local import LocalEvaluator

__all__ = ["EVALUATORS", "DirectEvaluator", "Evaluator", "GridEvaluator", "LinearEvaluator", "LocalEvaluator", "Packed", "basis",
           "make_evaluator", "single_threaded"]
