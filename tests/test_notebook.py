"""The example notebook ``examples/small_study.ipynb`` runs, and matches the script that writes it.

The notebook is executed in a fresh kernel of this very interpreter
(``sys.executable``), through a kernel spec written to a temporary folder, so
that no user-level ``python3`` kernel spec pointing elsewhere can be picked up.
The kernel inherits the environment: the session's isolated cache
(``SQUIDFLOW_CACHE_DIR``, tests/conftest.py), the output folder
``SQUIDFLOW_EXAMPLE_OUT`` and the Agg matplotlib backend.
"""

from __future__ import annotations

import importlib.util
import json
import os
import sys
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")
pytest.importorskip("SALib")
pytest.importorskip("pyarrow")

from jupyter_client.kernelspec import KernelSpecManager  # noqa: E402  (installed with nbclient)
from jupyter_client.manager import KernelManager  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
NOTEBOOK = EXAMPLES / "small_study.ipynb"
KERNEL = "squidflow-test-python"


def _generator():
    spec = importlib.util.spec_from_file_location("make_small_study", EXAMPLES / "make_small_study.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_notebook_matches_its_generator():
    """The committed notebook is what examples/make_small_study.py writes, without outputs."""
    on_disk = nbformat.read(NOTEBOOK, as_version=4)
    built = _generator().build_notebook()
    assert [(c.cell_type, c.source) for c in on_disk.cells] == [(c.cell_type, c.source) for c in built.cells], \
        "examples/small_study.ipynb is out of date: run `python examples/make_small_study.py`"
    for cell in on_disk.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None, "commit the notebook without outputs"


def _kernel_manager(tmp_path: Path) -> KernelManager:
    kdir = tmp_path / "kernels" / KERNEL
    kdir.mkdir(parents=True)
    (kdir / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "squidflow test kernel", "language": "python",
    }))
    ksm = KernelSpecManager(kernel_dirs=[str(tmp_path / "kernels")], ensure_native_kernel=False)
    return KernelManager(kernel_name=KERNEL, kernel_spec_manager=ksm)


@pytest.mark.slow
def test_small_study_notebook_runs(tmp_path, monkeypatch):
    assert os.environ.get("SQUIDFLOW_CACHE_DIR"), "the session fixture isolates the cache"
    out = tmp_path / "out"
    monkeypatch.setenv("SQUIDFLOW_EXAMPLE_OUT", str(out))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setenv("PYDEVD_DISABLE_FILE_VALIDATION", "1")  # quiet ipykernel's debugger note
    work = tmp_path / "cwd"
    work.mkdir()

    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = nbclient.NotebookClient(nb, km=_kernel_manager(tmp_path), timeout=600,
                                     resources={"metadata": {"path": str(work)}})
    client.execute()  # raises CellExecutionError on the first failing cell

    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors, errors
    sobol = json.loads((out / "sweep" / "sobol.json").read_text())
    for metric in ("tau_tot_s", "tau_max_s"):
        assert sobol[metric]["names"] == ["U_B", "omega", "U_C", "Y0"]
        assert len(sobol[metric]["S1"]) == len(sobol[metric]["ST"]) == 4
    assert sobol["meta"]["n_base"] == 8 and sobol["meta"]["n_rows"] == 80
    assert (out / "sweep" / "subsets.json").is_file()
    assert (out / "small_study.png").stat().st_size > 10_000
    last = [c for c in nb.cells if c.cell_type == "code"][-1]
    shown = [o for o in last.outputs if o.output_type == "display_data"]
    assert shown and "image/png" in shown[0]["data"], "the last code cell shows the figure"
