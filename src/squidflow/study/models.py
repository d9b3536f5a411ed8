"""Models a sweep can run: the squid transport model and SALib's Ishigami function.

A model maps an (n, d) array of parameter sets to named output columns.  The
contract (written once, here, for every model):

``name``
    short identifier recorded in the sweep manifest (``"squid"``, ``"ishigami"``).
``names``
    the d parameter names, in the column order of the sample matrix.
``bounds``
    d pairs ``[lo, hi]``: the uniform ranges the sample is drawn from.
``outputs``
    names of the metric columns (what the sensitivity analysis uses).
``extras``
    names of further per-set columns the model reports (e.g. integrator steps).
``problem()``
    the SALib problem dict ``{"num_vars", "names", "bounds"}``.
``spec()``
    a small JSON-able dict from which :func:`model_from_spec` rebuilds an equal
    model in another process (a pool worker or a Dask worker).
``evaluate(X)``
    one column array of length n per name in ``outputs`` and ``extras``, plus
    ``status`` (int64, 0 = success), ``message`` (list of str, ``""`` on
    success) and ``seconds`` (float64, wall time attributed to each set).  A set
    that fails keeps its row: non-zero status, a message, NaN outputs.  An
    output is never NaN with status 0 (the sweep checks this, see
    :data:`STATUS_NONFINITE`).
``prepare()`` / ``release()``
    build / drop expensive per-process state (the squid flow and its velocity
    grid).  The sweep driver calls ``prepare()`` once before dispatching work, so
    that the on-disk caches are warm before several workers start at once.

Status codes: 0 success; positive codes are the model's own (the squid model
uses the integrator's :data:`squidflow.transport.integrator.STATUS_TEXT`);
:data:`STATUS_ERROR` a set that raised an error before or during its run;
:data:`STATUS_NONFINITE` a set that reported success with a non-finite output.
"""

from __future__ import annotations

import json
import math
import time
import tomllib
from typing import Any, Mapping

import numpy as np

from ..config import Config
from ..transport.run import PARAMETERS

__all__ = [
    "CLI_MODELS",
    "IshigamiModel",
    "MODELS",
    "Model",
    "STATUS_ERROR",
    "STATUS_NONFINITE",
    "SquidModel",
    "make_model",
    "model_from_spec",
]

#: A parameter set raised an error (bad start points, ...); the message says which.
STATUS_ERROR = -1
#: A run reported success but an output is not finite (should not happen; flagged, never hidden).
STATUS_NONFINITE = -2


class Model:
    """Abstract base of the sweep models (the contract is in the module docstring)."""

    name: str = ""
    names: tuple[str, ...] = ()
    bounds: list[list[float]] = []
    outputs: tuple[str, ...] = ()
    extras: tuple[str, ...] = ()
    #: The resolved Config the model was built from (recorded by the sweep), or None.
    config: Config | None = None

    def problem(self) -> dict[str, Any]:
        """The SALib problem: ``{"num_vars": d, "names": [...], "bounds": [[lo, hi], ...]}``."""
        return {"num_vars": len(self.names), "names": list(self.names),
                "bounds": [[float(lo), float(hi)] for lo, hi in self.bounds]}

    def spec(self) -> dict[str, Any]:  # pragma: no cover - abstract
        raise NotImplementedError

    def evaluate(self, X) -> dict[str, Any]:  # pragma: no cover - abstract
        raise NotImplementedError

    def prepare(self) -> None:
        """Build expensive per-process state now (default: nothing)."""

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
    delay_s : seconds to sleep per :meth:`evaluate` call (i.e. per chunk).  A
        test aid only (``squidflow sweep --model ishigami-slow``): it makes a
        sweep slow enough to interrupt; the results do not depend on it.
    """

    name = "ishigami"
    names = ("x1", "x2", "x3")
    bounds = [[-math.pi, math.pi]] * 3
    outputs = ("Y",)

    def __init__(self, delay_s: float = 0.0):
        if not (isinstance(delay_s, (int, float)) and math.isfinite(delay_s) and delay_s >= 0):
            raise ValueError(f"IshigamiModel: delay_s must be a number >= 0; got {delay_s!r}")
        self.delay_s = float(delay_s)

    def spec(self) -> dict[str, Any]:
        return {"name": self.name, "delay_s": self.delay_s}

    def evaluate(self, X) -> dict[str, Any]:
        from SALib.test_functions import Ishigami

        t0 = time.perf_counter()
        arr = self._check_X(X)
        if self.delay_s:
            time.sleep(self.delay_s)
        y = Ishigami.evaluate(arr)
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
        from ..cavity.flow import build_flow
        from ..fields import make_evaluator

        flow = build_flow(cfg)
        _FLOWS[key] = (flow, make_evaluator(cfg["flow.evaluator"], flow, cfg))
    return _FLOWS[key]


class SquidModel(Model):
    """The bacterial transport model: parameters U_B, ω, U_C, Y0 → τ_tot, τ_max (MODEL.md §5–6).

    Parameters
    ----------
    cfg : the resolved Config; the bounds are its ``study.<name>_range`` values
        and everything else (geometry, transport, metrics) is taken from it.

    Notes
    -----
    :meth:`evaluate` runs :func:`squidflow.transport.simulate_batch` on all rows
    at once; its results do not depend on the batch split, so a chunked sweep
    equals one big batch.  If the batch raises (e.g. a start point of some Y0
    lies outside the cavity), the rows are run one at a time so that only the
    offending sets fail (status :data:`STATUS_ERROR`, the error as message).
    ``seconds`` is the batch wall time divided evenly over its rows (the sets
    are integrated together, so per-set times are not measured).
    """

    name = "squid"
    names = PARAMETERS  # U_B, omega, U_C, Y0: the column order simulate_batch expects
    outputs = ("tau_tot_s", "tau_max_s")
    extras = ("n_steps", "horizon_s")

    def __init__(self, cfg: Config):
        if not isinstance(cfg, Config):
            raise TypeError(f"SquidModel: cfg must be a squidflow Config; got {type(cfg).__name__}")
        self.config = cfg
        self.bounds = [cfg[f"study.{n}_range"] for n in self.names]
        for n, (lo, hi) in zip(self.names, self.bounds):
            if not lo < hi:
                raise ValueError(f"config key 'study.{n}_range': bad value {[lo, hi]!r}; allowed: [lo, hi] "
                                 f"with lo < hi")

    def spec(self) -> dict[str, Any]:
        cfg = self.config
        return {"name": self.name, "preset": cfg.preset, "config_hash": cfg.hash(), "config_toml": cfg.to_toml()}

    def prepare(self) -> None:
        _flow_and_evaluator(self.config)

    def release(self) -> None:
        _FLOWS.pop(self.config.hash(), None)

    def evaluate(self, X) -> dict[str, Any]:
        from ..transport import TransportError
        from ..transport.batch import simulate_batch

        t0 = time.perf_counter()
        arr = self._check_X(X)
        n = len(arr)
        flow, ev = _flow_and_evaluator(self.config)
        out = {"tau_tot_s": np.full(n, np.nan), "tau_max_s": np.full(n, np.nan),
               "n_steps": np.zeros(n, dtype=np.int64), "horizon_s": np.full(n, np.nan),
               "status": np.zeros(n, dtype=np.int64), "message": [""] * n}
        errors = (ValueError, TransportError, ArithmeticError)
        try:
            batches = [(np.arange(n), simulate_batch(self.config, arr, flow=flow, evaluator=ev))]
        except errors:
            batches = []
            for r in range(n):
                try:
                    batches.append((np.array([r]), simulate_batch(self.config, arr[r:r + 1], flow=flow,
                                                                  evaluator=ev)))
                except errors as exc:
                    out["status"][r] = STATUS_ERROR
                    out["message"][r] = f"{type(exc).__name__}: {exc}"
        for rows, res in batches:
            for col in ("tau_tot_s", "tau_max_s", "n_steps", "horizon_s", "status"):
                out[col][rows] = getattr(res, col)
            for r, msg in zip(rows, res.message):
                out["message"][r] = msg
        out["seconds"] = np.full(n, (time.perf_counter() - t0) / max(n, 1))
        return out


# --------------------------------------------------------------------------- registry
def _squid_from_spec(spec: Mapping[str, Any]) -> SquidModel:
    tree = tomllib.loads(spec["config_toml"])
    cfg = Config(tree, spec.get("preset", "paper"))
    if "config_hash" in spec and cfg.hash() != spec["config_hash"]:
        raise ValueError("squid model spec: the config text does not reproduce its recorded hash "
                         f"({cfg.hash()[:12]} != {spec['config_hash'][:12]})")
    return SquidModel(cfg)


def _ishigami_from_spec(spec: Mapping[str, Any]) -> IshigamiModel:
    return IshigamiModel(delay_s=spec.get("delay_s", 0.0))


#: Model name -> constructor from a spec dict.
MODELS = {"squid": _squid_from_spec, "ishigami": _ishigami_from_spec}

_FROM_SPEC: dict[str, Model] = {}  # per-process memo: one model object per spec


def model_from_spec(spec: Mapping[str, Any]) -> Model:
    """Rebuild a model from :meth:`Model.spec` (memoised per process).

    Raises
    ------
    ValueError : unknown model name (the message lists the valid ones).
    """
    name = spec.get("name") if isinstance(spec, Mapping) else None
    if name not in MODELS:
        raise ValueError(f"model spec: unknown model {name!r}; allowed: {', '.join(repr(m) for m in MODELS)}")
    key = json.dumps(dict(spec), sort_keys=True)
    if key not in _FROM_SPEC:
        _FROM_SPEC[key] = MODELS[name](spec)
    return _FROM_SPEC[key]


#: ``squidflow sweep --model`` choices; ``ishigami-slow`` is a test aid (Ishigami, 0.5 s per chunk).
CLI_MODELS = ("squid", "ishigami", "ishigami-slow")


def make_model(name: str, cfg: Config) -> Model:
    """The model for ``--model NAME`` (one of :data:`CLI_MODELS`) and config ``cfg``."""
    if name == "squid":
        return SquidModel(cfg)
    if name == "ishigami":
        return IshigamiModel()
    if name == "ishigami-slow":
        return IshigamiModel(delay_s=0.5)
    raise ValueError(f"--model: unknown model {name!r}; allowed: {', '.join(repr(m) for m in CLI_MODELS[:2])}")
