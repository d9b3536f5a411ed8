"""The sensitivity sweep: sample, run in chunks, resume, assemble (MODEL.md §6).

:func:`run_sweep` runs one sweep of a model with the options of a
:class:`~squidflow.study.spec.StudySpec`; :func:`run_to_target` (``--target-ci``)
grows a Sobol' sweep N → 2N → … until its intervals are narrow enough;
:func:`sweep_job` is ``squidflow sweep``.

:func:`run_sweep` draws the sample of the spec's method (the Saltelli sample,
:func:`~squidflow.study.sampling.saltelli_sample`, for Sobol'), splits it into
chunks of ``spec.chunk_size`` consecutive rows, computes them with an
executor (:mod:`squidflow.study.executors`) and writes each chunk as soon as it
is finished.  The sweep folder::

    DIR/manifest.json          what the sweep is (below); written first, rewritten at the end of every run
    DIR/samples.npy            the sample matrix, (N (2D + 2), D), columns = problem names
    DIR/config.toml            the resolved config (when the model has one)
    DIR/chunks/chunk-00000.parquet         rows sample_index in [k C, (k + 1) C) of chunk k
    DIR/chunks/chunk-00000.parquet.sha256  its SHA-256, in ``sha256sum`` format
    DIR/results.parquet        every row, sorted by sample_index (when all chunks are done)

Columns of the chunks and of ``results.parquet``: ``sample_index``, the
parameter names (``U_B, omega, U_C, Y0``), the outputs (``tau_tot_s,
tau_max_s``), ``status`` (0 = success), ``message`` (why a set failed, else
``""``), the model's extras (``n_steps``, ``horizon_s``) and ``seconds`` (wall
time per set).  A failed set keeps its row, with a non-zero status, a message
and NaN outputs; no row is ever dropped.

Crash safety.  A chunk is written to a temporary file, flushed, fsync'ed and
renamed over its final name (``os.replace``, atomic); its checksum file is
written the same way *after* it.  A kill at any moment therefore leaves each
chunk either complete with its checksum, or without a checksum (not done), or
as a stray temporary file (deleted on resume).  On ``resume`` a chunk counts as
done only if its checksum matches, it reads back as Parquet, its
``sample_index`` is exactly its range and its parameter columns equal the
matching rows of ``samples.npy``; anything else is deleted (the log says why)
and rerun.  Chunks are never recomputed once valid, and each row's values do
not depend on the chunking, the executor or the thread count, so a resumed
sweep gives the table of an uninterrupted one (apart from ``seconds``).

The manifest records the model (``model``, ``outputs``, ``problem``), the
sample (``method``, ``n_base``, ``n_sets``, ``seed``, ``chunk_size``,
``method_options``, the sha256 of ``samples.npy``), the config (``preset``,
``config_hash``, ``config``), package versions, the git revision, the
:class:`~squidflow.study.spec.StudySpec` of the latest run (``spec``, its
:meth:`~squidflow.study.spec.StudySpec.to_dict`; read it back with
:meth:`~squidflow.study.spec.StudySpec.from_manifest`) and, per invocation, a
``runs`` entry (executor, chunks run and reused, wall time).  ``resume``
refuses a folder whose manifest differs in model, outputs, problem, preset,
config hash, method, n_base, seed or chunk size, naming the keys with both
values; a fresh sweep refuses a folder that already has a manifest.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import io
import json
import math
import platform
import subprocess
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass, replace
from importlib import metadata
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..cache import _atomic_write
from ..config import Config
from ..progress import bar
from .executors import Executor, InProcessExecutor, available_cores, make_executor
from .flows import describe_cost, estimate_cost, plan_flows, prepare_flows
from .models import STATUS_NONFINITE, Model
from .parameters import check_table
from .registry import make_model
from .sampling import METHODS, check_method, method_sample, saltelli_sample
from .spec import StudySpec

__all__ = ["FORMAT_VERSION", "IDENTITY_KEYS", "chunk_path", "read_results", "run_sweep", "run_to_target",
           "sweep_job"]

#: Sweep folder format (bumped if the layout changes).
FORMAT_VERSION = 1

#: Manifest keys that must match for ``resume``.
IDENTITY_KEYS = ("model", "outputs", "problem", "preset", "config_hash", "n_base", "seed", "chunk_size", "method")

#: Values of identity keys in folders written before the key existed.
_IDENTITY_DEFAULTS = {"method": "sobol"}

_VERSIONED = ("squidflow", "numpy", "scipy", "numba", "SALib", "pandas", "pyarrow", "dask", "distributed")


# --------------------------------------------------------------------------- small helpers
def chunk_path(out_dir: str | Path, k: int) -> Path:
    """Path of chunk ``k`` of the sweep folder ``out_dir``."""
    return Path(out_dir) / "chunks" / f"chunk-{k:05d}.parquet"


def _sidecar(path: Path) -> Path:
    return path.with_name(path.name + ".sha256")


def _write_bytes(path: Path, data: bytes) -> None:
    _atomic_write(path, lambda fh: fh.write(data))


def _versions() -> dict[str, str | None]:
    out = {}
    for dist in _VERSIONED:
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = None
    out["python"] = platform.python_version()
    return out


def _git_revision() -> dict[str, Any]:
    """``{"revision": sha or "unknown", "dirty": bool or None}`` of the squidflow source tree."""
    here = Path(__file__).resolve().parent

    def git(*args: str) -> str | None:
        try:
            r = subprocess.run(["git", *args], cwd=here, capture_output=True, text=True, timeout=10)
        except (OSError, subprocess.SubprocessError):
            return None
        return r.stdout.strip() if r.returncode == 0 else None

    # only if this very file is tracked: a venv inside some other repository must not lend its revision
    if git("ls-files", "--error-unmatch", Path(__file__).name) is None:
        return {"revision": "unknown", "dirty": None}
    rev = git("rev-parse", "HEAD")
    status = git("status", "--porcelain", "--untracked-files=no")
    return {"revision": rev or "unknown", "dirty": bool(status) if status is not None else None}


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


@contextmanager
def _folder_lock(out: Path):
    """An exclusive lock on DIR/.lock for the duration of a run (released by the OS on any exit, kill -9 too)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: no lock
        yield
        return
    fh = open(out / ".lock", "a+")
    try:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise ValueError(f"{out}: another squidflow sweep is running in this folder") from None
        yield
    finally:
        fh.close()


# --------------------------------------------------------------------------- chunk tables
def _columns(model: Model) -> list[str]:
    return ["sample_index", *model.names, *model.outputs, "status", "message", *model.extras, "seconds"]


def _chunk_table(model: Model, start: int, rows: np.ndarray, result: dict[str, Any]):
    """The Arrow table of one finished chunk, checked against the model contract."""
    import pyarrow as pa

    m = len(rows)
    missing = [c for c in (*model.outputs, *model.extras, "status", "message", "seconds") if c not in result]
    if missing:
        raise RuntimeError(f"{model.name} model: evaluate() returned no {', '.join(missing)}")
    for c in (*model.outputs, *model.extras, "status", "message", "seconds"):
        if len(result[c]) != m:
            raise RuntimeError(f"{model.name} model: column {c!r} has {len(result[c])} values for {m} rows")
    status = np.asarray(result["status"], dtype=np.int64).copy()
    message = [str(s) for s in result["message"]]
    outputs = {c: np.asarray(result[c], dtype=np.float64) for c in model.outputs}
    # never NaN with status 0: a "successful" non-finite output is flagged, not hidden
    finite = np.logical_and.reduce([np.isfinite(v) for v in outputs.values()]) if outputs else np.ones(m, bool)
    for r in np.flatnonzero((status == 0) & ~finite):
        bad = [c for c, v in outputs.items() if not np.isfinite(v[r])]
        status[r] = STATUS_NONFINITE
        message[r] = f"non-finite {', '.join(bad)} although the run reported success"
    cols: dict[str, Any] = {"sample_index": pa.array(np.arange(start, start + m, dtype=np.int64))}
    for j, name in enumerate(model.names):
        cols[name] = pa.array(np.ascontiguousarray(rows[:, j], dtype=np.float64))
    for c in model.outputs:
        cols[c] = pa.array(outputs[c])
    cols["status"] = pa.array(status)
    cols["message"] = pa.array(message, type=pa.string())
    for c in model.extras:
        cols[c] = pa.array(np.asarray(result[c]))
    cols["seconds"] = pa.array(np.asarray(result["seconds"], dtype=np.float64))
    return pa.table(cols)


def _parquet_bytes(table) -> bytes:
    import pyarrow.parquet as pq

    buf = io.BytesIO()
    pq.write_table(table, buf)
    return buf.getvalue()


def _write_chunk(path: Path, table) -> None:
    data = _parquet_bytes(table)
    _write_bytes(path, data)  # the data first ...
    digest = hashlib.sha256(data).hexdigest()
    _write_bytes(_sidecar(path), f"{digest}  {path.name}\n".encode())  # ... then the proof it is complete


def _read_chunk(path: Path, start: int, stop: int, samples: np.ndarray, columns: list[str],
                names: tuple[str, ...]):
    """``(table, None)`` for a valid chunk, ``(None, reason)`` otherwise (``(None, None)``: absent)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    side = _sidecar(path)
    if not path.exists():
        return None, ("checksum file without its chunk" if side.exists() else None)
    if not side.exists():
        return None, "no checksum file (the run stopped while writing it)"
    data = path.read_bytes()
    try:
        expected = side.read_text().split()[0]
    except (OSError, UnicodeDecodeError, IndexError):
        return None, "unreadable checksum file"
    if hashlib.sha256(data).hexdigest() != expected:
        return None, "checksum mismatch (the file was changed or damaged)"
    try:
        table = pq.read_table(pa.BufferReader(data))
    except (pa.ArrowException, OSError) as exc:
        return None, f"not readable as Parquet ({exc})"
    absent = [c for c in columns if c not in table.column_names]
    if absent:
        return None, f"missing columns {', '.join(absent)}"
    idx = table.column("sample_index").to_numpy()
    if len(idx) != stop - start or not np.array_equal(idx, np.arange(start, stop)):
        return None, f"sample_index is not {start} .. {stop - 1}"
    params = np.column_stack([table.column(n).to_numpy() for n in names])
    if not np.array_equal(params, samples[start:stop]):
        return None, "parameter values differ from samples.npy"
    return table.select(columns), None


def read_results(out_dir: str | Path):
    """``DIR/results.parquet`` as a pandas DataFrame."""
    import pandas as pd

    return pd.read_parquet(Path(out_dir) / "results.parquet")


# --------------------------------------------------------------------------- manifest
def _identity(model: Model, cfg: Config | None, spec: StudySpec) -> dict[str, Any]:
    return {"model": model.name, "outputs": list(model.outputs), "problem": model.problem(),
            "preset": cfg.preset if cfg is not None else None,
            "config_hash": cfg.hash() if cfg is not None else None,
            "n_base": spec.n_base, "seed": spec.seed, "chunk_size": spec.chunk_size, "method": spec.method}


def _short(key: str, value: Any) -> str:
    if key == "config_hash" and isinstance(value, str):
        return value[:12]
    return json.dumps(value)


def _config_differences(old: dict | None, new: dict | None, defaults: dict | None = None) -> list[str]:
    """``section.key`` differences; with ``defaults``, a key ``old`` lacks (added to
    squidflow later) counts only when ``new`` sets it away from its default."""
    if not isinstance(old, dict) or not isinstance(new, dict):
        return []
    diffs = []
    for s in sorted(set(old) | set(new)):
        a, b = old.get(s, {}), new.get(s, {})
        for k in sorted(set(a) | set(b)):
            if defaults is not None and k not in a and k in b and defaults.get(s, {}).get(k) == b[k]:
                continue
            if a.get(k) != b.get(k):
                diffs.append(f"{s}.{k} = {json.dumps(a.get(k))} in the folder, {json.dumps(b.get(k))} in this run")
    return diffs


def _check_resume(out: Path, manifest: dict, identity: dict, cfg: Config | None) -> None:
    if cfg is not None and manifest.get("config_hash") == cfg.hash_as_of(manifest.get("config")):
        # made before some config keys existed, and those keys are at their defaults
        identity = dict(identity, config_hash=manifest["config_hash"])
    bad = [f"{k}: {_short(k, manifest.get(k, _IDENTITY_DEFAULTS.get(k)))} in the folder, "
           f"{_short(k, identity[k])} in this run"
           for k in IDENTITY_KEYS if manifest.get(k, _IDENTITY_DEFAULTS.get(k)) != identity[k]]
    if manifest.get("format") != FORMAT_VERSION:
        bad.insert(0, f"format: {manifest.get('format')!r} in the folder, {FORMAT_VERSION} in this version")
    if not bad:
        return
    diffs = _config_differences(manifest.get("config"), cfg.to_dict() if cfg is not None else None)
    detail = f" (config keys that differ: {'; '.join(diffs)})" if diffs else ""
    raise ValueError(f"--resume {out}: the folder was made with other settings: {'; '.join(bad)}{detail}. "
                     f"Repeat the original command with --resume, or choose another --out")


def _read_manifest(out: Path) -> dict:
    path = out / "manifest.json"
    if not path.is_file():
        raise ValueError(f"--resume {out}: no manifest.json there, so nothing to resume; "
                         f"start the sweep without --resume")
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ValueError(f"--resume {out}: cannot read manifest.json ({exc})") from None


def _write_manifest(out: Path, manifest: dict) -> None:
    _write_bytes(out / "manifest.json", (json.dumps(manifest, indent=1) + "\n").encode())


def _save_samples(path: Path, samples: np.ndarray) -> str:
    buf = io.BytesIO()
    np.save(buf, samples, allow_pickle=False)
    data = buf.getvalue()
    _write_bytes(path, data)
    return hashlib.sha256(data).hexdigest()


def _load_samples(out: Path, manifest: dict) -> np.ndarray:
    path = out / "samples.npy"
    want = manifest.get("samples", {}).get("sha256")
    if not path.is_file():
        raise ValueError(f"--resume {out}: samples.npy is missing; the folder cannot be resumed")
    data = path.read_bytes()
    if hashlib.sha256(data).hexdigest() != want:
        raise ValueError(f"--resume {out}: samples.npy does not match the checksum in manifest.json "
                         f"(damaged or replaced); the folder cannot be resumed")
    return np.load(io.BytesIO(data), allow_pickle=False)


# --------------------------------------------------------------------------- flow-changing parameters
def _prepare_flows(model: Model, cfg: Config | None, samples: np.ndarray, say, spec: StudySpec) -> None:
    """Plan, cost and solve the one-off flows of a model with flow-changing parameters (MODEL.md §12)."""
    table = getattr(model, "table", None)
    if table is None or cfg is None or not table.kinds()["flow"]:
        return
    plan = plan_flows(cfg, table, samples)
    say(f"flow-changing parameters {', '.join(table.kinds()['flow'])}: {len(plan.flows)} distinct flows "
        f"({len(plan.matrices)} distinct matrices), {plan.n_oneoff_sets} of {len(samples)} sets on them; "
        f"measuring the cost on the first flow")
    est = estimate_cost(cfg, plan)
    k = spec.workers or available_cores()
    chunks = -(-len(samples) // spec.chunk_size)
    say("cost: " + describe_cost(est, k, chunks))
    limit = spec.max_cost_s
    if est["seconds"] > limit and not spec.allow_expensive:
        raise ValueError(f"the estimated cost of the new flow solves and sets, {est['seconds']:.0f} CPU s, is above "
                         f"study.max_cost_s = {limit:g} s; run with --allow-expensive, reduce N or the "
                         f"flow-changing parameters, or raise study.max_cost_s")
    res = prepare_flows(cfg, plan, say)
    say(f"flows: {res['flows']} one-off flows solved or found in the cache in {res['seconds']:.0f} s")


# --------------------------------------------------------------------------- the sweep
def _say(progress: bool, log: Callable[[str], None] | None) -> Callable[[str], None]:
    if log is not None:
        return log
    if progress:
        return lambda msg: print(f"[squidflow] sweep: {msg}", file=sys.stderr, flush=True)
    return lambda msg: None


@dataclass
class _Plan:
    """One run of a sweep as settled before the folder is touched (step 1 of :func:`run_sweep`)."""

    out: Path
    cfg: Config | None          # the config recorded (hash, preset, config.toml)
    identity: dict[str, Any]    # the manifest keys ``resume`` compares (IDENTITY_KEYS)
    columns: list[str]          # of every chunk and of results.parquet
    executor: Executor          # validated, not started
    manifest: dict | None       # the folder's manifest when resuming
    samples: np.ndarray | None  # a fresh sweep's sample (when resuming it is read from the folder, under the lock)


def _check_model_table(model: Model, spec: StudySpec) -> None:
    """The spec's study table must be the model's: a squid model is built from its config's table."""
    cfg = getattr(model, "config", None)
    if isinstance(cfg, Config) and not spec.table_matches(cfg):
        raise ValueError(f"--param / study.parameters: the spec's study table (params, dummy) is not the one the "
                         f"{model.name} model was built with (its config's study.parameters, study.dummy); build "
                         f"the model from spec.apply(cfg), e.g. squidflow.study.registry.make_model('squid', "
                         f"spec.apply(cfg))")


def _plan(model: Model, spec: StudySpec, out_dir: str | Path, config: Config | None, say) -> _Plan:
    """Check everything that can be checked without running, and draw a fresh sweep's sample."""
    _check_model_table(model, spec)
    check_method(spec.method, model.problem())
    ex = make_executor(spec.executor, workers=spec.workers, scheduler=spec.scheduler, log=say)  # starts nothing yet
    if spec.scheduler is not None and spec.workers is not None:
        say(f"--workers {spec.workers} is ignored with --scheduler (the scheduler's workers do the work)")
    cfg = config if config is not None else model.config
    out = Path(out_dir)
    identity = _identity(model, cfg, spec)
    manifest = None
    if spec.resume:
        manifest = _read_manifest(out)
        _check_resume(out, manifest, identity, cfg)
    elif (out / "manifest.json").exists():
        raise ValueError(f"{out} already holds a sweep (manifest.json); continue it with --resume, "
                         f"or choose another --out")
    elif (out / "results.parquet").exists() or any((out / "chunks").glob("chunk-*")):
        raise ValueError(f"{out} holds sweep results but no manifest.json, so they cannot be checked; "
                         f"remove them or choose another --out")
    samples = None if spec.resume else method_sample(spec.method, identity["problem"], spec.n_base, spec.seed,
                                                     **_method_options(spec))
    return _Plan(out, cfg, identity, _columns(model), ex, manifest, samples)


def _method_options(spec: StudySpec) -> dict[str, int]:
    return {"levels": spec.morris_levels, "fast_m": spec.fast_m}


def _open_folder(model: Model, spec: StudySpec, plan: _Plan, say) -> tuple[np.ndarray, dict]:
    """The sample and the manifest: read back when resuming (and the one-off flows prepared), else written."""
    out, cfg = plan.out, plan.cfg
    if spec.resume:
        samples = _load_samples(out, plan.manifest)
        _prepare_flows(model, cfg, samples, say, spec)
        return samples, plan.manifest
    samples = plan.samples
    digest = _save_samples(out / "samples.npy", samples)
    if cfg is not None:
        cfg.write(out)
    manifest = {
        "format": FORMAT_VERSION, **plan.identity,
        "n_sets": len(samples), "n_chunks": math.ceil(len(samples) / spec.chunk_size),
        "columns": plan.columns,
        "sampler": METHODS[spec.method][0].replace("(problem, N", "(problem, n_base"),
        "method_options": _method_options(spec) if spec.method in ("morris", "fast") else {},
        "spec": spec.to_dict(),
        "samples": {"file": "samples.npy", "shape": list(samples.shape), "sha256": digest},
        "config": cfg.to_dict() if cfg is not None else None,
        **({"stochastic": {"realisations": model.realisations, "seed": model.seed}}
           if getattr(model, "realisations", None) else {}),
        "versions": _versions(), "git": _git_revision(), "created": _now(), "runs": [],
    }
    _write_manifest(out, manifest)  # last: from now on the folder is a sweep
    return samples, manifest


def _chunk_range(k: int, chunk_size: int, n: int) -> tuple[int, int]:
    return k * chunk_size, min(n, (k + 1) * chunk_size)


def _pending_chunks(model: Model, spec: StudySpec, plan: _Plan, samples: np.ndarray, say) -> list[int]:
    """The chunks still to run; a stray temporary file or an invalid chunk is deleted (and logged)."""
    out, n = plan.out, len(samples)
    n_chunks = math.ceil(n / spec.chunk_size)
    chunk_dir = out / "chunks"
    chunk_dir.mkdir(exist_ok=True)
    for tmp in sorted(chunk_dir.glob("*.tmp")):
        tmp.unlink()
        say(f"removed {tmp.name} (left by an interrupted write)")
    todo: list[int] = []
    for k in range(n_chunks):
        start, stop = _chunk_range(k, spec.chunk_size, n)
        path = chunk_path(out, k)
        table, reason = _read_chunk(path, start, stop, samples, plan.columns, model.names)
        if table is not None:
            continue
        if reason is not None:
            say(f"{path.name}: {reason}; deleted, it will be rerun")
            path.unlink(missing_ok=True)
            _sidecar(path).unlink(missing_ok=True)
        todo.append(k)
    if spec.resume:
        say(f"resuming: {n_chunks - len(todo)} of {n_chunks} chunks finished and verified (reused), "
            f"{len(todo)} to run")
    return todo


def _run_chunks(model: Model, spec: StudySpec, plan: _Plan, samples: np.ndarray, todo: list[int],
                run_entry: dict[str, Any], progress: bool, say) -> None:
    """Compute the chunks ``todo`` on the executor, writing each as it arrives."""
    n, c, ex = len(samples), spec.chunk_size, plan.executor
    model.prepare()  # warm the on-disk caches once, before several workers start at once
    if not isinstance(ex, InProcessExecutor):
        model.release()
    model_spec = model.spec()
    tasks = [(k, samples[slice(*_chunk_range(k, c, n))]) for k in todo]
    n_failed_new = 0
    with ex:
        say(f"running {len(todo)} chunks on {ex.description}")
        run_entry.update(workers=ex.workers if ex.name == "local" or spec.scheduler is None else None,
                         executor_description=ex.description)
        pbar, _ = bar(sum(len(r) for _, r in tasks), "sweep", "set", progress)
        with pbar:
            for k, result in ex.run(model_spec, tasks):
                start, stop = _chunk_range(k, c, n)
                rows = samples[start:stop]
                table = _chunk_table(model, start, rows, result)
                _write_chunk(chunk_path(plan.out, k), table)
                n_failed_new += int(np.count_nonzero(table.column("status").to_numpy() != 0))
                run_entry["chunks_run"] += 1
                run_entry["sets_run"] += len(rows)
                pbar.update(len(rows))
                if n_failed_new:
                    pbar.set_postfix(failed=n_failed_new, refresh=False)


def _finalise(model: Model, spec: StudySpec, plan: _Plan, samples: np.ndarray, manifest: dict,
              run_entry: dict[str, Any], t0: float) -> Path:
    """Assemble ``results.parquet`` from every chunk (each re-verified) and record the run in the manifest."""
    import pyarrow as pa

    out, n = plan.out, len(samples)
    tables = []
    for k in range(math.ceil(n / spec.chunk_size)):
        start, stop = _chunk_range(k, spec.chunk_size, n)
        table, reason = _read_chunk(chunk_path(out, k), start, stop, samples, plan.columns, model.names)
        if table is None:
            raise RuntimeError(f"{chunk_path(out, k)}: {reason or 'missing'} after the run; "
                               f"was the folder changed meanwhile? Run again with --resume")
        tables.append(table)
    results = pa.concat_tables(tables)
    results_path = out / "results.parquet"
    data = _parquet_bytes(results)
    _write_bytes(results_path, data)
    status = results.column("status").to_numpy()
    run_entry.update(finished=_now(), seconds=round(time.perf_counter() - t0, 3),
                     n_failed=int(np.count_nonzero(status != 0)))
    manifest["runs"] = [*manifest.get("runs", []), run_entry]
    manifest["spec"] = spec.to_dict()  # the spec of the latest run (a folder made before it was recorded gains it)
    manifest["results"] = {"file": "results.parquet", "sha256": hashlib.sha256(data).hexdigest(),
                           "n_rows": n, "n_failed": run_entry["n_failed"], "completed": run_entry["finished"]}
    _write_manifest(out, manifest)
    return results_path


def run_sweep(model: Model, spec: StudySpec, out_dir: str | Path, *, config: Config | None = None,
              progress: bool = True, log: Callable[[str], None] | None = None) -> Path:
    """Run (or resume) the sweep of ``model`` with the options ``spec`` into ``out_dir``.

    The steps: the plan (checks, the executor, the fresh sample), the one-off flows
    of flow-changing parameters, then under the folder lock the sample and the
    manifest, the pending chunks, running them, and ``results.parquet`` with the
    manifest's run entry.

    Parameters
    ----------
    model : Model
        What the sweep evaluates (squid, motile squid, Ishigami, ...); a squid model
        must have been built with the spec's study table
        (``make_model("squid", spec.apply(cfg))``; :func:`sweep_job` does this).
    spec : StudySpec
        The sweep's options: method and N, seed, study table, chunk size, executor,
        workers, scheduler, resume, the cost guard; with ``spec.target_ci`` the sweep
        is the stopping rule (:func:`run_to_target`).
    out_dir : str or Path
        The sweep folder (its layout is in the :mod:`squidflow.study.sweep` docstring).
    config : Config, optional
        The resolved config to record (hash, preset, ``config.toml``), as given;
        default ``model.config`` (None for the Ishigami model).
    progress : bool
        Show a progress bar (sets, rate, ETA) and log lines on stderr.
    log : callable, optional
        ``log(line)`` for one-line messages (default: stderr when ``progress``).

    Returns
    -------
    Path
        ``out_dir/results.parquet``: one row per parameter set, in sample order.

    Raises
    ------
    TypeError
        If ``spec`` is not a :class:`~squidflow.study.StudySpec`.
    ValueError
        A method the model's problem does not allow (groups); a spec whose study
        table is not the model's; ``resume`` without a manifest or with a
        mismatching one; a fresh sweep into a folder that already holds one; a flow
        study above ``spec.max_cost_s`` without ``allow_expensive``.  (Bad options
        are refused when the spec is made.)
    ConnectionError
        An unreachable Dask scheduler.
    """
    if not isinstance(spec, StudySpec):
        raise TypeError(f"run_sweep: spec must be a StudySpec, got {type(spec).__name__} "
                        f"(run_sweep(model, spec, out_dir); StudySpec.from_config(cfg, n_base=...))")
    if spec.target_ci is not None:
        return run_to_target(model, spec, out_dir, config=config, progress=progress, log=log)
    return _sweep_once(model, spec, out_dir, config=config, progress=progress, say=_say(progress, log))


def _sweep_once(model: Model, spec: StudySpec, out_dir: str | Path, *, config: Config | None, progress: bool,
                say) -> Path:
    t0 = time.perf_counter()
    plan = _plan(model, spec, out_dir, config, say)
    if plan.samples is not None:
        _prepare_flows(model, plan.cfg, plan.samples, say, spec)
    plan.out.mkdir(parents=True, exist_ok=True)
    with _folder_lock(plan.out):
        samples, manifest = _open_folder(model, spec, plan, say)
        n_chunks = math.ceil(len(samples) / spec.chunk_size)
        say(f"{len(samples)} sets ({spec.method}, N = {spec.n_base}: {METHODS[spec.method][2]}), {n_chunks} chunks "
            f"of up to {spec.chunk_size}; model {model.name!r}; folder {plan.out}")
        todo = _pending_chunks(model, spec, plan, samples, say)
        run_entry = {"started": _now(), "resume": spec.resume, "executor": spec.executor, "workers": spec.workers,
                     "scheduler": spec.scheduler, "chunks_reused": n_chunks - len(todo), "chunks_run": 0,
                     "sets_run": 0}
        if todo:
            _run_chunks(model, spec, plan, samples, todo, run_entry, progress, say)
        return _finalise(model, spec, plan, samples, manifest, run_entry, t0)


# --------------------------------------------------------------------------- the --target-ci stopping rule
def _extend_folder(out: Path, cfg: Config, new_n: int, say) -> Config:
    """Grow the Saltelli sweep in ``out`` to ``new_n`` base samples, keeping every finished chunk."""
    manifest = json.loads((out / "manifest.json").read_text())
    old = np.load(out / "samples.npy", allow_pickle=False)
    new = saltelli_sample(manifest["problem"], new_n, manifest["seed"])
    if not np.array_equal(new[:len(old)], old):
        raise RuntimeError(f"{out}: the sample of size {new_n} does not start with the finished one; "
                           f"cannot extend (SALib changed its sampler?)")
    cfg_new = cfg.with_overrides({"study.n_base": new_n})
    digest = _save_samples(out / "samples.npy", new)
    cfg_new.write(out)
    chunk = manifest["chunk_size"]
    manifest.update(n_base=new_n, n_sets=len(new), n_chunks=math.ceil(len(new) / chunk),
                    config_hash=cfg_new.hash(), config=cfg_new.to_dict(),
                    samples={"file": "samples.npy", "shape": list(new.shape), "sha256": digest})
    if isinstance(manifest.get("spec"), dict):
        manifest["spec"]["n_base"] = new_n
    manifest.setdefault("extended", []).append({"from": len(old), "to": len(new)})
    _write_manifest(out, manifest)
    say(f"extended the sample from {len(old)} to {len(new)} rows (N = {new_n}); finished chunks are kept")
    return cfg_new


def run_to_target(model: Model, spec: StudySpec, out_dir: str | Path, *, config: Config | None = None,
                  progress: bool = True, log: Callable[[str], None] | None = None) -> Path:
    """The stopping rule: a Sobol' sweep whose N doubles until the indices are precise enough.

    Runs N = ``spec.n_base``, then 2N, 4N, … (reusing every finished set) until every
    S1 and ST bootstrap half-width of every metric is below ``spec.target_ci``, or N
    would exceed ``spec.n_max`` (default 8 × the start N).  The history is in
    ``DIR/target.json``; the folder ends as an ordinary sweep of the last N (analyse
    it with ``squidflow analyze``).

    Parameters
    ----------
    model : Model
        What the sweep evaluates.
    spec : StudySpec
        The sweep's options, with ``target_ci`` set (a half-width, e.g. 0.05).
    out_dir : str or Path
        The sweep folder.
    config : Config, optional
        The analysis settings (``study.bootstrap_resamples``, ``study.confidence``,
        ``study.analysis_seed``); default ``model.config``, required for a model
        without one.  The spec is written into it (:meth:`StudySpec.apply`) and it is
        recorded as the folder's config.
    progress : bool
        Show a progress bar and log lines on stderr.
    log : callable, optional
        ``log(line)`` for one-line messages (default: stderr when ``progress``).

    Returns
    -------
    Path
        ``out_dir/results.parquet`` of the last N.

    Raises
    ------
    ValueError
        Without ``spec.target_ci`` or a config, and as :func:`run_sweep`.
    """
    from .analysis import _write_json, load_sweep, n_factors, row_status, sobol_indices
    from .convergence import _arr

    if not isinstance(spec, StudySpec) or spec.target_ci is None:
        raise ValueError("--target-ci: bad value None; allowed: a number > 0 (a half-width, e.g. 0.02); "
                         "run_to_target needs spec.target_ci")
    cfg = config if config is not None else model.config
    if cfg is None:
        raise ValueError(f"--target-ci: the stopping rule reads study.bootstrap_resamples, study.confidence and "
                         f"study.analysis_seed from a config, and the {model.name} model has none; pass config=")
    cfg = spec.apply(cfg)
    target = spec.target_ci
    out = Path(out_dir)
    n = spec.n_base
    cap = spec.n_max if spec.n_max is not None else 8 * n
    say = _say(progress, log)
    if spec.resume and (out / "manifest.json").is_file():
        # the folder's N and chunk size (the first run may have reduced the chunk size, below)
        manifest = json.loads((out / "manifest.json").read_text())
        n = manifest["n_base"]
        cfg = cfg.with_overrides({"study.n_base": n, "study.chunk_size": manifest["chunk_size"]})
        if model.name == "squid" and manifest["chunk_size"] != spec.chunk_size:
            model = make_model("squid", cfg)
    rows0 = n * (2 * n_factors(model.problem()) + 2)
    chunk = cfg["study.chunk_size"]
    if rows0 % chunk and not (out / "manifest.json").is_file():
        # every chunk must stay full when N doubles, or the last one would be rerun: the largest divisor
        chunk = max(c for c in range(1, min(chunk, rows0) + 1) if rows0 % c == 0)
        say(f"chunk size {cfg['study.chunk_size']} -> {chunk} (divides the {rows0} rows of N = {n}, so every "
            f"finished chunk is reused when N doubles)")
        cfg = cfg.with_overrides({"study.chunk_size": chunk})
        if model.name == "squid":
            model = make_model("squid", cfg)
    history = []
    model_name = model.name
    the_model = model
    while True:
        # the spec of this round: its N and chunk size, the cap made explicit (it was relative to the start N)
        round_spec = replace(spec, n_base=n, chunk_size=cfg["study.chunk_size"], n_max=max(cap, n),
                             resume=spec.resume or (out / "manifest.json").is_file())
        path = _sweep_once(the_model, round_spec, out, config=cfg, progress=progress, say=say)
        sweep = load_sweep(out)
        rows = row_status(sweep.table, sweep.samples, sweep.names, sweep.outputs)
        if rows.bad.any():
            raise ValueError(f"{out}: {int(rows.bad.sum())} missing or failed rows; the stopping rule needs every row")
        hw = {}
        for i, m in enumerate(sweep.outputs):
            res = sobol_indices(rows.Y[:, i], sweep.problem, resamples=cfg["study.bootstrap_resamples"],
                                confidence=cfg["study.confidence"], seed=cfg["study.analysis_seed"])
            hw[m] = float(np.nanmax(np.r_[_arr(res["S1_conf"]), _arr(res["ST_conf"])]))
        worst = max(hw.values())
        history.append({"N": n, "n_sets": len(sweep.samples), "max_half_width": hw, "target": target})
        say(f"N = {n}: largest S1/ST half-width {worst:.4f} (target {target:g})")
        done = worst < target
        if done or 2 * n > cap:
            if not done:
                say(f"stopping at the cap N = {n} (--n-max {cap}) with half-width {worst:.4f} >= {target:g}")
            _write_json(out / "target.json", {"target": target, "n_max": cap, "reached": done, "history": history})
            return path
        cfg = _extend_folder(out, cfg, 2 * n, say)
        n *= 2
        the_model = make_model(model_name, cfg) if model_name == "squid" else model


# --------------------------------------------------------------------------- the command
def sweep_job(cfg: Config, spec: StudySpec | None, out_dir: str | Path, *, model: str = "squid",
              verbose: bool = True) -> dict[str, Any]:
    """``squidflow sweep``: run (or resume) the sweep of ``model`` (a ``--model`` name) with the options
    ``spec`` (default ``StudySpec.from_config(cfg)``) over the config ``cfg``.

    The spec is written into the config (:meth:`StudySpec.apply`: method, N, seed, chunk size,
    study table) so that ``config.toml`` and the manifest record the values actually used; the
    model is built from that config and its study table checked
    (:func:`~squidflow.study.parameters.check_table`) before anything runs.  With
    ``spec.target_ci`` (Sobol' only) the sweep is the stopping rule of :func:`run_to_target`:
    double N, reusing every finished set, until every S1 and ST interval half-width is below
    ``target_ci`` or N reaches ``n_max``.

    Returns a summary (``results``, ``n_sets``, ``n_failed``, ``seconds``,
    ``chunks_run``, ``chunks_reused``, ``sets_run``) and, if ``verbose``,
    prints it as one line.
    """
    spec = spec if spec is not None else StudySpec.from_config(cfg)
    if model != "squid" and list(spec.params) != cfg["study.parameters"]:
        raise ValueError(f"--param: study parameters are config keys of the squid model; --model {model} has "
                         f"fixed inputs (use --dummy to add an ignored one)")
    cfg = spec.apply(cfg)
    the_model = make_model(model, cfg)
    table = getattr(the_model, "table", None)
    if table is not None:
        check_table(cfg, table)
        if verbose and not table.default:
            for p in table.parameters:
                print(f"[squidflow] sweep: parameter {p.describe()}", file=sys.stderr)
    t0 = time.perf_counter()
    path = run_sweep(the_model, spec, out_dir, config=cfg, progress=verbose)
    seconds = time.perf_counter() - t0
    manifest = json.loads((Path(out_dir) / "manifest.json").read_text())
    run = manifest["runs"][-1]
    summary = {"results": str(path), "n_sets": manifest["n_sets"], "n_failed": manifest["results"]["n_failed"],
               "seconds": seconds, "chunks_run": run["chunks_run"], "chunks_reused": run["chunks_reused"],
               "sets_run": run["sets_run"]}
    if verbose:
        rate = f", {run['sets_run'] / seconds:.1f} sets/s" if run["sets_run"] and seconds > 0 else ""
        print(f"[squidflow] sweep: {summary['n_sets']} sets, {summary['n_failed']} failed, wall time "
              f"{seconds:.1f} s{rate} ({summary['chunks_run']} chunks run, {summary['chunks_reused']} reused); "
              f"results in {path}")
    return summary
