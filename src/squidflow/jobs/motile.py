"""The motile part of ``squidflow run`` (MODEL.md §11): ensemble file and the passive reference run."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..transport import simulate


def motile_outputs(cfg, out_dir: Path, res, flow, evaluator) -> dict:
    """Write ``ensemble.npz`` (per-realisation metrics, exits) and return the passive reference metrics.

    The passive reference is the same config with ``motility.enabled = false``
    (the deterministic path of MODEL.md §4), for the comparison lines of the
    ensemble figure and ``metrics.json``.
    """
    passive = simulate(cfg.with_overrides({"motility.enabled": False}), flow=flow, evaluator=evaluator)
    tmp = Path(out_dir) / "ensemble.tmp.npz"
    np.savez_compressed(
        tmp, x0=res.starts[:, 0], total_real=res.total_real, longest_real=res.longest_real,
        tau_tot_real=res.tau_tot_real, tau_max_real=res.tau_max_real, tau_tot_mean=res.tau_tot_s,
        tau_max_mean=res.tau_max_s, tau_tot_se=res.tau_tot_se_s, tau_max_se=res.tau_max_se_s,
        exit_time=res.exit_time, exit_kind=res.exit_kind, horizon_s=res.horizon_s,
        passive_total=passive.total_s, passive_longest=passive.longest_s, passive_tau_tot=passive.tau_tot_s,
        passive_tau_max=passive.tau_max_s, strategy=np.array(cfg["motility.strategy"]),
        swim_speed=cfg["motility.swim_speed"], rotational_diffusion=cfg["motility.rotational_diffusion"])
    tmp.replace(Path(out_dir) / "ensemble.npz")
    return {"tau_tot_s": passive.tau_tot_s, "tau_max_s": passive.tau_max_s,
            "note": "the same config with motility.enabled = false (MODEL.md §4)"}
