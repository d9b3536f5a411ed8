"""Compile the transport kernel of a config in a second process (the cold start of ``squidflow run``).

With an empty numba cache, compiling the integrator is the largest single cost of a first
``squidflow run`` (~15 s on one core, docs/performance.md "Cold start").  Numba compiles on one
thread under a process-wide lock, so it cannot overlap other compilations in the same process;
a second process can.  :func:`start` launches ``python -m squidflow.transport.warm CONFIG``,
which runs :func:`squidflow.simulate` for the same config on a tiny geometry (ρ = 2, two
bacteria, the direct evaluator, a few milliseconds of flow): the same kernel with the same
argument types, so numba compiles it and writes it to the shared on-disk cache.  Meanwhile the
parent builds the flow; before its first simulation it calls :func:`wait`, and numba loads the
kernel from the cache.  Nothing is shared but the cache: if the child fails or is slow to start,
the parent compiles as it would have (only the time is lost), and results cannot differ.

Nothing is started when the kernel is already compiled in this process or its cache index
exists (a warm cache), or when ``SQUIDFLOW_NO_WARM`` is set.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

#: Overrides that make the child's problem tiny without changing any argument type.
TINY = {"discretisation.rho": 2.0, "transport.n_bacteria": 2, "flow.evaluator": "direct"}


def _kernel(cfg):
    from . import integrator as I

    return I.integrate_coupled if cfg["transport.integration"] == "coupled" else I.integrate_tasks


def needed(cfg) -> bool:
    """True if the config's transport kernel is neither compiled here nor in the numba cache."""
    if os.environ.get("SQUIDFLOW_NO_WARM") or cfg["motility.enabled"]:
        return False
    kernel = _kernel(cfg)
    if kernel.signatures:
        return False
    try:
        return not Path(kernel._cache._cache_file._index_path).is_file()
    except AttributeError:  # another numba version: the cache layout is unknown, warm anyway
        return True


def start(cfg) -> tuple[subprocess.Popen, Path] | None:
    """Start the compiling child for ``cfg`` if :func:`needed`; returns a handle for :func:`wait`."""
    if not needed(cfg):
        return None
    folder = Path(tempfile.mkdtemp(prefix="squidflow-warm-"))
    path = cfg.write(folder)
    try:
        proc = subprocess.Popen([sys.executable, "-m", "squidflow.transport.warm", str(path)],
                                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    except OSError:
        _remove(folder)
        return None
    return proc, folder


def wait(handle) -> bool:
    """Wait for the child of :func:`start` (None: nothing to wait for); True if it compiled."""
    if handle is None:
        return False
    proc, folder = handle
    try:
        return proc.wait() == 0
    finally:
        _remove(folder)


def cancel(handle) -> None:
    """Stop the child of :func:`start` (after an error in the parent)."""
    if handle is not None:
        handle[0].kill()
        wait(handle)


def _remove(folder: Path) -> None:
    import shutil

    shutil.rmtree(folder, ignore_errors=True)


def main(argv: list[str]) -> int:
    from ..cavity import build_flow
    from ..config import load_config
    from .run import simulate

    cfg = load_config(config_file=argv[0]).with_overrides(TINY)
    flow = build_flow(cfg, cache=False)
    simulate(cfg, flow=flow, cycles=0.01)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
