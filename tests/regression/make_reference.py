"""Write the stored results that ``test_nominal_regression.py`` compares against.

Run once, by hand, when a change of the results is intended (and say why in the
commit)::

    python tests/regression/make_reference.py          # writes data/nominal.json
    python tests/regression/make_reference.py --check  # compares instead of writing

Each case is a tiny run of :func:`squidflow.simulate` (low density, five
bacteria, a short horizon) for one preset, with the exact (direct-sum) velocity
evaluator so that the stored numbers do not depend on interpolation settings.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

DATA = Path(__file__).with_name("data") / "nominal.json"

#: preset, dotted config overrides and swept parameters of each case
CASES: dict[str, dict] = {
    "paper": {
        "preset": "paper",
        "overrides": {"discretisation.rho": 10.0, "flow.evaluator": "direct", "transport.n_bacteria": 5,
                      "transport.horizon_cycles": 2.0},
        "params": {},
    },
    "published-code": {
        "preset": "published-code",
        "overrides": {"discretisation.rho": 5.0, "flow.evaluator": "direct", "transport.n_bacteria": 5,
                      "transport.horizon_fixed_s": 3.0},
        "params": {},
    },
}

#: compared quantities: metrics (s) and the final positions (µm)
METRIC_KEYS = ("tau_tot_s", "tau_max_s", "total_s", "longest_s")


def run_case(case: dict, flow=None) -> dict:
    """The stored summary of one case: metrics, final positions, and (for information) step counts."""
    from squidflow import load_config, simulate
    from squidflow.cavity import build_flow

    cfg = load_config(case["preset"], overrides=case["overrides"])
    if flow is None:
        flow = build_flow(cfg, cache=False)
    r = simulate(cfg, flow=flow, params=case["params"])
    return {
        "horizon_s": r.horizon_s,
        "tau_tot_s": r.tau_tot_s,
        "tau_max_s": r.tau_max_s,
        "total_s": r.total_s.tolist(),
        "longest_s": r.longest_s.tolist(),
        "final_positions_um": r.positions[:, -1].tolist(),
        "final_time_s": float(r.times[-1]),
        "n_steps": r.n_steps.tolist(),
        "method": r.method,
    }


def _provenance() -> dict:
    import squidflow
    from squidflow._numba_cache import source_hash

    root = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True,
                              check=True).stdout.strip()
        dirty = bool(subprocess.run(["git", "status", "--porcelain", "src"], cwd=root, capture_output=True,
                                    text=True, check=True).stdout.strip())
    except (OSError, subprocess.CalledProcessError):
        head, dirty = "unknown", True
    return {"squidflow_version": squidflow.__version__, "git_head": head, "src_modified": dirty,
            "source_hash": source_hash(), "numpy": np.__version__}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="compare with the stored file instead of writing it")
    args = ap.parse_args(argv)
    results = {name: {**case, "result": run_case(case)} for name, case in CASES.items()}
    if args.check:
        stored = json.loads(DATA.read_text())["cases"]
        worst = 0.0
        for name, case in results.items():
            for key in METRIC_KEYS:
                a, b = np.asarray(case["result"][key]), np.asarray(stored[name]["result"][key])
                worst = max(worst, float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300), initial=0.0,
                                                where=np.abs(b) > 0)))
        print(f"largest relative metric difference: {worst:.3g}")
        return 0
    doc = {
        "description": "tiny nominal runs (tests/regression/make_reference.py); compared by "
                       "tests/regression/test_nominal_regression.py",
        "provenance": _provenance(),
        "cases": results,
    }
    DATA.parent.mkdir(parents=True, exist_ok=True)
    DATA.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {DATA}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
