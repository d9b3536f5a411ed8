"""Shared fixtures: seeded RNGs, an isolated on-disk cache, small configs, a notebook runner."""

from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from squidflow.config import load_config


@pytest.fixture(autouse=True, scope="session")
def _isolated_cache(tmp_path_factory):
    """Every test session gets its own flow cache (never the user's)."""
    mp = pytest.MonkeyPatch()
    mp.setenv("SQUIDFLOW_CACHE_DIR", str(tmp_path_factory.mktemp("squidflow-cache")))
    np.random.seed(12345)
    yield
    mp.undo()


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def small_paper():
    """The paper preset at a low density (fast solves)."""
    return load_config("paper", overrides={"discretisation.rho": 10.0})


@pytest.fixture(scope="session")
def small_flow(small_paper):
    from squidflow.flow import build_flow

    return build_flow(small_paper)


@pytest.fixture
def run_notebook(tmp_path, monkeypatch):
    """Execute a notebook in a fresh kernel of this very interpreter; returns the executed notebook.

    The kernel is ``sys.executable`` through a kernel spec written to a temporary
    folder, so that no user-level ``python3`` kernel spec pointing elsewhere can be
    picked up. It inherits the environment: the session's isolated cache
    (``SQUIDFLOW_CACHE_DIR``, :func:`_isolated_cache`), numba's cache folder, any
    variable the test sets with ``monkeypatch``, and the Agg matplotlib backend.
    The working directory is a new empty folder. Raises
    ``nbclient.exceptions.CellExecutionError`` on the first failing cell.
    """
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    from jupyter_client.kernelspec import KernelSpecManager
    from jupyter_client.manager import KernelManager

    assert os.environ.get("SQUIDFLOW_CACHE_DIR"), "the session fixture isolates the cache"
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setenv("PYDEVD_DISABLE_FILE_VALIDATION", "1")  # quiet ipykernel's debugger note
    kernel = "squidflow-test-python"

    def run(path, *, timeout: int = 600):
        root = Path(tempfile.mkdtemp(prefix="nb-", dir=tmp_path))
        kdir = root / "kernels" / kernel
        kdir.mkdir(parents=True)
        (kdir / "kernel.json").write_text(json.dumps({
            "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
            "display_name": "squidflow test kernel", "language": "python",
        }))
        ksm = KernelSpecManager(kernel_dirs=[str(root / "kernels")], ensure_native_kernel=False)
        work = root / "cwd"
        work.mkdir()
        nb = nbformat.read(path, as_version=4)
        client = nbclient.NotebookClient(nb, km=KernelManager(kernel_name=kernel, kernel_spec_manager=ksm),
                                         timeout=timeout, resources={"metadata": {"path": str(work)}})
        client.execute()
        return nb

    return run


# ----------------------------------------------------------------------------- the order of test files
# `make test` gives whole files to two workers (pytest-xdist, --dist loadfile --no-loadscope-reorder), each
# taking the next file in collection order when it is free.  Files are put longest first by the seconds
# recorded in tests/durations.json, so that short files fill the end and no worker runs a long file alone
# at the tail (docs/testing.md).  A file not recorded there goes first (a new file may be long).
# `pytest --record-durations tests/durations.json` rewrites it from a run.
DURATIONS = Path(__file__).with_name("durations.json")


def pytest_addoption(parser):
    parser.addoption("--record-durations", metavar="PATH", default=None,
                     help="write each test file's seconds (setup, call and teardown) to PATH as JSON")


def _file_of(nodeid: str) -> str:
    return nodeid.split("::", 1)[0]


def pytest_collection_modifyitems(session, config, items):
    try:
        seconds = json.loads(DURATIONS.read_text())
    except (OSError, ValueError):
        return
    first = {}
    for i, item in enumerate(items):
        first.setdefault(_file_of(item.nodeid), i)
    unknown = float("inf")
    items.sort(key=lambda it: (-seconds.get(_file_of(it.nodeid), unknown), first[_file_of(it.nodeid)]))


_RECORDED: dict[str, float] = {}


def pytest_runtest_logreport(report):
    _RECORDED[_file_of(report.nodeid)] = _RECORDED.get(_file_of(report.nodeid), 0.0) + report.duration


def pytest_sessionfinish(session, exitstatus):
    path = session.config.getoption("--record-durations")
    if path and not hasattr(session.config, "workerinput") and _RECORDED:
        Path(path).write_text(json.dumps({k: round(v, 1) for k, v in
                                          sorted(_RECORDED.items(), key=lambda kv: -kv[1])}, indent=1) + "\n")
