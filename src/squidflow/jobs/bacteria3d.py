"""``squidflow bacteria3d``: the bacteria's metrics in the 3D cavity against the two 2D models (docs/3d.md).

For each depth h (µm), with the 3D cavity of ``squidflow compare3d`` (the same spacing
rule, ``max_unknowns``):

* **3D**: :func:`squidflow.transport3d.simulate3d` on the gated tricubic grid
  (``transport3d.*``; the gate of ``squidflow run --dims 3`` must pass, else the depth
  is reported as not gated and its numbers are not results), bacteria seeded at the
  heights ``transport3d.heights``;
* **2D Stokes**: :func:`squidflow.transport.simulate` with ``flow.depth = inf`` (MODEL.md §3);
* **Brinkman**: the same with ``flow.depth = h`` (MODEL.md §14).

The 2D runs use the exact ``direct`` evaluator (no gate to pass; a few seconds each).
Each model's τ_tot and τ_max at the nominal parameters, the 3D ones also per
seeding height.

**The screening** (``--morris-depth``): a Morris screening (SALib, ``study.morris_levels``
levels, ``r`` trajectories, ``study.seed``) of the four §6 parameters with their
``[study]`` ranges, on the same sample in the three models at that depth: μ*, μ and σ of
τ_tot and τ_max, and the ranking by μ*.

Outputs in ``OUT``::

    OUT/h-<h>/bacteria.json   one depth (kept when re-run with the same config and settings)
    OUT/morris-h-<h>.json     the screening
    OUT/bacteria3d.json, index.md
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Sequence

import numpy as np

from ..config import Config
from ..progress import stage
from .compare3d import _label, _spacing_for
from .run3d import GATE_DISTANCE_FACTOR, GATE_THRESHOLD

__all__ = ["bacteria3d_job"]

MODELS = ("3d", "stokes", "brinkman")


def _models(cfg: Config, depth: float, max_unknowns: int):
    """The 3D config (spacing by the compare3d rule) and the two 2D configs at ``depth``."""
    c3, spacing, n_unknowns = _spacing_for(cfg.with_overrides({"flow.depth": float(depth)}), max_unknowns)
    stokes = cfg.with_overrides({"flow.depth": math.inf})
    brinkman = cfg.with_overrides({"flow.depth": float(depth)})
    return c3, spacing, n_unknowns, stokes, brinkman


def _runners(cfg: Config, depth: float, max_unknowns: int, gate_points: int, verbose: bool):
    """The three models at ``depth`` as ``run(params) -> (τ_tot, τ_max, extra)``, and what was built."""
    from ..fields import make_evaluator
    from ..flow import build_flow
    from ..flow3d.grid import grid_gate
    from ..transport import simulate
    from ..flow3d import build_flow3d
    from ..transport3d import build_grid, simulate3d

    c3, spacing, n_unknowns, c_s, c_b = _models(cfg, depth, max_unknowns)
    t0 = time.perf_counter()
    with stage(f"3D flow at h = {depth:g} µm ({n_unknowns:,} unknowns, spacing {spacing:g} µm; or the cache)",
               verbose):
        flow3 = build_flow3d(c3)
    t1 = time.perf_counter()
    with stage("its grid (the cell sum; or the cache)", verbose):
        grid = build_grid(c3, flow3)
    t2 = time.perf_counter()
    gate = grid_gate(flow3, grid, n_points=gate_points, distance=GATE_DISTANCE_FACTOR * flow3.surface.spacing,
                     threshold=GATE_THRESHOLD)
    t3 = time.perf_counter()
    flows2 = {}
    for name, c in (("stokes", c_s), ("brinkman", c_b)):
        f = build_flow(c)
        flows2[name] = (c, f, make_evaluator("direct", f, c))
    t4 = time.perf_counter()

    def run3(params):
        r = simulate3d(c3, flow3, grid=grid, params=params)
        return r.tau_tot_s, r.tau_max_s, {"per_height": r.per_height()}

    def run2(name):
        c, f, ev = flows2[name]

        def run(params):
            r = simulate(c, flow=f, params=params, evaluator=ev)
            return r.tau_tot_s, r.tau_max_s, {}
        return run

    built = {"spacing3d_um": spacing, "n_unknowns": n_unknowns, "grid_gate": gate,
             "grid": {"shape_nz_ny_nx": list(grid.shape), "step_um": grid.step.tolist(), "build_s": grid.build_s,
                      "cache_status": grid.cache_status, "sum": c3["transport3d.grid_sum"],
                      "near": c3["transport3d.grid_near"]},
             "flow3d_cache_status": flow3.cache_status, "flow3d_timings": flow3.timings,
             "timing_s": {"flow3d": t1 - t0, "grid": t2 - t1, "gate": t3 - t2, "flows2d": t4 - t3}}
    return {"3d": run3, "stokes": run2("stokes"), "brinkman": run2("brinkman")}, built


def _depth(cfg: Config, depth: float, *, max_unknowns: int, gate_points: int, verbose: bool) -> tuple[dict, dict]:
    runners, built = _runners(cfg, depth, max_unknowns, gate_points, verbose)
    out = {"depth_um": float(depth), "config_hash": cfg.hash(), **built, "models": {}}
    for name in MODELS:
        t0 = time.perf_counter()
        tau_tot, tau_max, extra = runners[name](None)
        out["models"][name] = {"tau_tot_s": tau_tot, "tau_max_s": tau_max, **extra,
                               "run_s": time.perf_counter() - t0}
    out["gated"] = bool(built["grid_gate"]["passed"])
    return out, runners


def _morris(cfg: Config, runners: dict, depth: float, r: int, verbose: bool) -> dict:
    from ..study.methods import method_indices
    from ..study.parameters import study_table
    from ..study.sampling import method_sample

    table = study_table(cfg)
    problem = table.problem()
    levels = int(cfg["study.morris_levels"])
    X = method_sample("morris", problem, r, int(cfg["study.seed"]), levels=levels)
    out = {"depth_um": float(depth), "trajectories": r, "levels": levels, "seed": int(cfg["study.seed"]),
           "names": list(table.names), "bounds": problem["bounds"], "n_sets": len(X), "models": {}}
    for name in MODELS:
        t0 = time.perf_counter()
        with stage(f"Morris screening, {name}: {len(X)} sets", verbose):
            Y = np.array([runners[name](dict(zip(table.names, row)))[:2] for row in X])
        res = {"run_s": time.perf_counter() - t0}
        for j, metric in enumerate(("tau_tot_s", "tau_max_s")):
            idx = method_indices("morris", problem, X, Y[:, j], levels=levels, seed=int(cfg["study.seed"]))
            ranking = [table.names[i] for i in np.argsort(-np.asarray(idx["mu_star"], dtype=float))]
            res[metric] = {**idx, "ranking": ranking}
        res["Y"] = Y.tolist()
        out["models"][name] = res
    out["X"] = X.tolist()
    return out


def _index_md(summary: dict) -> str:
    rows = summary["depths"]
    out = [f"# Bacteria in the 3D cavity against the 2D models ({summary['preset']} preset)", "",
           "Written by `squidflow bacteria3d` (src/squidflow/jobs/bacteria3d.py, whose docstring defines every "
           "number). Nominal parameters; 3D bacteria seeded at the heights "
           f"{', '.join(f'{h:g}' for h in summary['heights'])} of h, the 2D ones on the start line.", "",
           "| h (µm) | 3D grid gate (max v_c, v_b) | τ_tot 3D | τ_tot 2D Stokes | τ_tot Brinkman | "
           "τ_max 3D | τ_max 2D Stokes | τ_max Brinkman |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        g = r["grid_gate"]
        m = r["models"]
        flag = "" if r["gated"] else " (**fails**: not a result)"
        out.append(f"| {r['depth_um']:g} | {g['v_c']['max']:.2%}, {g['v_b']['max']:.2%}{flag} | "
                   + " | ".join(f"{m[k]['tau_tot_s']:.3f}" for k in MODELS) + " | "
                   + " | ".join(f"{m[k]['tau_max_s']:.3f}" for k in MODELS) + " |")
    out += ["", "τ in seconds. Per seeding height in 3D (τ_tot, τ_max):", "",
            "| h (µm) | " + " | ".join(f"z/h = {h:g}" for h in summary["heights"]) + " |",
            "|---|" + "---|" * len(summary["heights"])]
    for r in rows:
        ph = r["models"]["3d"]["per_height"]
        out.append(f"| {r['depth_um']:g} | " + " | ".join(f"{p['tau_tot_s']:.3f}, {p['tau_max_s']:.3f}" for p in ph)
                   + " |")
    out += ["", "Cost per depth (s): the 3D flow (or its cache), its grid (the cell sum, or its cache), the gate, "
            "the two 2D flows; the nominal runs.", "",
            "| h (µm) | unknowns | 3D flow | grid (nodes) | gate | 2D flows | run 3D | run Stokes | run Brinkman |",
            "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        t = r["timing_s"]
        n = int(np.prod(r["grid"]["shape_nz_ny_nx"]))
        out.append(f"| {r['depth_um']:g} | {r['n_unknowns']:,} | {t['flow3d']:.0f} | {t['grid']:.0f} ({n:,}) | "
                   f"{t['gate']:.0f} | {t['flows2d']:.0f} | "
                   + " | ".join(f"{r['models'][k]['run_s']:.2f}" for k in MODELS) + " |")
    for mo in summary.get("morris", []):
        out += ["", f"## Morris screening at h = {mo['depth_um']:g} µm", "",
                f"{mo['trajectories']} trajectories, {mo['levels']} levels, seed {mo['seed']}: {mo['n_sets']} sets, "
                "the same sample in each model. μ* ± its 95 % bootstrap half-width (σ), in seconds.", ""]
        for metric in ("tau_tot_s", "tau_max_s"):
            out += [f"**{metric[:-2]}**", "", "| model | " + " | ".join(mo["names"]) + " | ranking by μ* |",
                    "|---|" + "---|" * (len(mo["names"]) + 1)]
            for k in MODELS:
                ix = mo["models"][k][metric]
                cells = (f"{a:.2f} ± {c:.2f} ({s:.2f})" for a, c, s in zip(ix["mu_star"], ix["mu_star_conf"], ix["sigma"]))
                out.append(f"| {k} | " + " | ".join(cells)
                           + f" | {' > '.join(ix['ranking'])} |")
            out.append("")
    return "\n".join(out) + "\n"


def bacteria3d_job(cfg: Config, out_dir: str | Path, *, depths: Sequence[float], morris_depth: float | None = None,
                   morris_r: int = 10, max_unknowns: int = 30_000, gate_points: int = 500,
                   verbose: bool = True) -> dict:
    """τ_tot and τ_max in 3D and in both 2D models at each depth, and a Morris screening (module docstring).

    Parameters
    ----------
    cfg : Config
        The validated config; its ``flow.depth`` is replaced by each depth.
    out_dir : str or Path
    depths : sequence of float
        Depths h, µm (finite, > 0).
    morris_depth : float, optional
        The depth of the Morris screening (one of ``depths`` or another); none without it.
    morris_r : int
        Morris trajectories r (r (D + 1) sets per model).
    max_unknowns : int
        Coarsen the 3D spacing above this many unknowns (as ``squidflow compare3d``).
    gate_points : int
        Random points of the 3D grid's gate.
    verbose : bool

    Returns
    -------
    dict
        The content of ``bacteria3d.json``.
    """
    for d in list(depths) + ([] if morris_depth is None else [morris_depth]):
        if not (isinstance(d, (int, float)) and math.isfinite(d) and d > 0):
            raise ValueError(f"--depths/--morris-depth: got {d!r}; allowed: finite depths in µm > 0")
    if not (isinstance(morris_r, int) and morris_r >= 2):
        raise ValueError(f"--morris-r: got {morris_r!r}; allowed: an integer ≥ 2 (trajectories)")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cfg.write(out)
    settings = {"max_unknowns": max_unknowns, "gate_points": gate_points}
    results, morris = [], []
    for d in sorted(set(float(x) for x in depths) | ({float(morris_depth)} if morris_depth is not None else set())):
        sub = out / f"h-{_label(d)}"
        sub.mkdir(exist_ok=True)
        jpath = sub / "bacteria.json"
        done = json.loads(jpath.read_text()) if jpath.is_file() else None
        runners = None
        if done is not None and done.get("config_hash") == cfg.hash() and done.get("settings") == settings:
            res = done
        else:
            res, runners = _depth(cfg, d, max_unknowns=max_unknowns, gate_points=gate_points, verbose=verbose)
            res["settings"] = settings
            jpath.write_text(json.dumps(res, indent=1) + "\n")
        if d in [float(x) for x in depths]:
            results.append(res)
        if morris_depth is not None and d == float(morris_depth):
            mpath = out / f"morris-h-{_label(d)}.json"
            mdone = json.loads(mpath.read_text()) if mpath.is_file() else None
            if mdone is not None and mdone.get("config_hash") == cfg.hash() and mdone.get("trajectories") == morris_r:
                morris.append(mdone)
            else:
                if runners is None:
                    runners, _ = _runners(cfg, d, max_unknowns, gate_points, verbose)
                mo = _morris(cfg, runners, d, morris_r, verbose)
                mo["config_hash"] = cfg.hash()
                mo["gated"] = res["gated"]
                mpath.write_text(json.dumps(mo, indent=1) + "\n")
                morris.append(mo)
    summary = {"preset": cfg.preset, "config_hash": cfg.hash(), "settings": settings,
               "heights": [float(h) for h in cfg["transport3d.heights"]], "depths": results,
               "morris": [{k: v for k, v in m.items() if k != "X"} | {"models": {
                   k: {mk: mv for mk, mv in m["models"][k].items() if mk != "Y"} for k in MODELS}} for m in morris]}
    (out / "bacteria3d.json").write_text(json.dumps(summary, indent=1) + "\n")
    (out / "index.md").write_text(_index_md(summary))
    return summary
