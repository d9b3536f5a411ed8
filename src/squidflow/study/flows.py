"""Flows of studies whose parameters change the geometry, slip or discretisation (MODEL.md §12).

The §6 parameters leave the two basis fields unchanged, so a whole study needs
one flow.  ``geometry.*``, ``cilia.*`` and ``discretisation.*`` parameters do
not: every distinct value of those keys is a new flow.  This module

* groups the sets of a sample by distinct flow (:func:`plan_flows`), and the
  flows by distinct system matrix: a ``cilia.*`` change (slip zero angles)
  leaves the matrix unchanged, so its flows share one LU factorisation and
  cost two back-substitutions each; a ``geometry.*`` or ``discretisation.*``
  change needs a new factorisation;
* solves each distinct flow once, in the driver, before any set runs
  (:func:`prepare_flows`), and caches only its two basis force sets on disk
  (``~/.cache/squidflow/study-flow/<geometry hash>``, ~100 kB; the 400 MB LU of
  a one-off geometry is not kept);
* measures the cost on the first flow (one factorisation, one back-solve, one
  nominal set with the exact evaluator) and estimates the study's cost before
  running it (:func:`estimate_cost`).

One-off flows use the ``direct`` evaluator (the exact regularised-Stokeslet
sum; no accuracy gate to pass).  The ``grid`` evaluator costs a build of
minutes per flow (measured: 242 s for the paper geometry on one loaded core)
against ~2 s per set for ``direct``, so it pays only beyond ~100 sets per
flow, which a study with a continuous flow parameter never has (every set has
its own flow) and a Morris screening has not either (a few sets per flow).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from .. import mrs
from ..cache import ArrayCache
from ..config import FLOW_KEYS, GEOMETRY_SECTIONS, Config
from ..fields import LocalEvaluator, make_evaluator
from ..flow import boundary
from ..flow.basis import CavityFlow, _solution, build_flow, flow_kernel
from ..geometry import build_geometry
from ..transport.batch import simulate_batch
from ..transport.inputs import horizon

__all__ = ["FlowPlan", "estimate_cost", "horizon_ratio", "matrix_key", "oneoff_evaluator", "oneoff_flow", "plan_flows", "prepare_flows", "solve_matrix_group",
           "solve_order", "wall_estimate"]

#: Cache kind of the one-off basis solves.
CACHE_KIND = "study-flow"

_FAC: dict[str, Any] = {}  # matrix key -> Factorisation (at most one kept: each is ~400 MB)
#: GMRES on a one-off flow's new matrix, preconditioned by a nearby LU (:func:`_solve_basis`): the
#: relative tolerance of the preconditioned residual (about the forces' relative error) and the
#: iterations allowed before a new LU is factorised instead (docs/study.md, "Nearby flows").
NEAR_RTOL = 1e-10
NEAR_MAX_ITER = 60


def matrix_key(cfg: Config) -> str:
    """Hash of what determines the system matrix: geometry, discretisation and depth (not the slip)."""
    return cfg.hash(("geometry", "discretisation")) + f"|depth={cfg['flow.depth']!r}"


def _factorisation(cfg: Config, geom, base: Config | None):
    """The LU of ``cfg``'s matrix: the cached one of ``base`` if the matrix is the same, else a new one."""
    key = matrix_key(cfg)
    if key in _FAC:
        return _FAC[key]
    if base is not None and matrix_key(base) == key:
        fac = build_flow(base).factorisation  # the preset's cached LU
    else:
        blob, alpha, free = flow_kernel(cfg)
        fac = mrs.factorise(geom.points, geom.eps, blob=blob, free=free, alpha=alpha)
    _FAC.clear()
    _FAC[key] = fac
    return fac


def _preconditioner(geom, kernel: tuple[str, float, bool], base: Config | None):
    """The LU at hand to precondition GMRES on a new matrix of ``geom`` and ``kernel`` (``flow_kernel``'s
    blob, α, free): the last one factorised, else the base preset's cached one, if it has as many
    unknowns and the same kind of kernel; else None."""
    blob, alpha, free = kernel
    if not _FAC and base is not None:
        b_blob, b_alpha, b_free = flow_kernel(base)
        if (b_blob, b_free, b_alpha > 0) == (blob, free, alpha > 0):
            _FAC[matrix_key(base)] = build_flow(base).factorisation  # the preset's cached LU
    if not _FAC:
        return None
    fac = next(iter(_FAC.values()))
    size = 2 * len(geom.points) + mrs.system.n_rigid(free, alpha)
    same_kind = fac.blob == blob and fac.free == free and (fac.alpha > 0) == (alpha > 0)
    return fac if same_kind and fac.n_unknowns == size else None


def _solve_basis(cfg: Config, geom, base: Config | None, b_c, b_b) -> tuple[Any, Any, dict[str, float]]:
    """The two basis solves of a one-off flow (:func:`_solve_many` of its two boundary velocities)."""
    (sol_c, sol_b), tm = _solve_many(cfg, geom, base, [b_c, b_b])
    return sol_c, sol_b, tm


def _solve_many(cfg: Config, geom, base: Config | None, velocities) -> tuple[list, dict[str, float]]:
    """Solves of one system matrix for several boundary velocities: back-solves on a shared LU when the
    matrix is one already factorised, GMRES preconditioned by a nearby LU (``study.flow_solver =
    "gmres"``) when that converges within ``NEAR_MAX_ITER`` iterations, else a new LU (which then
    preconditions the next)."""
    blob, alpha, free = flow_kernel(cfg)
    tm = {"factorise_s": 0.0, "solve_s": 0.0, "near_s": 0.0, "near_iterations": 0}
    if matrix_key(cfg) not in _FAC and cfg["study.flow_solver"] == "gmres":
        near = _preconditioner(geom, (blob, alpha, free), base)
        if near is not None and matrix_key(cfg) not in _FAC:  # (the base's own matrix: back-solves)
            t0 = time.perf_counter()
            res = mrs.system.solve_near_system(geom.points, geom.eps, blob, free, alpha, list(velocities), near,
                                               NEAR_RTOL, NEAR_MAX_ITER)
            tm["near_s"] = time.perf_counter() - t0
            tm["near_iterations"] = int(sum(res.iterations))
            if res.converged:
                return list(res.solutions), tm
    t0 = time.perf_counter()
    had = matrix_key(cfg) in _FAC
    fac = _factorisation(cfg, geom, base)
    t1 = time.perf_counter()
    sols = [fac.solve(b) for b in velocities]
    tm["factorise_s"] = 0.0 if had else t1 - t0
    tm["solve_s"] = time.perf_counter() - t1
    return sols, tm


def _cached_basis(cfg: Config, geom) -> dict[str, np.ndarray] | None:
    """The cached basis arrays of ``cfg``'s flow, or None (none, or of another number of points)."""
    arrays = ArrayCache(CACHE_KIND, cfg.geometry_hash()).load("basis")
    if arrays is not None and arrays["forces_c"].shape != geom.points.shape:
        return None
    return arrays


def _arrays(sol_c, sol_b) -> dict[str, np.ndarray]:
    """What the basis cache keeps of a flow: both force sets and rigid unknowns."""
    return {"forces_c": sol_c.forces, "forces_b": sol_b.forces,
            "rigid_c": np.r_[sol_c.translation, sol_c.rotation], "rigid_b": np.r_[sol_b.translation, sol_b.rotation]}


def solve_matrix_group(cfgs, base: Config | None = None, *, timings: dict | None = None) -> int:
    """Solve and cache the uncached flows among ``cfgs``, which share one system matrix (they differ in
    the slip only, :func:`matrix_key`): one assembly, the breathing field once (it does not depend on
    the slip) and the cilia field of each flow, in one call of :func:`_solve_many`.  The results are
    those of :func:`oneoff_flow` for each flow, bit for bit (unless GMRES fails on one of them: then the
    new LU solves them all).  Returns the number of flows solved."""
    todo = []
    for c in cfgs:
        geom = build_geometry(c)
        if _cached_basis(c, geom) is None:
            todo.append((c, geom))
    if not todo:
        return 0
    keys = {matrix_key(c) for c, _ in todo}
    if len(keys) != 1:
        raise ValueError(f"solve_matrix_group: the flows have {len(keys)} different system matrices; expected one")
    c0, g0 = todo[0]
    _, alpha, _ = flow_kernel(c0)
    b_b = boundary.inlet_boundary(g0, alpha)
    b_cs = [boundary.cilia_boundary(g, c["cilia.slip_offset"]) for c, g in todo]
    sols, tm = _solve_many(c0, g0, base, [b_b, *b_cs])
    for (c, _), sol_c in zip(todo, sols[1:]):
        ArrayCache(CACHE_KIND, c.geometry_hash()).store("basis", _arrays(sol_c, sols[0]))
    if timings is not None:
        timings.update(tm)
    return len(todo)


def oneoff_flow(cfg: Config, base: Config | None = None, *, timings: dict | None = None):
    """The CavityFlow of ``cfg`` from the basis cache, or solved now (and cached).

    ``timings`` (a dict) receives ``factorise_s``, ``solve_s``, ``near_s`` and ``near_iterations``
    (the GMRES solve, :func:`_solve_basis`) when something is computed.
    """
    geom = build_geometry(cfg)
    blob, alpha, free = flow_kernel(cfg)
    b_c = boundary.cilia_boundary(geom, cfg["cilia.slip_offset"])
    b_b = boundary.inlet_boundary(geom, alpha)
    key = cfg.geometry_hash()
    arrays = _cached_basis(cfg, geom)
    status = "hit" if arrays is not None else "miss"
    if arrays is None:
        sol_c, sol_b, tm = _solve_basis(cfg, geom, base, b_c, b_b)
        arrays = _arrays(sol_c, sol_b)
        ArrayCache(CACHE_KIND, key).store("basis", arrays)
        if timings is not None:
            timings.update(tm)
    return CavityFlow(geometry=geom, cilia=_solution(geom, blob, arrays, "c", alpha),
                      inlet=_solution(geom, blob, arrays, "b", alpha), b_c=b_c, b_b=b_b, free=free,
                      convention=cfg["breathing.convention"], config_hash=key, cache_status=status)


@dataclass
class FlowPlan:
    """Distinct flows of a sample: ``flows[geometry hash] = (overrides, n_sets)``, grouped by matrix."""

    base_key: str
    flows: dict[str, tuple[dict[str, float], int]] = field(default_factory=dict)
    matrices: dict[str, list[str]] = field(default_factory=dict)  # matrix key -> geometry hashes
    n_sets_base: int = 0
    #: the mean over the one-off sets of their metric horizon over the nominal one (T ∝ 1/ω when
    #: ``transport.horizon = "cycles"`` and ω is sampled): a set's cost grows with its horizon
    horizon_ratio: float = 1.0

    @property
    def n_oneoff_sets(self) -> int:
        return sum(n for _, n in self.flows.values())


def plan_flows(cfg: Config, table, samples: np.ndarray) -> FlowPlan:
    """Group the rows of ``samples`` by the flow they need (the base flow or a one-off one)."""
    flow_cols = [j for j, p in enumerate(table.parameters) if p.kind == "flow"]
    plan = FlowPlan(base_key=cfg.geometry_hash())
    if not flow_cols:
        plan.n_sets_base = len(samples)
        return plan
    seen: dict[tuple, str] = {}
    counts: dict[str, int] = {}
    over_of: dict[str, dict[str, float]] = {}
    oneoff = np.zeros(len(samples), dtype=bool)
    for r, row in enumerate(samples):
        sig = tuple(row[flow_cols])
        if sig not in seen:
            over = {k: v for k, v in table.overrides(row).items() if k.partition(".")[0] in
                    GEOMETRY_SECTIONS or k in FLOW_KEYS}
            c = cfg.with_overrides(over)
            gk = c.geometry_hash()
            seen[sig] = gk
            over_of[gk] = over
            if gk != plan.base_key:
                plan.matrices.setdefault(matrix_key(c), [])
                if gk not in plan.matrices[matrix_key(c)]:
                    plan.matrices[matrix_key(c)].append(gk)
        gk = seen[sig]
        if gk == plan.base_key:
            plan.n_sets_base += 1
        else:
            counts[gk] = counts.get(gk, 0) + 1
            oneoff[r] = True
    plan.flows = {gk: (over_of[gk], n) for gk, n in counts.items()}
    plan.horizon_ratio = horizon_ratio(cfg, table, samples[oneoff])
    return plan


def oneoff_evaluator(flow: CavityFlow, cfg: Config):
    """The velocity evaluator of a one-off flow, by ``study.oneoff_evaluator``.

    Parameters
    ----------
    flow : CavityFlow
        The one-off flow.
    cfg : Config
        Its config.

    Returns
    -------
    Evaluator
        "local" (the near sum and far series of :mod:`squidflow.fields.local`) where the setting
        asks for it and the flow's kernel allows it (2D Stokes); else the exact "direct" sum.
    """
    name = cfg["study.oneoff_evaluator"]
    if name == "local" and not LocalEvaluator.supports(flow):
        name = "direct"
    return make_evaluator(name, flow, cfg)


def horizon_ratio(cfg: Config, table, rows: np.ndarray) -> float:
    """The mean of T(row) / T(nominal) over ``rows`` of a study sample (:func:`squidflow.transport.inputs.horizon`:
    ω_nominal / ω when the horizon is ``horizon_cycles`` breath cycles and ω is one of the table's
    parameters, else 1)."""
    if "omega" not in table.names or not len(rows):
        return 1.0
    omega = np.asarray(rows, dtype=float)[:, list(table.names).index("omega")]
    return float(np.mean([horizon(cfg, w) for w in omega]) / horizon(cfg, cfg["nominal.omega"]))


def _cached(gk: str) -> bool:
    return ArrayCache(CACHE_KIND, gk).load("basis") is not None


def estimate_cost(cfg: Config, plan: FlowPlan, *, measure: bool = True) -> dict[str, Any]:
    """Measured cost of the one-off flows of ``plan`` (CPU seconds, one process).

    Solves the first uncached flow (kept in the cache: the work is not lost),
    times its factorisation and back-solves, and two nominal sets on one fresh evaluator of
    :func:`oneoff_evaluator` (the first pays what the evaluator builds on a new flow, ``build_s`` =
    its time less the second's, ``set_s``); then

        estimate = (new matrices) × factorise_s + (new flows) × solve_s
                   + ((one-off sets) × set_s + (flows) × build_s) × horizon_ratio

    (with GMRES on a nearby LU, ``near_s`` per new flow instead of the first two terms).  ``set_s`` is
    the nominal set's; a set's cost grows with its horizon, so it is scaled by the plan's
    :attr:`FlowPlan.horizon_ratio`.  The solves (``flow_seconds``) run in the driver one after the
    other, the sets (``set_seconds``) in the workers: :func:`wall_estimate`.
    """
    todo = [gk for gk in plan.flows if not _cached(gk)]
    todo_set = set(todo)
    new_matrices = sum(1 for gks in plan.matrices.values() if any(g in todo_set for g in gks))
    out: dict[str, Any] = {"distinct_flows": len(plan.flows), "flows_to_solve": len(todo),
                           "matrices_to_factorise": new_matrices, "oneoff_sets": plan.n_oneoff_sets,
                           "base_sets": plan.n_sets_base}
    if not plan.flows or not measure:
        out.update(seconds=0.0)
        return out
    t_fac = t_solve = None
    chain = [g for mk in solve_order(plan) for g in plan.matrices[mk] if g in todo_set]
    first = chain[0] if chain else next(iter(plan.flows))
    over = plan.flows[first][0]
    c = cfg.with_overrides(over)
    tm: dict[str, float] = {}
    flow = oneoff_flow(c, cfg, timings=tm)
    if tm:
        t_fac, t_solve = tm["factorise_s"], tm["solve_s"]
    n_measured = 1 if tm else 0
    if tm.get("factorise_s") and cfg["study.flow_solver"] == "gmres" and len(chain) > 1:
        # the first flow made the LU that preconditions the next: time the next one as the rest will go
        tm2: dict[str, float] = {}
        oneoff_flow(cfg.with_overrides(plan.flows[chain[1]][0]), cfg, timings=tm2)
        n_measured = 2
        if tm2.get("near_s") and not tm2.get("factorise_s"):
            tm.update(near_s=tm2["near_s"], near_iterations=tm2["near_iterations"])
    near = bool(tm.get("near_s")) and cfg["study.flow_solver"] == "gmres"
    P = np.array([[c["nominal.U_B"], c["nominal.omega"], c["nominal.U_C"], c["nominal.Y0"]]])
    # a one-bacterium set first, so that the times below are the sets' and not numba's compilation
    simulate_batch(c.with_overrides({"transport.n_bacteria": 1}), P, flow=flow, evaluator=oneoff_evaluator(flow, c))
    ev = oneoff_evaluator(flow, c)  # fresh: its first set pays what the evaluator builds on a new flow
    t0 = time.perf_counter()
    simulate_batch(c, P, flow=flow, evaluator=ev)
    t_first = time.perf_counter() - t0
    t0 = time.perf_counter()
    simulate_batch(c, P, flow=flow, evaluator=ev)
    t_set = time.perf_counter() - t0
    t_build = max(0.0, t_first - t_set)  # per flow: the local evaluator's boxes (about 0 for direct)
    if t_fac is None or t_fac == 0.0:
        t_fac = None
    out.update(factorise_s=t_fac, solve_s=t_solve, set_s=t_set, build_s=t_build, evaluator=type(ev).__name__)
    if isinstance(ev, LocalEvaluator):
        out["local_levels"] = int(ev.settings["local_levels"])
    remaining_matrices = max(0, new_matrices - (n_measured if tm.get("factorise_s") or near else 0))
    remaining_flows = max(0, len(todo) - n_measured)
    fac_s = t_fac if t_fac is not None else 0.0
    if near:  # GMRES on a nearby LU (study.flow_solver = "gmres"), a matrix's flows in one solve
        out.update(near_s=tm["near_s"], near_iterations=tm["near_iterations"])
        solved = {first, chain[1]} if n_measured == 2 else {first}
        solves = _grouped_solves(plan, todo_set - solved, tm["near_s"], t_solve or 0.0)
    else:
        solves = remaining_matrices * (fac_s if fac_s else 0.0) + remaining_flows * (t_solve or 0.0)
    sets = (plan.n_oneoff_sets * t_set + len(plan.flows) * t_build) * plan.horizon_ratio
    est = solves + sets
    out.update(flow_seconds=solves, set_seconds=sets, horizon_ratio=plan.horizon_ratio)
    if remaining_matrices and not fac_s and not near:  # the first flow shared a cached LU
        out["note"] = "factorisation time not measured (the first flow reused a cached LU)"
    out["seconds"] = est
    solve_per_flow = tm["near_s"] if near else \
        (fac_s * max(new_matrices, 1) / max(len(todo), 1) if todo else 0.0) + (t_solve or 0.0)
    out["seconds_per_flow"] = solve_per_flow + sets / max(len(plan.flows), 1)
    return out


def _grouped_solves(plan: FlowPlan, left: set, near_s: float, pair_s: float) -> float:
    """The solves of the flows ``left`` (geometry hashes) of ``plan`` when each matrix's flows are solved
    together (:func:`solve_matrix_group`).

    ``near_s`` is a measured GMRES solve of one flow: an assembly and two right-hand sides, taken as a
    third each, so a new matrix with s uncached flows costs (2 + s) near_s / 3 (the breathing field
    once, the cilia field of each); on a matrix already factorised, (s + 1) back-solves of
    ``pair_s`` / 2."""
    unit = near_s / 3.0
    total = 0.0
    for mk, gks in plan.matrices.items():
        n = sum(1 for g in gks if g in left)
        if n:
            total += (n + 1) * pair_s / 2.0 if mk in _FAC else (2 + n) * unit
    return total


def wall_estimate(est: dict[str, Any], workers: int, chunks: int | None = None) -> float:
    """The wall time of :func:`estimate_cost`'s estimate: the flow solves run one after the other in the
    driver, the sets on min(workers, chunks) processes at once."""
    parallel = max(1, min(int(workers), int(chunks)) if chunks is not None else int(workers))
    if "flow_seconds" not in est:
        return est.get("seconds", 0.0) / parallel
    return est["flow_seconds"] + est["set_seconds"] / parallel


def solve_order(plan: FlowPlan) -> list[str]:
    """The matrices of ``plan`` in the order to solve them: a nearest-neighbour chain through their
    override values (each key scaled by its spread over the plan), from the one nearest the base, so
    that each new matrix is close to the one whose LU preconditions it (:func:`_solve_basis`)."""
    keys = list(plan.matrices)
    if len(keys) < 3:
        return keys
    names = sorted({k for gks in plan.matrices.values() for gk in gks for k in plan.flows[gk][0]})
    first = {mk: plan.flows[plan.matrices[mk][0]][0] for mk in keys}

    def numeric(n):  # a key's values as numbers (a text value, e.g. a file name: its rank)
        vals = [first[mk].get(n) for mk in keys]
        try:
            return [np.nan if v is None else float(v) for v in vals]
        except (TypeError, ValueError):
            rank = {v: i for i, v in enumerate(sorted({str(v) for v in vals}))}
            return [float(rank[str(v)]) for v in vals]

    x = np.array([numeric(n) for n in names]).T.reshape(len(keys), len(names))
    x = np.nan_to_num(x - np.nanmin(x, axis=0), nan=0.0)
    spread = x.max(axis=0)
    x = x / np.where(spread > 0, spread, 1.0)
    centre = np.median(x, axis=0)
    left = list(range(len(keys)))
    at = int(np.argmin(((x - centre) ** 2).sum(axis=1)))  # the base preset sits mid-range
    order = []
    while left:
        left.remove(at)
        order.append(at)
        if left:
            rest = np.array(left)
            at = int(rest[np.argmin(((x[rest] - x[at]) ** 2).sum(axis=1))])
    return [keys[i] for i in order]


def prepare_flows(cfg: Config, plan: FlowPlan, log: Callable[[str], None] = lambda m: None) -> dict[str, Any]:
    """Solve and cache every distinct one-off flow of ``plan``: matrix by matrix in :func:`solve_order`, the
    flows of each matrix together (:func:`solve_matrix_group`: one assembly, the breathing field once)."""
    t0 = time.perf_counter()
    done = 0
    total = len(plan.flows)
    for mk in solve_order(plan):  # the flows of one matrix in one solve (solve_matrix_group)
        solve_matrix_group([cfg.with_overrides(plan.flows[gk][0]) for gk in plan.matrices[mk]], cfg)
        done += len(plan.matrices[mk])
        log(f"flows: {done} of {total} ready ({time.perf_counter() - t0:.0f} s)")
    _FAC.clear()
    return {"flows": total, "seconds": time.perf_counter() - t0}


def describe_cost(est: dict[str, Any], workers: int, chunks: int | None = None) -> str:
    """One line for the log (``chunks``: the sweep's chunk files, which bound the processes at work)."""
    if not est.get("distinct_flows"):
        return "no flow-changing parameters: one flow for every set"
    parts = [f"{est['distinct_flows']} distinct flows ({est['flows_to_solve']} to solve, "
             f"{est['matrices_to_factorise']} new matrices), {est['oneoff_sets']} sets on one-off flows"]
    if est.get("set_s") is not None:
        fac = f"{est['factorise_s']:.1f} s per factorisation, " if est.get("factorise_s") else ""
        if est.get("near_s"):
            fac = f"{est['near_s']:.2f} s per new matrix by GMRES on a nearby LU ({est['near_iterations']} iterations), "
        ratio = est.get("horizon_ratio", 1.0)
        horizon = f" × {ratio:.2f} for the sample's horizons" if ratio != 1.0 else ""
        local = est.get("evaluator") == "LocalEvaluator"
        name = "direct evaluator"
        if local:
            levels = est.get("local_levels", 1)
            name = f"local evaluator, {levels} level{'s' if levels != 1 else ''} of boxes"
        build = f" + {est['build_s']:.2f} s per flow to build it" if est.get("build_s") and local else ""
        parts.append(f"measured {fac}{(est.get('solve_s') or 0):.2f} s per back-solve pair, "
                     f"{est['set_s']:.3f} s per nominal set{build}{horizon} ({name})")
        busy = max(1, min(workers, chunks) if chunks is not None else workers)
        parts.append(f"estimate {est['seconds']:.0f} CPU s (~{wall_estimate(est, workers, chunks):.0f} s wall: "
                     f"the solves in this process, the sets on {busy} worker(s))")
    return "; ".join(parts)


def _json(est: dict) -> str:  # pragma: no cover - debugging aid
    return json.dumps(est, indent=1)
