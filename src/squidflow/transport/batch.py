"""Many parameter sets in one compiled call (the sweep's engine).

:func:`simulate_batch` integrates every (parameter set, bacterium) pair as an
independent task in one parallel compiled call (``transport.integration =
"independent"``), or every parameter set as one coupled system, in parallel over
sets (``"coupled"``).  Only the metrics are kept.  Each task's arithmetic is
independent of the others, so the results do not depend on the number of
threads or on how the sets are split into batches (tests check this).
"""

from __future__ import annotations

import time

import numba as nb
import numpy as np

from ..config import Config
from ..fields import Evaluator, single_threaded
from ..flow import breathing
from ..flow.basis import CavityFlow
from . import integrator as I
from .ensemble import simulate_motile_batch
from .inputs import checked_starts, horizon, kernel_setup, sample_times, validate_batch_params
from .results import BatchResult

__all__ = ["simulate_batch"]


@nb.njit(parallel=True, cache=True)
def _coupled_sets(starts, params4, field, contact, control, metrics, pos, ev, res_f, res_i, bad, track):
    """One coupled system per set, sets in parallel; starts (s, n, 2), params4 (s, 4) U_B, U_C, w, T;
    the records as for :func:`squidflow.transport.integrator.integrate_coupled`."""
    for q in nb.prange(starts.shape[0]):
        r = I.integrate_coupled(starts[q], params4[q, 0], params4[q, 1], params4[q, 2], params4[q, 3],
                                field, contact, control, metrics, pos[q], ev[q], res_f[q], res_i[q], track, False)
        bad[q] = r[3]


def simulate_batch(
    cfg: Config,
    params,
    *,
    flow: CavityFlow,
    evaluator: Evaluator | None = None,
) -> BatchResult:
    """τ_tot and τ_max for each row of ``params`` (columns U_B, omega, U_C, Y0).

    One compiled call for every bacterium of every set; metrics only (no trajectories).
    With ``motility.enabled`` the ensemble path runs instead
    (``squidflow.transport.ensemble.simulate_motile_batch``, MODEL.md §11).

    Parameters
    ----------
    cfg : Config
        The validated config (its transport, metrics and breathing settings).
    params : (n, 4) array_like
        Parameter sets: columns U_B (µm/s), omega, U_C (µm/s), Y0 (µm).
    flow : CavityFlow
        The solved flow of ``cfg``.
    evaluator : Evaluator, optional
        The velocity evaluator (default: the one named by ``flow.evaluator``).

    Returns
    -------
    BatchResult
        τ_tot and τ_max (s) per set, with a status per set: a failed set is reported,
        never dropped (a :class:`~squidflow.transport.MotileBatchResult` with motility).
    """
    if cfg["motility.enabled"]:
        return simulate_motile_batch(cfg, params, flow=flow, evaluator=evaluator)
    t0 = time.perf_counter()
    P = validate_batch_params(params)
    tr, met, field, contact, control, zone = kernel_setup(cfg, flow, evaluator)
    n_sets, nb_ = len(P), tr["n_bacteria"]
    conv = cfg["breathing.convention"]
    T = np.array([horizon(cfg, om) for om in P[:, 1]])
    w = np.array([breathing.angular_rate(om, conv) for om in P[:, 1]])
    starts = checked_starts(cfg, flow, P[:, 3])

    sampled = met["method"] == "sampled"
    if sampled:
        sample_t = sample_times(T.max(), met["sample_interval"])
    else:
        sample_t = np.zeros(0)
    metrics = zone.settings(sample_t)
    params4 = np.c_[P[:, 0], P[:, 2], w, T]
    res_f = np.zeros((n_sets, nb_, 3))
    res_i = np.zeros((n_sets, nb_, 6), dtype=np.int64)
    ev_buf = np.zeros((n_sets, nb_, 0))
    if tr["integration"] == "coupled":  # sampled counters on the fly: no positions kept
        pos = np.zeros((n_sets, nb_, 0, 2))
        bad = np.full(n_sets, -1, dtype=np.int64)
        with single_threaded(field.kind):  # an evaluator filled as it runs is written by one thread
            _coupled_sets(starts, params4, field, contact, control, metrics, pos, ev_buf, res_f, res_i, bad,
                          not sampled)
    else:
        task_params = np.repeat(params4, nb_, axis=0)
        pos = np.zeros((n_sets * nb_, 0, 2))
        with single_threaded(field.kind):
            I.integrate_tasks(starts.reshape(-1, 2), task_params, field, contact, control, metrics, False, pos,
                              ev_buf.reshape(n_sets * nb_, 0), res_f.reshape(-1, 3), res_i.reshape(-1, 6),
                              not sampled)

    dt = met["sample_interval"]
    if sampled:  # the integrator's on-the-fly counters (both modes)
        total = res_i[:, :, 0] * dt
        runs = res_i[:, :, 1] if met["streak_bug"] else np.maximum(res_i[:, :, 1], res_i[:, :, 2])
        longest = runs * dt
    else:
        total, longest = res_f[:, :, 0], res_f[:, :, 1]
    status_b = res_i[:, :, 5]
    tau_tot = total.mean(axis=1)
    tau_max = longest.max(axis=1)
    status = np.zeros(n_sets, dtype=np.int64)
    messages = [""] * n_sets
    for s in np.flatnonzero((status_b != 0).any(axis=1)):
        b = int(np.flatnonzero(status_b[s] != 0)[0])
        status[s] = status_b[s, b]
        messages[s] = (f"bacterium {b} (start x = {starts[s, b, 0]:.3f} µm): "
                       f"{I.STATUS_TEXT[int(status_b[s, b])]} at t = {res_f[s, b, 2]:.6g} s")
        tau_tot[s] = np.nan
        tau_max[s] = np.nan
    return BatchResult(params=P, tau_tot_s=tau_tot, tau_max_s=tau_max, horizon_s=T,
                       n_steps=res_i[:, :, 3].sum(axis=1) if tr["integration"] != "coupled" else res_i[:, 0, 3],
                       status=status, message=messages, seconds=time.perf_counter() - t0)
