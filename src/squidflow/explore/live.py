"""The data of the live view: checked parameters, one run, and the frames of its animation.

Nothing here draws or serves: :class:`Explorer` holds the solved flow, the
velocity evaluator and the two basis fields sampled once on the figure grid
(``figures.grid_nx`` × ``figures.grid_ny``), and answers

* :meth:`Explorer.check` – parameter values from any source (a widget, a URL
  query, a crafted websocket message) checked against the preset's study ranges;
* :meth:`Explorer.run` – :func:`squidflow.simulate` for one parameter set;
* :meth:`Explorer.frame` – what the page shows at output time index ``k``:
  the speed |U_C v_c + U_B a(t) v_b| on the grid (a linear combination of the
  two sampled basis fields, MODEL.md §3 "Linearity"), direction arrows, the
  bacteria and their trails.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from ..cavity import breathing
from ..cavity.flow import CavityFlow, build_flow
from ..cavity.sampling import FieldGrid, grid_axes, inside_cavity
from ..config import Config
from ..transport import PARAMETERS, TransportResult, simulate

__all__ = ["Explorer", "InputError", "LABELS", "UNITS", "check_value"]

#: Display names and units of the four parameters (ω's unit follows breathing.convention).
LABELS = {"U_B": "U_B", "omega": "ω", "U_C": "U_C", "Y0": "Y0"}
UNITS = {"U_B": "µm/s", "U_C": "µm/s", "Y0": "µm"}

ARROW_STRIDE = 12  # one direction arrow every this many grid points per axis
TRAIL_POINTS = 160  # at most this many points per trail (older history is thinned)
SPEED_FLOOR = 1.0  # µm/s, lowest speed of the logarithmic colour scale


class InputError(ValueError):
    """A parameter value from the page or a request is not acceptable."""


def unit(name: str, convention: str) -> str:
    if name == "omega":
        return "1/s (Hz)" if convention == "hz" else "rad/s"
    return UNITS[name]


def check_value(name: str, raw, lo: float, hi: float, unit_text: str = "") -> float:
    """``raw`` (str, bytes or number) as a float in [lo, hi], else :class:`InputError` naming it."""
    allowed = f"a number in [{lo:g}, {hi:g}]" + (f" {unit_text}" if unit_text else "")
    shown = raw
    if isinstance(raw, (bytes, bytearray)):
        try:
            shown = raw = bytes(raw).decode("utf-8")
        except UnicodeDecodeError:
            raise InputError(f"{name}: got undecodable bytes {bytes(raw)[:40]!r}; allowed: {allowed}") from None
    if isinstance(raw, str) and len(raw) > 40:
        shown = raw[:40] + "…"
    if isinstance(raw, bool):
        raise InputError(f"{name}: got {shown!r}; allowed: {allowed}")
    try:
        v = float(raw)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{name}: got {shown!r}, not a number; allowed: {allowed}") from None
    if not math.isfinite(v):
        raise InputError(f"{name}: got {shown!r}, not a finite number; allowed: {allowed}")
    if not (lo <= v <= hi):
        raise InputError(f"{name}: got {v:g}, outside the study range; allowed: {allowed}")
    return v


@dataclass
class Frame:
    """What the live view shows at one output time (plain arrays, ready to send)."""

    t: float
    phase: float  # fraction of the breath cycle, 0 = peak exhalation
    a: float  # breathing amplitude a(t)
    speed: np.ndarray  # (ny, nx) float32 |u|, NaN outside the fluid
    arrows: dict  # x0, y0, x1, y1, angle (shafts and heads of unit-length direction arrows)
    bacteria: dict  # x, y, in_zone, index of the simulated bacteria at t
    trails: dict  # xs, ys: one thinned polyline per bacterium up to t


class Explorer:
    """One solved cavity flow and its evaluator, shared by every session of the server.

    Parameters
    ----------
    cfg : validated Config; the slider ranges are its ``study.*_range`` values
    flow, evaluator : reuse these (built from ``cfg`` if omitted)
    verbose : progress messages while building
    """

    def __init__(self, cfg: Config, *, flow: CavityFlow | None = None, evaluator=None, verbose: bool = False):
        from ..jobs.run import build_evaluator

        self.cfg = cfg
        self.flow = flow if flow is not None else build_flow(cfg)
        self.evaluator = evaluator if evaluator is not None else build_evaluator(cfg, self.flow, verbose)
        self.convention = cfg["breathing.convention"]
        self.nominal = {k: float(v) for k, v in cfg.section("nominal").items()}
        self.ranges = {p: tuple(float(v) for v in cfg[f"study.{p}_range"]) for p in PARAMETERS}
        for p, (lo, hi) in self.ranges.items():
            if not lo <= self.nominal[p] <= hi:  # the sliders start at the nominal values
                self.ranges[p] = (min(lo, self.nominal[p]), max(hi, self.nominal[p]))
        geom = self.flow.geometry
        self.centres = np.asarray(geom.centres, dtype=float)
        self.radius = float(geom.radius)
        self.zone_radius = self.radius + float(cfg["metrics.zone_margin"])
        self.walls = [np.asarray(w, dtype=float) for w in geom.wall_polylines()]
        self.inlet_width = float(geom.inlet_width)
        t0 = time.perf_counter()
        self.field = self._sample_field(cfg["figures.grid_nx"], cfg["figures.grid_ny"])
        self.field_s = time.perf_counter() - t0
        ny, nx = self.field.shape
        jy = np.arange(ARROW_STRIDE // 2, ny, ARROW_STRIDE)
        jx = np.arange(ARROW_STRIDE // 2, nx, ARROW_STRIDE)
        JY, JX = np.meshgrid(jy, jx, indexing="ij")
        keep = self.field.inside[JY, JX]
        self._arrow_idx = (JY[keep], JX[keep])
        # the basis fields at the fluid points only: each frame is a combination of these
        self._inside = np.flatnonzero(self.field.inside.ravel())
        self._vc = self.field.v_c.reshape(-1, 2)[self._inside]
        self._vb = self.field.v_b.reshape(-1, 2)[self._inside]
        self._arrow_len = 0.8 * ARROW_STRIDE * float(self.field.x[1] - self.field.x[0])

    # ------------------------------------------------------------------ setup
    def _sample_field(self, nx: int, ny: int) -> FieldGrid:
        """v_c and v_b once on the figure grid, through the same evaluator as the bacteria."""
        x, y = grid_axes(self.flow.geometry, nx, ny)
        X, Y = np.meshgrid(x, y)
        pts = np.c_[X.ravel(), Y.ravel()]
        v_c, v_b = self.evaluator.basis(pts)
        inside = inside_cavity(self.flow.geometry, pts)
        return FieldGrid(x, y, v_c.reshape(ny, nx, 2), v_b.reshape(ny, nx, 2), inside.reshape(ny, nx))

    # ------------------------------------------------------------------ inputs
    def unit(self, name: str) -> str:
        return unit(name, self.convention)

    def check(self, values: Mapping[str, object], base: Mapping[str, float] | None = None
              ) -> tuple[dict, list[str]]:
        """Checked parameters and one message per rejected value.

        Unknown names and bad values are reported and replaced by ``base`` (default:
        the nominal values); never raises for bad input.
        """
        out = dict(base if base is not None else self.nominal)
        errors = []
        for name, raw in values.items():
            if name not in PARAMETERS:
                errors.append(f"unknown parameter {str(name)[:40]!r}; allowed: {', '.join(PARAMETERS)}")
                continue
            lo, hi = self.ranges[name]
            try:
                out[name] = check_value(name, raw, lo, hi, self.unit(name))
            except InputError as exc:
                errors.append(str(exc))
        return out, errors

    # ------------------------------------------------------------------ runs
    def horizon(self, omega: float) -> float:
        from ..transport import horizon

        return horizon(self.cfg, omega)

    def run(self, params: Mapping[str, float]) -> TransportResult:
        """:func:`squidflow.simulate` for ``params`` (check them first with :meth:`check`)."""
        return simulate(self.cfg, flow=self.flow, params=dict(params), evaluator=self.evaluator)

    def speed_scale(self, params: Mapping[str, float]) -> float:
        """Top of the colour scale: the largest fluid speed over a breath cycle (a = 0 or 1)."""
        s = [np.max(self._fluid_speed(a, params["U_B"], params["U_C"]), initial=0.0) for a in (0.0, 1.0)]
        return float(max(max(s), 2 * SPEED_FLOOR))

    def _fluid_speed(self, a: float, U_B: float, U_C: float) -> np.ndarray:
        u = U_C * self._vc + (U_B * a) * self._vb
        return np.hypot(u[:, 0], u[:, 1])

    def frame(self, res: TransportResult, k: int) -> Frame:
        """The view at output time ``res.times[k]`` (``k`` is clipped to the run)."""
        k = int(np.clip(k, 0, len(res.times) - 1))
        p = res.params
        t = float(res.times[k])
        a = 1.0 if res.steady else float(breathing.amplitude(t, p["omega"], self.convention))
        phase = (t / breathing.period(p["omega"], self.convention)) % 1.0
        speed = np.full(self.field.shape, np.nan, dtype=np.float32)
        speed.ravel()[self._inside] = self._fluid_speed(a, p["U_B"], p["U_C"])
        jy, jx = self._arrow_idx
        ua = p["U_C"] * self.field.v_c[jy, jx] + (p["U_B"] * a) * self.field.v_b[jy, jx]
        norm = np.hypot(ua[:, 0], ua[:, 1])
        ok = norm > 0
        d = np.zeros_like(ua)
        d[ok] = ua[ok] / norm[ok, None]
        x0, y0 = self.field.x[jx], self.field.y[jy]
        x1, y1 = x0 + self._arrow_len * d[:, 0], y0 + self._arrow_len * d[:, 1]
        arrows = {"x0": x0, "y0": y0, "x1": x1, "y1": y1,
                  "angle": np.arctan2(d[:, 1], d[:, 0]) - np.pi / 2}
        pos = res.positions[:, k]
        inz = res.raster[:, k]
        bacteria = {"x": pos[:, 0], "y": pos[:, 1], "in_zone": np.where(inz, "in zone", "outside"),
                    "index": np.arange(len(pos))}
        stride = max(1, int(math.ceil((k + 1) / TRAIL_POINTS)))
        idx = np.unique(np.r_[np.arange(0, k + 1, stride), k])
        trails = {"xs": [res.positions[b, idx, 0] for b in range(len(pos))],
                  "ys": [res.positions[b, idx, 1] for b in range(len(pos))]}
        return Frame(t=t, phase=phase, a=a, speed=speed, arrows=arrows, bacteria=bacteria, trails=trails)
