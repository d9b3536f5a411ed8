"""The Saltelli sample of a sweep (MODEL.md §6).

:func:`saltelli_sample` is SALib's ``SALib.sample.sobol.sample`` (Saltelli's
extension of a scrambled Sobol' sequence; not the deprecated
``saltelli.sample``) with second-order indices on: N (2D + 2) rows for N base
samples and D parameters, uniform on the problem's bounds.  N must be a power
of 2 (the balance properties of the Sobol' sequence need it) and the scrambling
seed must be non-zero (it is recorded in the sweep manifest).
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

__all__ = ["check_n_base", "check_seed", "n_sets", "saltelli_sample"]


def check_n_base(n_base) -> int:
    """``n_base`` as an int, or ValueError naming ``--n-base`` / ``study.n_base``."""
    ok = isinstance(n_base, (int, np.integer)) and not isinstance(n_base, bool) and n_base >= 1
    if not ok or (int(n_base) & (int(n_base) - 1)) != 0:
        raise ValueError(f"--n-base / study.n_base: bad value {n_base!r}; allowed: a power of 2 "
                         f"(1, 2, 4, ..., 8192 for the full study), the Saltelli scheme needs it")
    return int(n_base)


def check_seed(seed) -> int:
    """``seed`` as an int, or ValueError naming ``--seed`` / ``study.seed``."""
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or not 1 <= seed < 2**63:
        raise ValueError(f"--seed / study.seed: bad value {seed!r}; allowed: an integer 1 .. 2**63 - 1 "
                         f"(non-zero, so that the scrambling is reproducible and recorded)")
    return int(seed)


def n_sets(n_base: int, num_vars: int) -> int:
    """Rows of the second-order Saltelli sample: N (2D + 2)."""
    return n_base * (2 * num_vars + 2)


def saltelli_sample(problem: Mapping[str, Any], n_base: int, seed: int) -> np.ndarray:
    """The sweep's parameter sets, shape (N (2D + 2), D), columns in ``problem["names"]`` order.

    Parameters
    ----------
    problem : SALib problem ``{"num_vars", "names", "bounds"}``
    n_base : N, a power of 2
    seed : non-zero scrambling seed
    """
    from SALib.sample import sobol

    n = check_n_base(n_base)
    s = check_seed(seed)
    X = sobol.sample(dict(problem), n, calc_second_order=True, scramble=True, seed=s)
    return np.ascontiguousarray(X, dtype=np.float64)
