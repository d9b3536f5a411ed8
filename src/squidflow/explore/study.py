"""The data of the study view: a results folder, read safely, as plain tables.

:class:`ResultsFolder` is the only way the server touches user files: every
path is resolved (symlinks followed) and refused unless it lies inside the
folder given with ``--results``.  :func:`study_tables` turns a sweep folder
(``squidflow sweep`` + ``analyze``: manifest.json, results.parquet,
sobol.json, subsets.json) into what the page draws: the subset PDFs, the
binned-mean heatmaps of every parameter pair and metric, the Sobol' indices
and a short list of notable parameter sets, each with the live-view query
that opens its trajectories.
"""

from __future__ import annotations

import os
from pathlib import Path
from urllib.parse import urlencode

import numpy as np

from ..study.heatmaps import binned_mean, parameter_pairs
from ..transport import PARAMETERS

__all__ = ["ResultsFolder", "live_query", "study_tables"]

#: Files of a sweep folder the study view reads (load_study's inputs).
SWEEP_FILES = ("manifest.json", "results.parquet", "sobol.json", "subsets.json", "extremes.npz",
               "nominal.json", "config.toml")
N_NOTABLE = 5  # sets with the lowest and the highest value of each metric in the sets table


class ResultsFolder:
    """A folder whose files (and only those) the server may read."""

    def __init__(self, root: str | Path):
        p = Path(root)
        if not p.is_dir():
            raise ValueError(f"--results: {str(root)!r} is not a folder; give a reproduce or sweep output folder")
        self.root = p.resolve()

    def resolve(self, rel: str) -> Path:
        """The file ``rel`` (relative, '/'-separated) inside the folder, else PermissionError or FileNotFoundError."""
        if not isinstance(rel, str) or "\x00" in rel or "\\" in rel:
            raise PermissionError(f"refused path {rel!r}")
        parts = [s for s in rel.split("/") if s not in ("", ".")]
        if rel.startswith("/") or any(s == ".." for s in parts) or (parts and ":" in parts[0]):
            raise PermissionError(f"refused path {rel!r}: only paths inside the results folder are served")
        path = (self.root.joinpath(*parts)).resolve()
        if not path.is_relative_to(self.root):
            raise PermissionError(f"refused path {rel!r}: it leads outside the results folder")
        if not path.is_file():
            raise FileNotFoundError(f"no file {rel!r} in the results folder")
        return path

    def sweep_dir(self) -> Path | None:
        """The sweep folder: the root itself, or its ``sweep/`` subfolder (a reproduce folder)."""
        for cand in (self.root, self.root / "sweep"):
            if (cand / "manifest.json").is_file() and cand.resolve().is_relative_to(self.root):
                return cand.resolve()
        return None

    def check_sweep_files(self, sweep: Path) -> None:
        """Refuse a sweep folder whose inputs (e.g. symlinks) lead outside the results folder."""
        for name in SWEEP_FILES:
            f = sweep / name
            if f.exists() and not f.resolve().is_relative_to(self.root):
                raise PermissionError(f"{name} in {sweep} leads outside the results folder; not read")

    def images(self) -> list[str]:
        """Relative paths of the PNG and GIF figures inside the folder (sorted, at most 3 levels deep)."""
        out = []
        for dirpath, dirnames, filenames in os.walk(self.root):
            depth = len(Path(dirpath).relative_to(self.root).parts)
            if depth >= 3:
                dirnames[:] = []
            for name in filenames:
                if name.lower().endswith((".png", ".gif")):
                    rel = (Path(dirpath) / name).relative_to(self.root).as_posix()
                    try:
                        self.resolve(rel)
                    except (PermissionError, FileNotFoundError):
                        continue
                    out.append(rel)
        return sorted(out)


def live_query(params: dict) -> str:
    """The live-view URL (relative) for a parameter set."""
    return "/?" + urlencode({k: f"{float(params[k]):.6g}" for k in PARAMETERS if k in params})


def study_tables(data) -> dict:
    """Plain tables for the study page from a :class:`squidflow.figures.study.StudyData`."""
    ok = data.ok
    nominal = {k: float(v) for k, v in data.nominal_params.items()}
    out = {"n_ok": data.n_ok, "n_failed": data.n_failed, "preset": data.preset, "names": list(data.names),
           "bounds": data.bounds, "nominal_params": nominal,
           "nominal_metrics": {m: v for m, (v, _) in data.nominal.items()}, "pdfs": {}, "heatmaps": {},
           "sobol": {}, "sets": {}}
    # PDFs of the subsets (Fig 7 A-B)
    for metric, subsets in (data.subsets or {}).items():
        out["pdfs"][metric] = {name: {"x": np.asarray(e["kde_x"]), "y": np.asarray(e["kde_y"]),
                                      "count": int(e["count"]), "mean": float(e["mean"]), "std": float(e["std"])}
                               for name, e in subsets.items()}
    # heatmaps: every pair and metric, cells with their centre and live-view query
    t = ok
    for metric in ("tau_tot_s", "tau_max_s"):
        for x, y in parameter_pairs(data.names):
            ex, ey, mean = binned_mean(t[x].to_numpy(), t[y].to_numpy(), t[metric].to_numpy(), data.bounds[x],
                                       data.bounds[y], data.bins)
            counts, _, _ = np.histogram2d(t[x].to_numpy(), t[y].to_numpy(), bins=data.bins,
                                          range=[data.bounds[x], data.bounds[y]])
            cx, cy = 0.5 * (ex[1:] + ex[:-1]), 0.5 * (ey[1:] + ey[:-1])
            CX, CY = np.meshgrid(cx, cy, indexing="ij")
            filled = np.isfinite(mean)
            cells = {"x": CX[filled], "y": CY[filled], "width": np.full(filled.sum(), ex[1] - ex[0]),
                     "height": np.full(filled.sum(), ey[1] - ey[0]), "mean": mean[filled],
                     "count": counts[filled].astype(int)}
            fixed = "".join(f"&{k}={nominal[k]:.6g}" for k in PARAMETERS if k not in (x, y))
            cells["url"] = [f"/?{x}={vx:.6g}&{y}={vy:.6g}{fixed}" for vx, vy in zip(cells["x"], cells["y"])]
            out["heatmaps"][(metric, x, y)] = cells
    # Sobol' indices (Fig 7 C-D)
    for metric in ("tau_tot_s", "tau_max_s"):
        s = (data.sobol or {}).get(metric)
        if s:
            out["sobol"][metric] = {k: s[k] for k in ("names", "S1", "S1_conf", "ST", "ST_conf")}
    # notable sets: lowest and highest of each metric
    for metric in ("tau_tot_s", "tau_max_s"):
        srt = ok.sort_values(metric)
        rows = []
        for end, part in (("lowest", srt.head(N_NOTABLE)), ("highest", srt.tail(N_NOTABLE)[::-1])):
            for _, r in part.iterrows():
                p = {k: float(r[k]) for k in PARAMETERS if k in r}
                rows.append({"which": f"{end} {metric}", "sample_index": int(r["sample_index"]), **p,
                             "tau_tot_s": float(r["tau_tot_s"]), "tau_max_s": float(r["tau_max_s"]),
                             "url": live_query(p)})
        out["sets"][metric] = rows
    return out
