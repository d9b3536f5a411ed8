"""The evaluator interface: the kinds, the registry and the base class (see :mod:`squidflow.fields`).

Extension contract: a subclass (in its own module, which imports only this
one) sets ``kind`` (an integer that :func:`squidflow.fields.dispatch.basis_at`
handles), registers itself by name with :func:`register`, and returns from
:meth:`Evaluator.pack` a :class:`Packed` ``(kind, f, a, g, i)`` with ``f`` a 1-D
float64 array, ``a`` a 2-D float64 array, ``g`` a 4-D float64 array and ``i`` a
2-D int64 array (unused ones may be 1-element dummies).  The dispatch must return
(v_c, v_b) at a point exactly as :meth:`CavityFlow.basis_velocity` would
(within the evaluator's documented accuracy).
"""

from __future__ import annotations

import contextlib
from typing import NamedTuple

import numba as nb
import numpy as np

KIND_DIRECT = 0
KIND_GRID = 1
KIND_LINEAR = 2
KIND_GRID_LAZY = 3  # a grid whose leaves are evaluated on first use (single-threaded callers only)
KIND_LOCAL = 4  # near sum plus far series per box, boxes built on first use (single-threaded callers only)
LAZY_KINDS = (KIND_GRID_LAZY, KIND_LOCAL)
"""The kinds whose data the kernel completes as it runs: their kernels run on one thread."""

EVALUATORS: dict[str, type] = {}
"""The evaluator classes by name (``flow.evaluator``), filled by :func:`register`."""


class Packed(NamedTuple):
    """An evaluator's data as the compiled kernels take it.

    One record argument: numba types it by its fields, so every evaluator shares one
    compiled kernel.  Fields an evaluator does not use are 1-element dummies.

    Attributes
    ----------
    kind : int
        One of the ``KIND_*`` constants of :mod:`squidflow.fields.base`: which branch
        of :func:`squidflow.fields.dispatch.basis_at` reads the record.
    f : (n_f,) ndarray of float64
        Scalars: ε (µm), the blob id, the rigid unknowns of the two basis solves, and
        the grid's header.
    a : (n, m) ndarray of float64
        The direct sum's sources (µm) and the forces of both basis solves.
    g : (n_leaves, 11, 11, 4) ndarray of float64
        Grid values of (v_c, v_b) at the nodes of each leaf (µm/s per µm/s of U_C, U_B).
    i : (1, L) ndarray of int64
        The grid's lookup tables.
    """

    kind: int
    f: np.ndarray
    a: np.ndarray
    g: np.ndarray
    i: np.ndarray


def register(name: str):
    def deco(cls):
        cls.name = name
        EVALUATORS[name] = cls
        return cls

    return deco


class Evaluator:
    """Base class of the evaluators: holds the flow and packs its data for the compiled kernels.

    A subclass sets ``kind``, registers itself by name with :func:`register` and
    implements :meth:`pack` (the extension contract is in :mod:`squidflow.fields.base`).

    Parameters
    ----------
    flow : CavityFlow or None
        The solved flow whose basis fields v_c, v_b the evaluator gives.
    """

    name = "abstract"
    kind = -1

    def __init__(self, flow):
        self.flow = flow

    def pack(self) -> Packed:  # pragma: no cover - abstract
        """The evaluator's data for the compiled kernels.

        Returns
        -------
        Packed
            The record :func:`squidflow.fields.dispatch.basis_at` reads.
        """
        raise NotImplementedError

    def pack_lazy(self) -> Packed:
        """:meth:`pack`, or data the kernel may complete as it runs (the lazy grid).

        The caller then runs its kernel under :func:`single_threaded`.

        Returns
        -------
        Packed
            The record; its ``kind`` tells whether the kernel must run on one thread.
        """
        return self.pack()

    def save(self) -> None:
        """Cache what a run evaluated (the lazy grid); nothing for other evaluators."""


@contextlib.contextmanager
def single_threaded(kind: int):
    """A context in which compiled kernels run on one thread if ``kind`` is in :data:`LAZY_KINDS`.

    A lazily filled grid (or the local evaluator's boxes) is written by whichever thread
    first meets a leaf, so its kernels must not run in parallel; other kinds run as they are.

    Parameters
    ----------
    kind : int
        The ``kind`` of the :class:`Packed` record the kernels will read.

    Returns
    -------
    context manager
        Sets numba's thread count to 1 for the block (and back after it) for the
        lazy grid; does nothing for the other kinds.
    """
    if kind not in LAZY_KINDS:
        yield
        return
    n = nb.get_num_threads()
    nb.set_num_threads(1)
    try:
        yield
    finally:
        nb.set_num_threads(n)


def make_evaluator(name: str, flow, cfg=None, **options) -> Evaluator:
    """An evaluator by name (``flow.evaluator``); unknown names list the valid ones.

    Parameters
    ----------
    name : str
        ``"grid"`` or ``"direct"`` (:data:`EVALUATORS`).
    flow : CavityFlow
        The solved flow (:func:`squidflow.build_flow`).
    cfg : Config, optional
        The config whose ``[flow]`` grid settings the grid evaluator uses (required for it).
    **options
        Keyword options of the evaluator, e.g. ``progress`` (a ``progress(done, total)``
        callback of the grid precompute), ``lazy``, ``cache`` or ``cache_dir``.

    Returns
    -------
    Evaluator
        A :class:`DirectEvaluator` or :class:`GridEvaluator`.

    Raises
    ------
    ValueError
        For an unknown name, listing the valid ones.
    """
    if name not in EVALUATORS or name == "linear":
        raise ValueError(f"flow.evaluator: unknown evaluator {name!r}; allowed: {', '.join(repr(e) for e in EVALUATORS if e != 'linear')}")
    return EVALUATORS[name](flow, cfg, **options)
