"""Which of the published code's choices matter: an ablation of every preset difference (MODEL.md §10).

The ``published-code`` preset differs from ``paper`` in a handful of *switches*
(:data:`SWITCHES`).  For each switch the nominal simulation is run twice:

(a) ``paper+switch``: the ``paper`` preset with only that switch set to its
    ``published-code`` value(s);
(b) ``published-code−switch``: the ``published-code`` preset with only that
    switch set back to its ``paper`` value(s);

and τ_tot, τ_max and their change from the base preset are reported.  With
``n_base`` a small Saltelli study (S1, ST) is also run for each variant and for
both bases.

The switch table is data.  :data:`SWITCHES` only says which dotted config keys
form one switch; the values come from the two resolved configs
(:func:`switch_table` compares ``paper.to_dict()`` with
``published.to_dict()``).  :func:`switch_table` refuses a pair of configs whose
differences are not covered exactly once by the switches (a key that differs but
belongs to no switch, or a switch none of whose keys differ), so a change to a
preset cannot silently escape the ablation.

A switch that changes nothing is reported, never dropped.  The ``effect``
column is measured (the metrics are compared exactly with the base run) and
explained:

* ``"changes the metrics"``;
* ``"no effect on the nominal run (study only)"``: a switch that only changes
  the study (``affects = "study"``; U_C range);
* ``"no effect (needs sampled metrics)"``: a switch that acts only together with
  another one that is off in this variant (the streak bug with continuous
  metrics);
* ``"no effect"``: anything else whose metrics came out exactly equal.

The ``changed_inputs`` column says which inputs of the simulation differ from the
base run (:data:`INPUTS`), which is the evidence that a switch reaches the
simulation even where the metrics happen not to move.

Only :func:`run_ablation` writes files (``ablation.csv`` and, with ``n_base``,
the study folders) and :func:`read_ablation` reads ``ablation.csv`` back; the
other functions are pure.
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .cavity import breathing
from .config import SCHEMA, Config, load_config
from .transport.run import PARAMETERS

__all__ = [
    "BASE",
    "COLUMNS",
    "EFFECTS",
    "INPUTS",
    "MINUS",
    "PLUS",
    "STUDY_METRICS",
    "SWITCHES",
    "TEXT_COLUMNS",
    "Variant",
    "base_configs",
    "changed_inputs",
    "differing_keys",
    "effect_label",
    "read_ablation",
    "run_ablation",
    "simulation_inputs",
    "study_columns",
    "switch_table",
    "variants",
]

#: Variant labels of the ``variant`` column.
PLUS = "paper+switch"
MINUS = "published-code\u2212switch"  # "published-code−switch", with a minus sign
#: ``switch`` value of the two base rows (their ``variant`` is the preset name).
BASE = "base"

#: The switches that separate ``published-code`` from ``paper`` (MODEL.md §10), in report order.
#: ``keys``: the dotted config keys of the switch (its values come from the presets; a key may be
#: equal in both presets, e.g. ``transport.horizon_fixed_s``, and is then set for consistency);
#: ``affects``: ``"nominal"`` or ``"study"`` (the nominal run cannot change);
#: ``requires``: another switch without which this one cannot act (or None);
#: ``notes``: what else a variant changes, per variant label.
SWITCHES: dict[str, dict[str, Any]] = {
    "transition geometry": {
        "keys": ("geometry.transition_end",),
        "slug": "transition",
        "affects": "nominal",
        "requires": None,
        "description": "the driver's transition: the right wall turns outward to (852.94, 770.10) instead of "
                       "narrowing to (200, 1077); 200/45 rad taken as the angle",
        "notes": {},
    },
    "density": {
        "keys": ("discretisation.rho",),
        "slug": "density",
        "affects": "nominal",
        "requires": None,
        "description": "Stokeslet density rho = 10 instead of 30 points per 45 µm (h = 4.5 µm, eps = 2.25 µm)",
        "notes": {},
    },
    "slip offset": {
        "keys": ("cilia.slip_offset",),
        "slug": "slip-offset",
        "affects": "nominal",
        "requires": None,
        "description": "the cilia slip evaluated one ring spacing ahead of each ring point",
        "notes": {},
    },
    "breathing convention": {
        "keys": ("breathing.convention",),
        "slug": "breathing",
        "affects": "nominal",
        "requires": None,
        "description": "a(t) = ½(1 + cos ωt) with ω in rad/s instead of ½(1 + cos 2πωt) with ω in 1/s",
        "notes": {PLUS: "the paper horizon is 10 breath cycles, so T grows with the period (10 · 2π/ω s)"},
    },
    "horizon": {
        "keys": ("transport.horizon", "transport.horizon_fixed_s"),
        "slug": "horizon",
        "affects": "nominal",
        "requires": None,
        "description": "a fixed horizon of horizon_fixed_s (30 s) for every parameter set instead of 10 "
                       "breath cycles",
        "notes": {},
    },
    "sampled metrics": {
        "keys": ("metrics.method", "metrics.sample_interval"),
        "slug": "sampled",
        "affects": "nominal",
        "requires": None,
        "description": "zone times from positions sampled every 0.1 s instead of the continuous entry/exit "
                       "roots of the dense output",
        "notes": {MINUS: "the streak bug acts only on sampled metrics, so this also removes its effect"},
    },
    "streak bug": {
        "keys": ("metrics.streak_bug",),
        "slug": "streak-bug",
        "affects": "nominal",
        "requires": "sampled metrics",
        "description": "sampled metrics only: a stay still running at the last sample is not counted in the "
                       "longest stay",
        "notes": {PLUS: "inert here: the paper preset's metrics are continuous"},
    },
    "U_C range": {
        "keys": ("study.U_C_range",),
        "slug": "uc-range",
        "affects": "study",
        "requires": None,
        "description": "cilia strength sampled in 555–645 µm/s instead of 400–800 µm/s (the study only; the "
                       "nominal U_C = 600 is the same)",
        "notes": {},
    },
    "R_p": {
        "keys": ("transport.particle_radius",),
        "slug": "rp",
        "affects": "nominal",
        "requires": None,
        "description": "bacterium radius R_p = 0.5 µm instead of 1 µm in the contact push (radius R + R_p)",
        "notes": {},
    },
    "coupled integration": {
        "keys": ("transport.integration", "transport.rtol", "transport.atol"),
        "slug": "coupled",
        "affects": "nominal",
        "requires": None,
        "description": "all bacteria as one coupled ODE system with ode45's controller, rtol 1e-3, atol "
                       "4.5e-5 µm, instead of one step control per bacterium with rtol 1e-5, atol 1e-3 µm",
        "notes": {},
    },
    "ℓ3": {
        "keys": ("geometry.narrow_length",),
        "slug": "l3",
        "affects": "nominal",
        "requires": None,
        "description": "narrow section ℓ3 = 200 µm instead of 400 µm",
        "notes": {},
    },
}

#: Values of the ``effect`` column.
EFFECTS = {
    "changes": "changes the metrics",
    "none": "no effect",
    "study": "no effect on the nominal run (study only)",
    "needs": "no effect (needs {requires})",
    "base": "base",
}

#: Inputs of a nominal simulation compared with the base run (``changed_inputs``).
INPUTS = ("stokeslets", "cilia slip", "breathing rate", "horizon", "contact radius", "integrator",
          "metric rule", "study ranges", "trajectories")

#: Metrics of the study columns.
STUDY_METRICS = ("tau_tot_s", "tau_max_s")

#: Columns of ``ablation.csv`` (the study columns of :func:`study_columns` follow when ``n_base`` is given).
COLUMNS = ("switch", "variant", "keys", "tau_tot_s", "tau_max_s", "base_tau_tot_s", "base_tau_max_s",
           "d_tau_tot_s", "d_tau_max_s", "rel_tot", "rel_max", "effect", "changed_inputs", "note",
           "horizon_s", "n_stokeslets", "seconds")


def study_columns() -> list[str]:
    """The S1/ST columns: ``S1_<param>_<metric>``, ``S1_conf_…``, ``ST_…``, ``ST_conf_…``, then summaries."""
    cols = []
    for m in STUDY_METRICS:
        for p in PARAMETERS:
            cols += [f"S1_{p}_{m}", f"S1_conf_{p}_{m}", f"ST_{p}_{m}", f"ST_conf_{p}_{m}"]
    return cols + ["max_abs_dS1", "max_abs_dST", "study_n_sets", "study_n_failed", "study_dir"]


# --------------------------------------------------------------------------- the switch table
def _flat(cfg: Config) -> dict[str, Any]:
    return {f"{s}.{k}": v for s, keys in cfg.to_dict().items() for k, v in keys.items()}


def differing_keys(paper: Config, published: Config) -> list[str]:
    """Dotted keys whose values differ between the two configs, in schema order."""
    a, b = _flat(paper), _flat(published)
    return [k for k in a if a[k] != b[k]]


def switch_table(paper: Config | None = None, published: Config | None = None,
                 switches: Mapping[str, Mapping[str, Any]] = SWITCHES) -> dict[str, dict[str, Any]]:
    """Each switch with its ``published-code`` and ``paper`` values, read from the two configs.

    Parameters
    ----------
    paper, published : the two base configs (default: the presets ``paper`` and ``published-code``)
    switches : the grouping of keys into switches (default :data:`SWITCHES`)

    Returns
    -------
    dict name -> ``{"keys": {dotted: published value}, "paper": {dotted: paper value},
    "differing": [dotted keys that differ], "description", "affects", "requires", "slug", "notes"}``

    Raises
    ------
    ValueError
        A switch names a key that is not in the schema, two switches share a key,
        a key differs between the configs but belongs to no switch, or a switch
        has no key that differs.
    """
    paper = paper if paper is not None else load_config("paper")
    published = published if published is not None else load_config("published-code")
    a, b = _flat(paper), _flat(published)
    owner: dict[str, str] = {}
    for name, sw in switches.items():
        if sw["affects"] not in ("nominal", "study"):
            raise ValueError(f"switch {name!r}: affects must be 'nominal' or 'study', got {sw['affects']!r}")
        if sw.get("requires") is not None and sw["requires"] not in switches:
            raise ValueError(f"switch {name!r} requires unknown switch {sw['requires']!r}")
        for key in sw["keys"]:
            section, _, k = key.partition(".")
            if k not in SCHEMA.get(section, {}):
                raise ValueError(f"switch {name!r}: {key!r} is not a config key")
            if key in owner:
                raise ValueError(f"config key {key!r} belongs to two switches: {owner[key]!r} and {name!r}")
            owner[key] = name
    diff = differing_keys(paper, published)
    loose = [k for k in diff if k not in owner]
    if loose:
        raise ValueError("the presets differ in keys that belong to no ablation switch: "
                         + ", ".join(f"{k} ({json.dumps(a[k])} vs {json.dumps(b[k])})" for k in loose)
                         + "; add them to squidflow.ablation.SWITCHES")
    table: dict[str, dict[str, Any]] = {}
    for name, sw in switches.items():
        differing = [k for k in sw["keys"] if k in diff]
        if not differing:
            raise ValueError(f"switch {name!r} does not separate the two configs: "
                             + ", ".join(f"{k} = {json.dumps(a[k])}" for k in sw["keys"])
                             + " in both; its ablation would measure nothing")
        table[name] = {
            "keys": {k: b[k] for k in sw["keys"]},
            "paper": {k: a[k] for k in sw["keys"]},
            "differing": differing,
            "description": sw["description"],
            "affects": sw["affects"],
            "requires": sw.get("requires"),
            "slug": sw["slug"],
            "notes": dict(sw.get("notes", {})),
        }
    return table


@dataclass(frozen=True)
class Variant:
    """One configuration of the ablation.

    ``switch`` is the switch name (``BASE`` for a base), ``label`` the variant
    label (:data:`PLUS`, :data:`MINUS` or the preset name of a base), ``base``
    the preset the variant is compared with, ``values`` the dotted keys set on
    that base, ``slug`` a file-name-safe name.
    """

    switch: str
    label: str
    base: str
    cfg: Config
    values: dict
    slug: str


def base_configs(paper: Config | None = None, published: Config | None = None,
                 base_overrides: Mapping[str, Any] | None = None,
                 switches: Mapping[str, Mapping[str, Any]] = SWITCHES) -> tuple[Config, Config]:
    """The two base configs (default: the presets) with ``base_overrides`` applied to both.

    Raises
    ------
    ValueError : an override names a key of a switch (it would change what the switch compares).
    """
    paper = paper if paper is not None else load_config("paper")
    published = published if published is not None else load_config("published-code")
    if base_overrides:
        owner = {k: name for name, sw in switches.items() for k in sw["keys"]}
        for key in base_overrides:
            if key in owner:
                raise ValueError(f"base override {key!r} belongs to the ablation switch {owner[key]!r}: setting it "
                                 f"on both presets would change what the switch compares; pass the two base "
                                 f"configs to squidflow.ablation.run_ablation(paper=..., published=...) instead")
        paper, published = paper.with_overrides(base_overrides), published.with_overrides(base_overrides)
    return paper, published


def variants(paper: Config, published: Config, table: Mapping[str, Mapping[str, Any]]) -> list[Variant]:
    """The two bases, then for each switch its ``paper+switch`` and ``published-code−switch`` variants."""
    out = [Variant(BASE, "paper", "paper", paper, {}, "base-paper"),
           Variant(BASE, "published-code", "published-code", published, {}, "base-published-code")]
    for name, sw in table.items():
        out.append(Variant(name, PLUS, "paper", paper.with_overrides(sw["keys"]), dict(sw["keys"]),
                           f"paper+{sw['slug']}"))
        out.append(Variant(name, MINUS, "published-code", published.with_overrides(sw["paper"]),
                           dict(sw["paper"]), f"published-code-{sw['slug']}"))
    return out


# --------------------------------------------------------------------------- measuring one variant
def simulation_inputs(cfg: Config, flow, result) -> dict[str, Any]:
    """What a nominal run used, for comparison with the base run (:data:`INPUTS`).

    The metric rule is the *effective* one: with continuous metrics the sampling
    interval and the streak bug play no part.
    """
    tr, met = cfg.section("transport"), cfg.section("metrics")
    if met["method"] == "continuous":
        rule = ("continuous", met["zone_margin"])
    else:
        rule = ("sampled", met["zone_margin"], met["sample_interval"], met["streak_bug"])
    return {
        "stokeslets": flow.geometry.points,
        # the slip on the rings only: b_c is zero elsewhere, and its length changes with the walls
        "cilia slip": np.concatenate([flow.b_c[flow.geometry.pieces[a.name]] for a in flow.geometry.appendages]),
        "breathing rate": breathing.angular_rate(result.params["omega"], cfg["breathing.convention"]),
        "horizon": result.horizon_s,
        "contact radius": flow.geometry.radius + tr["particle_radius"],
        "integrator": (tr["integration"], tr["rtol"], tr["atol"], tr["max_steps"]),
        "metric rule": rule,
        "study ranges": tuple(tuple(cfg[f"study.{p}_range"]) for p in PARAMETERS),
        "trajectories": result.positions,
    }


def _same(x: Any, y: Any) -> bool:
    if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
        x, y = np.asarray(x), np.asarray(y)
        return x.shape == y.shape and bool(np.array_equal(x, y))
    return x == y


def changed_inputs(inputs: Mapping[str, Any], base: Mapping[str, Any]) -> list[str]:
    """Names of the inputs that differ from the base run's, in :data:`INPUTS` order."""
    return [name for name in INPUTS if not _same(inputs[name], base[name])]


def _requirement_met(cfg: Config, table: Mapping[str, Mapping[str, Any]], requires: str) -> bool:
    """Is the required switch on (all its keys at their ``published-code`` values) in ``cfg``?"""
    return all(_same(cfg[k], v) for k, v in table[requires]["keys"].items())


def effect_label(switch: str, cfg: Config, changed: bool, table: Mapping[str, Mapping[str, Any]]) -> str:
    """The ``effect`` value of a variant (see the module docstring).

    Raises
    ------
    RuntimeError : a switch declared study-only changed the nominal metrics (a bug, never hidden).
    """
    sw = table[switch]
    if changed:
        if sw["affects"] == "study":
            raise RuntimeError(f"switch {switch!r} is declared study-only but changed the nominal metrics")
        return EFFECTS["changes"]
    if sw["affects"] == "study":
        return EFFECTS["study"]
    req = sw["requires"]
    if req is not None and not _requirement_met(cfg, table, req):
        return EFFECTS["needs"].format(requires=req)
    return EFFECTS["none"]


def _keys_text(values: Mapping[str, Any]) -> str:
    return "; ".join(f"{k}={json.dumps(v)}" for k, v in values.items())


def _rel(d: float, base: float) -> float:
    return d / base if base != 0 else (0.0 if d == 0 else math.copysign(math.inf, d))


def _say(verbose: bool) -> Callable[[str], None]:
    if not verbose:
        return lambda msg: None
    return lambda msg: print(f"[squidflow] ablation: {msg}", file=sys.stderr, flush=True)


def _nominal(v: Variant, verbose: bool, memo: dict) -> tuple[Any, Any, float]:
    """(flow, result, seconds) of the nominal run of one variant; flows and evaluators are memoised."""
    from .cavity.flow import build_flow
    from .jobs.run import build_evaluator
    from .transport.run import simulate

    t0 = time.perf_counter()
    key = (v.cfg.geometry_hash(), v.cfg.hash(["flow"]), v.cfg["breathing.convention"])
    if key not in memo:
        flow = build_flow(v.cfg)
        memo[key] = (flow, build_evaluator(v.cfg, flow, verbose))
    flow, ev = memo[key]
    res = simulate(v.cfg, flow=flow, evaluator=ev)
    return flow, res, time.perf_counter() - t0


def _study(v: Variant, directory: Path, n_base: int, workers: int | None, verbose: bool) -> dict[str, Any]:
    """Run (or resume) the variant's sweep in ``directory`` and analyse it; S1/ST by column name."""
    from .study.analysis import analyze_job
    from .study.sweep import sweep_job

    summary = sweep_job(v.cfg, directory, n_base=n_base, workers=workers,
                        resume=(directory / "manifest.json").is_file(), verbose=verbose)
    cfg = v.cfg.with_overrides({"study.n_base": n_base})
    indices = analyze_job(directory, config=cfg)["indices"]
    row: dict[str, Any] = {"study_n_sets": summary["n_sets"], "study_n_failed": summary["n_failed"],
                           "study_dir": str(directory)}
    for m in STUDY_METRICS:
        ind = indices[m]
        for j, p in enumerate(PARAMETERS):
            for what in ("S1", "S1_conf", "ST", "ST_conf"):
                val = ind[what][j]
                row[f"{what}_{p}_{m}"] = float("nan") if val is None else float(val)
    return row


def _max_abs_diff(row: Mapping[str, Any], base: Mapping[str, Any], what: str) -> float:
    d = [abs(row[f"{what}_{p}_{m}"] - base[f"{what}_{p}_{m}"]) for m in STUDY_METRICS for p in PARAMETERS]
    d = [x for x in d if math.isfinite(x)]
    return max(d) if d else float("nan")


# --------------------------------------------------------------------------- the ablation
#: Text columns of ``ablation.csv`` (empty cells read back as "").
TEXT_COLUMNS = ("switch", "variant", "keys", "effect", "changed_inputs", "note", "study_dir")


def read_ablation(path: str | Path):
    """``ablation.csv`` as a pandas DataFrame (empty text cells as "", empty numbers as NaN)."""
    import pandas as pd

    df = pd.read_csv(path, keep_default_na=False, na_values=[""])
    for c in TEXT_COLUMNS:
        if c in df.columns:
            df[c] = df[c].fillna("").astype(str)
    return df


def run_ablation(
    out_dir: str | Path,
    *,
    n_base: int | None = None,
    evaluator: str | None = None,
    verbose: bool = True,
    paper: Config | None = None,
    published: Config | None = None,
    base_overrides: Mapping[str, Any] | None = None,
    switches: Sequence[str] | None = None,
    workers: int | None = 1,
):
    """Run the ablation and write ``out_dir/ablation.csv``; returns the table as a pandas DataFrame.

    Parameters
    ----------
    out_dir : output folder (created); the studies go to ``out_dir/studies/<variant>``
    n_base : if given (a power of 2), also a Saltelli study of N (2D + 2) sets per variant and base,
        with its S1 and ST in the table (:func:`study_columns`); an existing study folder is resumed
    evaluator : ``"grid"`` or ``"direct"`` for every run (default: each config's ``flow.evaluator``)
    verbose : progress lines on stderr
    paper, published : the two base configs (default: the presets).  Tests pass small configs here
    base_overrides : dotted ``key: value`` applied to *both* bases; a key of a switch is refused
        (it would erase or change what the switch compares; pass ``paper`` and ``published`` instead)
    switches : run only these switches (default: all); the switch table is always checked in full
    workers : worker processes of the studies (default 1: in-process, where one batch runs in parallel
        over the numba threads; a small study is one chunk, which a process pool would give to one
        single-threaded worker)

    Returns
    -------
    pandas.DataFrame with :data:`COLUMNS` (and the study columns), the two base rows first,
    then per switch the ``paper+switch`` and ``published-code−switch`` rows.
    """
    import pandas as pd

    say = _say(verbose)
    overrides = dict(base_overrides or {})
    if evaluator is not None:
        overrides["flow.evaluator"] = evaluator
    paper, published = base_configs(paper, published, overrides, SWITCHES)
    table = switch_table(paper, published)
    if switches is not None:
        unknown = [s for s in switches if s not in table]
        if unknown:
            raise ValueError(f"unknown ablation switch(es) {', '.join(map(repr, unknown))}; allowed: "
                             + ", ".join(map(repr, table)))
    if n_base is not None:
        from .study.sampling import check_n_base

        n_base = check_n_base(n_base)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    runs = [v for v in variants(paper, published, table) if v.switch == BASE or switches is None
            or v.switch in switches]
    say(f"{len(runs)} nominal runs: 2 bases and {len(runs) - 2} variants of {len(runs) // 2 - 1} switches"
        + (f"; a study of {n_base} base samples each" if n_base else ""))

    memo: dict = {}
    base_res: dict[str, tuple[Any, dict]] = {}
    base_study: dict[str, dict] = {}
    rows = []
    t_all = time.perf_counter()
    for k, v in enumerate(runs, 1):
        what = v.label if v.switch == BASE else f"{v.label} {v.switch!r}"
        say(f"[{k}/{len(runs)}] {what}: nominal run ...")
        flow, res, seconds = _nominal(v, verbose, memo)
        inputs = simulation_inputs(v.cfg, flow, res)
        if v.switch == BASE:
            base_res[v.label] = (res, inputs)
            b = res
            changed_names: list[str] = []
            effect = EFFECTS["base"]
            note = ""
        else:
            b, b_inputs = base_res[v.base]
            changed_names = changed_inputs(inputs, b_inputs)
            moved = res.tau_tot_s != b.tau_tot_s or res.tau_max_s != b.tau_max_s
            effect = effect_label(v.switch, v.cfg, moved, table)
            note = table[v.switch]["notes"].get(v.label, "")
        d_tot, d_max = res.tau_tot_s - b.tau_tot_s, res.tau_max_s - b.tau_max_s
        row = {
            "switch": v.switch, "variant": v.label, "keys": _keys_text(v.values),
            "tau_tot_s": res.tau_tot_s, "tau_max_s": res.tau_max_s,
            "base_tau_tot_s": b.tau_tot_s, "base_tau_max_s": b.tau_max_s,
            "d_tau_tot_s": d_tot, "d_tau_max_s": d_max,
            "rel_tot": _rel(d_tot, b.tau_tot_s), "rel_max": _rel(d_max, b.tau_max_s),
            "effect": effect, "changed_inputs": "; ".join(changed_names), "note": note,
            "horizon_s": res.horizon_s, "n_stokeslets": flow.geometry.n_stokeslets, "seconds": seconds,
        }
        say(f"[{k}/{len(runs)}] {what}: tau_tot = {res.tau_tot_s:.4f} s ({100 * row['rel_tot']:+.2f} %), "
            f"tau_max = {res.tau_max_s:.4f} s ({100 * row['rel_max']:+.2f} %); {effect}"
            + (f"; inputs changed: {row['changed_inputs']}" if changed_names else "") + f" [{seconds:.1f} s]")
        if n_base is not None:
            say(f"[{k}/{len(runs)}] {what}: study, {n_base} base samples ...")
            t0 = time.perf_counter()
            row.update(_study(v, out / "studies" / v.slug, n_base, workers, verbose))
            if v.switch == BASE:
                base_study[v.label] = row
                row["max_abs_dS1"] = row["max_abs_dST"] = 0.0
            else:
                row["max_abs_dS1"] = _max_abs_diff(row, base_study[v.base], "S1")
                row["max_abs_dST"] = _max_abs_diff(row, base_study[v.base], "ST")
            row["seconds"] += time.perf_counter() - t0
        rows.append(row)
    columns = list(COLUMNS) + (study_columns() if n_base is not None else [])
    df = pd.DataFrame(rows, columns=columns)
    tmp = out / "ablation.csv.tmp"
    df.to_csv(tmp, index=False)
    tmp.replace(out / "ablation.csv")
    say(f"done in {time.perf_counter() - t_all:.1f} s; wrote {out / 'ablation.csv'}")
    return df
