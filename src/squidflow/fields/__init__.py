"""Velocity evaluators for the two basis fields v_c, v_b, behind one interface.

An evaluator packs its data into a fixed tuple of arrays ``(kind, f, a, g, i)``
that the compiled integrator passes to :func:`squidflow.fields.base.basis_at`;
one compiled integrator therefore serves every evaluator.

- ``"direct"``: the exact sum over every Stokeslet (the reference);
- ``"grid"``: cubic interpolation on a refined precomputed grid (the default;
  ``lazy=True`` evaluates its leaves on first use, for single runs).
"""

from .base import EVALUATORS, Evaluator, make_evaluator, single_threaded
from .direct import DirectEvaluator
from .grid import GridEvaluator

__all__ = ["EVALUATORS", "DirectEvaluator", "Evaluator", "GridEvaluator", "make_evaluator", "single_threaded"]
