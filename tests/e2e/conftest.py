"""One tiny ``squidflow reproduce --scale quick`` through the CLI, shared by the e2e tests.

Everything is made small through the CLI's own ``--set`` options: ρ = 5, 3
bacteria started at Y0 = 180 µm (so that one reaches a zone in so short a run), one breath
cycle, the direct evaluator (no grid precompute), a 24 × 30
figure grid, 2 animation frames, ``study.quick_n_base`` = 2 (20 sets), 4 × 4
heatmap bins.  Only the convergence stage's densities, which ``reproduce`` takes
from :data:`squidflow.jobs.convergence.DEFAULT_RHOS` (5, 10, 20, 30) and which
no option changes, are cut to (4, 5) by monkeypatching that constant.
"""

from __future__ import annotations

import json

import pytest

TINY = {
    "discretisation.rho": 5.0,
    "transport.n_bacteria": 3,
    "transport.horizon_cycles": 1.0,
    "transport.figure_cycles": 1.0,
    "nominal.Y0": 180.0,
    "flow.evaluator": "direct",
    "figures.grid_nx": 24,
    "figures.grid_ny": 30,
    "figures.animation_frames": 2,
    "figures.dpi": 30,
    "study.quick_n_base": 2,
    "study.heatmap_bins": 4,
    "study.bootstrap_resamples": 20,
}
RHOS = (4.0, 5.0)


def set_args(overrides: dict) -> list[str]:
    out: list[str] = []
    for k, v in overrides.items():
        out += ["--set", f"{k}={json.dumps(v) if isinstance(v, str) else v}"]
    return out


@pytest.fixture(scope="session")
def repro(tmp_path_factory):
    """(output folder, exit code, stderr) of the tiny reproduce run."""
    from squidflow import cli
    import squidflow.jobs.convergence as jc

    out = tmp_path_factory.mktemp("reproduce") / "out"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(jc, "DEFAULT_RHOS", RHOS)
        rc = cli.main(["reproduce", "--scale", "quick", "--workers", "1", *set_args(TINY), "--out", str(out)])
    return out, rc
