"""Models a sweep can run: the squid transport model and SALib's Ishigami function.

A model maps an (n, d) array of parameter sets to named output columns; the
contract every model keeps is written once, on :class:`Model`.

Status codes: 0 success; positive codes are the model's own (the squid model
uses the integrator's :data:`squidflow.transport.integrator.STATUS_TEXT`);
:data:`STATUS_ERROR` a set that raised an error before or during its run;
:data:`STATUS_NONFINITE` a set that reported success with a non-finite output.
"""

from __future__ import annotations

import json
import math
import time
from typing import Any

import numpy as np

from ..config import Config
from ..fields import make_evaluator
from ..flow.basis import build_flow
from ..transport import PARAMETERS, TransportError
from ..transport.batch import simulate_batch
from .flows import oneoff_evaluator, oneoff_flow
from .parameters import study_table

__all__ = ["IshigamiModel", "Model", "STATUS_ERROR", "STATUS_NONFINITE", "SquidModel"]

#: A parameter set raised an error (bad start points, ...); the message says which.
STATUS_ERROR = -1
#: A run reported success but an output is not finite (should not happen; flagged, never hidden).
STATUS_NONFINITE = -2


class Model:
    """Abstract base of the sweep models: the contract every model keeps.

    A model maps an (n, d) array of parameter sets to named output columns.  A
    subclass sets the attributes below and implements :meth:`spec` and
    :meth:`evaluate`; :meth:`prepare` and :meth:`release` are optional.

    Attributes
    ----------
    name : str
        Short identifier recorded in the sweep manifest (``"squid"``, ``"ishigami"``).
    names : tuple of str
        The d parameter names, in the column order of the sample matrix.
    bounds : list of [float, float]
        d pairs ``[lo, hi]``: the ranges the sample is drawn from, in the parameters' units.
    outputs : tuple of str
        Names of the metric columns (what the sensitivity analysis uses).
    extras : tuple of str
        Names of further per-set columns the model reports (e.g. integrator steps).
    config : Config or None
        The resolved config the model was built from (recorded by the sweep).
    """

    name: str = ""
    names: tuple[str, ...] = ()
    bounds: list[list[float]] = []
    outputs: tuple[str, ...] = ()
    extras: tuple[str, ...] = ()
    #: The resolved Config the model was built from (recorded by the sweep), or None.
    config: Config | None = None

    def problem(self) -> dict[str, Any]:
        """The SALib problem of the model's parameters.

        Returns
        -------
        dict
            ``{"num_vars": d, "names": [...], "bounds": [[lo, hi], ...]}``.
        """
        return {"num_vars": len(self.names), "names": list(self.names),
                "bounds": [[float(lo), float(hi)] for lo, hi in self.bounds]}

    def spec(self) -> dict[str, Any]:  # pragma: no cover - abstract
        """What rebuilds an equal model in another process (a pool or Dask worker).

        Returns
        -------
        dict
            A small JSON-able dict for :func:`squidflow.study.model_from_spec`.
        """
        raise NotImplementedError

    def evaluate(self, X) -> dict[str, Any]:  # pragma: no cover - abstract
        """The outputs of n parameter sets.

        A set that fails keeps its row: non-zero status, a message, NaN outputs.  An
        output is never NaN with status 0 (the sweep checks this, see
        :data:`STATUS_NONFINITE`).

        Parameters
        ----------
        X : (n, d) array_like
            Parameter sets, columns in the order of ``names``.

        Returns
        -------
        dict
            One array of length n per name in ``outputs`` and ``extras``, plus
            ``status`` (int64, 0 = success), ``message`` (list of str, ``""`` on success)
            and ``seconds`` (float64, wall time attributed to each set, s).
        """
        raise NotImplementedError

    def prepare(self) -> None:
        """Build expensive per-process state now (default: nothing).

        The sweep driver calls it once before dispatching work, so that the on-disk
        caches (the squid flow and its velocity grid) are warm before several
        workers start at once.
        """

    def release(self) -> None:
        """Drop what :meth:`prepare` built in this process (default: nothing)."""

    def _check_X(self, X) -> np.ndarray:
        arr = np.asarray(X, dtype=np.float64)
        if arr.ndim != 2 or arr.shape[1] != len(self.names):
            raise ValueError(f"{self.name} model: X must have shape (n, {len(self.names)}) with columns "
                             f"{', '.join(self.names)}; got {arr.shape}")
        return arr

    def __repr__(self) -> str:
        return f"{type(self).__name__}({json.dumps(self.spec(), sort_keys=True)[:80]})"


# --------------------------------------------------------------------------- Ishigami
class IshigamiModel(Model):
    """SALib's Ishigami function on [-π, π]³ (a = 7, b = 0.1), output ``Y``.

    Its Sobol' indices are known in closed form, so a sweep of it checks the
    whole pipeline (sampling, chunks, executors, analysis) in milliseconds.

    Parameters
    ----------
    delay_s : float
        Seconds to sleep per :meth:`evaluate` call (i.e. per chunk).  A test aid only
        (``squidflow sweep --model ishigami-slow``): it makes a sweep slow enough to
        interrupt; the results do not depend on it.
    dummy : bool
        Add a fourth input, ``dummy`` on [0, 1], that the function ignores: its
        indices are a significance floor (MODEL.md §12).
    """

    name = "ishigami"
    names = ("x1", "x2", "x3")
    bounds = [[-math.pi, math.pi]] * 3
    outputs = ("Y",)

    def __init__(self, delay_s: float = 0.0, dummy: bool = False):
        if not (isinstance(delay_s, (int, float)) and math.isfinite(delay_s) and delay_s >= 0):
            raise ValueError(f"IshigamiModel: delay_s must be a number >= 0; got {delay_s!r}")
        self.delay_s = float(delay_s)
        self.dummy = bool(dummy)
        if self.dummy:  # a fourth input the function ignores (a significance floor, MODEL.md §12)
            self.names = ("x1", "x2", "x3", "dummy")
            self.bounds = [[-math.pi, math.pi]] * 3 + [[0.0, 1.0]]

    def spec(self) -> dict[str, Any]:
        """What rebuilds this model in another process.

        Returns
        -------
        dict
            ``{"name": "ishigami", "delay_s": ...}`` (and ``"dummy": True`` with the dummy).
        """
        out = {"name": self.name, "delay_s": self.delay_s}
        if self.dummy:
            out["dummy"] = True
        return out

    def evaluate(self, X) -> dict[str, Any]:
        """The Ishigami function of n sets.

        Parameters
        ----------
        X : (n, 3) or (n, 4) array_like
            Columns x1, x2, x3 (and the ignored dummy).

        Returns
        -------
        dict
            ``Y`` (n,), ``status`` (zeros), ``message`` and ``seconds`` (s per set), as
            :meth:`Model.evaluate`.
        """
        from SALib.test_functions import Ishigami

        t0 = time.perf_counter()
        arr = self._check_X(X)
        if self.delay_s:
            time.sleep(self.delay_s)
        y = Ishigami.evaluate(np.ascontiguousarray(arr[:, :3]))
        n = len(arr)
        return {"Y": np.asarray(y, dtype=np.float64), "status": np.zeros(n, dtype=np.int64),
                "message": [""] * n, "seconds": np.full(n, (time.perf_counter() - t0) / max(n, 1))}


# --------------------------------------------------------------------------- squid
# One (flow, evaluator) per config per process: built on first use, reused by
# every chunk this process evaluates (a pool or Dask worker runs many chunks).
_FLOWS: dict[str, tuple[Any, Any]] = {}


def _flow_and_evaluator(cfg: Config):
    key = cfg.hash()
    if key not in _FLOWS:
        flow = build_flow(cfg)
        _FLOWS[key] = (flow, make_evaluator(cfg["flow.evaluator"], flow, cfg))
    return _FLOWS[key]


class SquidModel(Model):
    """The bacterial transport model: study-table parameters → τ_tot, τ_max (MODEL.md §5–6, §12).

    Parameters
    ----------
    cfg : Config
        The resolved config; the parameters are its study table
        (:func:`squidflow.study.parameters.study_table`: the four §6 parameters
        U_B, ω, U_C, Y0 on ``study.<name>_range`` plus the entries of
        ``study.parameters``); everything else is taken from it.

    Raises
    ------
    TypeError
        If ``cfg`` is not a :class:`~squidflow.config.Config`.

    Notes
    -----
    With the default table, :meth:`evaluate` runs
    :func:`squidflow.transport.simulate_batch` on all rows at once; its results
    do not depend on the batch split, so a chunked sweep equals one big batch.
    Parameters that are other config keys are applied as config overrides:
    the rows are grouped by their override values and each group is one batch
    (a continuous parameter makes every row its own group).  Rows whose
    geometry, slip or discretisation differ from the config's use a one-off
    flow (:func:`squidflow.study.flows.oneoff_flow`, solved by the driver
    before the sweep and read from the cache) with the evaluator of
    ``study.oneoff_evaluator`` (:func:`squidflow.study.flows.oneoff_evaluator`).
    If a batch raises (e.g. a start point of some Y0 lies outside the cavity),
    its rows are run one at a time so that only the offending sets fail
    (status :data:`STATUS_ERROR`, the error as message).  ``seconds`` is the
    batch wall time divided evenly over its rows.
    """

    name = "squid"
    outputs = ("tau_tot_s", "tau_max_s")
    extras = ("n_steps", "horizon_s")

    def __init__(self, cfg: Config):
        if not isinstance(cfg, Config):
            raise TypeError(f"SquidModel: cfg must be a squidflow Config; got {type(cfg).__name__}")
        self.config = cfg
        self.table = study_table(cfg)
        self.names = self.table.names
        self.bounds = [p.salib_bounds() for p in self.table.parameters]
        self._batch_cols = [self.names.index(n) if n in self.names else None for n in PARAMETERS]
        self._cfgs: dict[tuple, Config] = {}

    def problem(self) -> dict[str, Any]:
        """The SALib problem of the study table (its distributions and groups included).

        Returns
        -------
        dict
            ``{"num_vars", "names", "bounds"}`` and, where the table has them,
            ``"dists"`` and ``"groups"``.
        """
        return self.table.problem()

    def spec(self) -> dict[str, Any]:
        """What rebuilds this model in another process: the resolved config as TOML.

        Returns
        -------
        dict
            ``{"name": "squid", "preset", "config_hash", "config_toml"}``.
        """
        cfg = self.config
        return {"name": self.name, "preset": cfg.preset, "config_hash": cfg.hash(), "config_toml": cfg.to_toml()}

    def prepare(self) -> None:
        """Build (or load from the cache) the flow and its velocity evaluator in this process.

        Nothing when the table has a flow-changing parameter: every set then runs on a flow of
        its own, and the base config's flow and grid would be built for nothing.
        """
        if any(p.kind == "flow" for p in self.table.parameters):
            return
        _flow_and_evaluator(self.config)

    def release(self) -> None:
        """Drop this process's flow and evaluator of the config."""
        _FLOWS.pop(self.config.hash(), None)

    def batch_params(self, arr: np.ndarray) -> np.ndarray:
        """The four columns ``simulate_batch`` takes, from sample rows.

        Parameters
        ----------
        arr : (n, d) ndarray
            Sample rows, columns in the order of ``names``.

        Returns
        -------
        (n, 4) ndarray
            U_B (µm/s), omega, U_C (µm/s), Y0 (µm): the sampled columns, nominal values
            where a parameter is not sampled.
        """
        P = np.empty((len(arr), 4))
        for j, (name, col) in enumerate(zip(PARAMETERS, self._batch_cols)):
            P[:, j] = arr[:, col] if col is not None else self.config[f"nominal.{name}"]
        return P

    def _empty_out(self, n: int) -> dict[str, Any]:
        return {"tau_tot_s": np.full(n, np.nan), "tau_max_s": np.full(n, np.nan),
                "n_steps": np.zeros(n, dtype=np.int64), "horizon_s": np.full(n, np.nan),
                "status": np.zeros(n, dtype=np.int64), "message": [""] * n}

    def _row_overrides(self, row: np.ndarray) -> dict[str, float]:
        """The config overrides of one sample row (a subclass may take some columns another way)."""
        return self.table.overrides(row)

    def _run(self, cfg: Config, P: np.ndarray, rows: np.ndarray, out: dict[str, Any], flow, ev,
             arr: np.ndarray | None = None) -> None:
        errors = (ValueError, TransportError, ArithmeticError)
        try:
            batches = [(rows, simulate_batch(cfg, P[rows], flow=flow, evaluator=ev))]
        except errors:
            batches = []
            for r in rows:
                try:
                    batches.append((np.array([r]), simulate_batch(cfg, P[r:r + 1], flow=flow, evaluator=ev)))
                except errors as exc:
                    out["status"][r] = STATUS_ERROR
                    out["message"][r] = f"{type(exc).__name__}: {exc}"
        for rr, res in batches:
            for col in ("tau_tot_s", "tau_max_s", "n_steps", "horizon_s", "status"):
                out[col][rr] = getattr(res, col)
            for r, msg in zip(rr, res.message):
                out["message"][r] = msg

    def _group_config(self, over: dict[str, float]) -> Config:
        key = tuple(sorted(over.items()))
        if key not in self._cfgs:
            if len(self._cfgs) > 4096:
                self._cfgs.clear()
            self._cfgs[key] = self.config.with_overrides(over)
        return self._cfgs[key]

    def evaluate(self, X) -> dict[str, Any]:
        """τ_tot and τ_max of n parameter sets (as the Notes above describe).

        Parameters
        ----------
        X : (n, d) array_like
            Parameter sets, columns in the order of ``names``, in the config keys' units.

        Returns
        -------
        dict
            ``tau_tot_s``, ``tau_max_s`` (s), ``n_steps``, ``horizon_s`` (s), ``status``,
            ``message`` and ``seconds``, each of length n (:meth:`Model.evaluate`).
        """
        t0 = time.perf_counter()
        arr = self._check_X(X)
        n = len(arr)
        P = self.batch_params(arr)
        out = self._empty_out(n)
        kinds = self.table.kinds()
        if not kinds["cheap"] and not kinds["flow"]:
            flow, ev = _flow_and_evaluator(self.config)
            self._run(self.config, P, np.arange(n), out, flow, ev, arr)
        else:
            groups: dict[tuple, list[int]] = {}
            overs: dict[tuple, dict[str, float]] = {}
            for r in range(n):
                over = self._row_overrides(arr[r])
                key = tuple(sorted(over.items()))
                groups.setdefault(key, []).append(r)
                overs[key] = over
            base_geo = self.config.geometry_hash()
            for key, rows in groups.items():
                rows_a = np.asarray(rows)
                try:
                    cfg = self._group_config(overs[key])
                except ValueError as exc:
                    out["status"][rows_a] = STATUS_ERROR
                    for r in rows:
                        out["message"][r] = f"{type(exc).__name__}: {exc}"
                    continue
                if cfg.geometry_hash() == base_geo:
                    flow, ev = _flow_and_evaluator(self.config)
                else:
                    try:
                        flow = oneoff_flow(cfg, self.config)
                    except ValueError as exc:  # an invalid geometry (check_table tests the corners)
                        out["status"][rows_a] = STATUS_ERROR
                        for r in rows:
                            out["message"][r] = f"{type(exc).__name__}: {exc}"
                        continue
                    ev = oneoff_evaluator(flow, cfg)
                self._run(cfg, P, rows_a, out, flow, ev, arr)
        out["seconds"] = np.full(n, (time.perf_counter() - t0) / max(n, 1))
        return out
