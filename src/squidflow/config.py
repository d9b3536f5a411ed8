"""Configuration: presets, validation, overrides and the resolved config.

Every default value of squidflow lives in the preset TOML files under
``squidflow/presets`` (``paper.toml`` holds all of them; ``published-code.toml``
lists only its differences).  This module holds the *schema* (which keys exist,
their types and allowed ranges) but no default values.

A config is loaded in layers::

    preset (with its ``inherits`` chain)  <-  --config FILE  <-  --set key=value ...

Unknown sections or keys, wrong types and out-of-range values raise
:class:`ConfigError` naming the key, the bad value and what is allowed.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import tomllib
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any, Iterable, Mapping

__all__ = [
    "Config",
    "ConfigError",
    "PRESETS",
    "load_config",
    "model_reference",
    "parse_override",
]

PRESETS = ("paper", "published-code", "motile")
"""The preset names: the TOML files of ``squidflow/presets`` (``paper.toml`` holds every default)."""


class ConfigError(ValueError):
    """A config key, value or file is not acceptable.

    The message names the key, the bad value and what is allowed, e.g.
    ``config key 'discretisation.rho': bad value 0; allowed: a number >= 1 and <= 200``.
    """


# --------------------------------------------------------------------------- schema
@dataclass(frozen=True)
class _Spec:
    """One key of the schema: its type, allowed values, unit and MODEL.md section.

    ``unit`` is the unit of the value ("" for plain numbers, counts, choices and
    switches); ``ref`` is the MODEL.md section the key implements, ``None`` for the
    one of its config section (:data:`SECTION_REFS`) and ``""`` for a setting of
    squidflow's own that MODEL.md leaves open.  docs/gen_config_reference.py prints
    both in the configuration reference.
    """

    kind: str  # "float", "int", "bool", "choice", "pair", "vector", "text", "tables"
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple[str, ...] = ()
    unit: str = ""
    ref: str | None = None
    inf_ok: bool = False  # a float that may also be +inf (e.g. flow.depth)

    def allowed(self) -> str:
        if self.kind == "choice":
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.kind == "bool":
            return "true or false"
        if self.kind == "tables":
            return ("a list of tables of strings, numbers, booleans or lists of numbers "
                    "(e.g. [{key = \"metrics.zone_margin\", dist = \"unif\", params = [40, 90]}])")
        if self.kind == "text":
            return "a non-empty string"
        what = {"float": "a number", "int": "an integer", "pair": "a pair [x, y] of numbers",
                "vector": "a list of numbers"}[self.kind]

        def fmt(b: float) -> str:
            return str(int(b)) if self.kind == "int" else f"{b:g}"

        bounds = []
        if self.lo is not None:
            bounds.append(("> " if self.lo_open else ">= ") + fmt(self.lo))
        if self.hi is not None:
            bounds.append(("< " if self.hi_open else "<= ") + fmt(self.hi))
        return what + (" " + " and ".join(bounds) if bounds else "") + (", or inf" if self.inf_ok else "")

    def _in_range(self, x: float) -> bool:
        if not math.isfinite(x):
            return self.inf_ok and x == math.inf
        if self.lo is not None and (x <= self.lo if self.lo_open else x < self.lo):
            return False
        if self.hi is not None and (x >= self.hi if self.hi_open else x > self.hi):
            return False
        return True

    def coerce(self, key: str, value: Any) -> Any:
        def bad() -> ConfigError:
            return ConfigError(f"config key {key!r}: bad value {value!r}; allowed: {self.allowed()}")

        if self.kind == "bool":
            if isinstance(value, bool):
                return value
            raise bad()
        if self.kind == "choice":
            if isinstance(value, str) and value in self.choices:
                return value
            raise bad()
        if self.kind == "int":
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise bad()
            if isinstance(value, float) and not value.is_integer():
                raise bad()
            if not self._in_range(float(value)):
                raise bad()
            return int(value)
        if self.kind == "float":
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise bad()
            if not self._in_range(float(value)):
                raise bad()
            return float(value)
        if self.kind == "text":
            if isinstance(value, str) and value:
                return value
            raise bad()
        if self.kind in ("pair", "vector"):
            if not isinstance(value, (list, tuple)) or (len(value) != 2 if self.kind == "pair" else not value):
                raise bad()
            out = []
            for v in value:
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                    raise bad()
                out.append(float(v))
            return out
        if self.kind == "tables":  # structure only; the study module checks the meaning
            if not isinstance(value, (list, tuple)):
                raise bad()
            out_t = []
            for entry in value:
                if not isinstance(entry, Mapping) or not all(isinstance(k, str) for k in entry):
                    raise bad()
                row = {}
                for k, v in entry.items():
                    if isinstance(v, (list, tuple)):
                        if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
                            raise bad()
                        row[k] = [float(x) for x in v]
                    elif isinstance(v, (str, bool, int, float)):
                        row[k] = v
                    else:
                        raise bad()
                out_t.append(row)
            return out_t
        raise AssertionError(self.kind)  # pragma: no cover - schema typo


def _f(lo=None, hi=None, lo_open=False, hi_open=False, unit="", ref=None) -> _Spec:
    return _Spec("float", lo, hi, lo_open, hi_open, unit=unit, ref=ref)


def _pos(unit="", ref=None) -> _Spec:
    return _Spec("float", 0.0, None, lo_open=True, unit=unit, ref=ref)


def _i(lo=None, hi=None, unit="", ref=None) -> _Spec:
    return _Spec("int", lo, hi, unit=unit, ref=ref)


def _choice(*c: str, ref=None) -> _Spec:
    return _Spec("choice", choices=c, ref=ref)


def _bool(ref=None) -> _Spec:
    return _Spec("bool", ref=ref)


def _pair(unit="", ref=None) -> _Spec:
    return _Spec("pair", unit=unit, ref=ref)


# Units of the schema below (MODEL.md §1).
_UM, _S, _UM_S, _PER_S, _RAD, _DEG = "µm", "s", "µm/s", "1/s", "rad", "°"
_OMEGA = "Hz or rad/s (breathing.convention)"

# The MODEL.md section each config section implements ("": squidflow's own settings,
# which MODEL.md leaves open); a key whose ``ref`` is set implements that section instead.
SECTION_REFS: dict[str, str] = {
    "geometry": "§2",
    "cilia": "§2 Cilia slip",
    "discretisation": "§2 Discretisation",
    "breathing": "§3 Inlet profile and breathing",
    "nominal": "§6",
    "flow": "",
    "discretisation3d": "§15",
    "transport": "§4",
    "transport3d": "§15",
    "metrics": "§5",
    "study": "§6",
    "motility": "§11",
    "figures": "§7",
}

SCHEMA: dict[str, dict[str, _Spec]] = {
    # The shape's own keys (e.g. geometry.pair_axis_angle, cilia.zero_angle_right_outer_deg,
    # transport.x_start_min) are declared, with their defaults, by the geometry file
    # (its [parameters.SECTION] tables; docs/geometry.md): see FILE_SECTIONS.
    "geometry": {
        "file": _Spec("text", ref="§2, §16"),  # a packaged geometry (presets/geometry/NAME.toml) or a path
    },
    "cilia": {
        "slip_offset": _i(0, 1000, unit="ring spacings", ref="§10"),
    },
    "discretisation": {
        "rho": _f(1.0, 200.0, unit="points per 45 µm"),
        "eps_over_h": _f(0.0, 10.0, lo_open=True),
        "blob": _choice("cortez2001", "cortez-common", ref="§3"),
        "free": _bool(ref="§3 Solve"),
    },
    "breathing": {
        "convention": _choice("hz", "rad_per_s", ref="§3 Inlet profile and breathing, §10"),
    },
    "nominal": {
        "U_B": _f(0.0, unit=_UM_S),
        "omega": _pos(_OMEGA),
        "U_C": _f(0.0, unit=_UM_S),
        "Y0": _f(unit=_UM),
    },
    "flow": {
        # the cavity's depth h between two no-slip plates: inf is the 2D Stokes model (§3), a finite
        # depth the depth-averaged Brinkman flow with α = √12/h (§14, docs/depth.md)
        "depth": _Spec("float", 0.0, None, lo_open=True, unit=_UM, ref="§14", inf_ok=True),
        # ℓ of the rule for the speed at a height (squidflow.flow.depth.height_factor, docs/depth.md)
        "height_scale": _f(0.0, 1e5, lo_open=True, unit=_UM, ref="§14"),
        "evaluator": _choice("grid", "direct", "local"),
        # the local evaluator (squidflow.fields.local): box side, near boxes on each side, series order,
        # levels of boxes (1: every box sums all its far sources), margin
        "local_box": _f(0.1, 1000.0, lo_open=True, unit=_UM),
        "local_near": _i(1, 8, unit="boxes"),
        "local_order": _i(2, 40, unit="terms"),
        "local_levels": _i(1, 12, unit="levels"),
        "local_margin": _f(0.0, 1e5, unit=_UM),
        "grid_spacing": _f(0.01, 100.0, unit=_UM),
        "grid_refine1": _f(0.0, unit=_UM),
        "grid_refine2": _f(0.0, unit=_UM),
        "grid_margin": _f(0.0, 1e5, unit=_UM),
        "grid_far_spacing": _f(0.1, 1000.0, unit=_UM),
        "grid_far_margin": _f(0.0, 1e6, unit=_UM),
    },
    "discretisation3d": {
        # the 3D cavity between two plates (squidflow.flow3d, docs/3d.md "The cavity between two plates")
        "spacing": _f(0.1, 1000.0, lo_open=True, unit=_UM),
        "quadrature_ratio": _i(1, 16, unit="quadrature cells per force cell edge"),
        "eps_over_quadrature": _f(0.0, 10.0, lo_open=True),
        "plate_grading": _f(0.0, 10.0),
        "plate_max_factor": _i(1, 64, unit="force spacings"),
        "slip_taper": _f(0.0, unit=_UM),
        "cylinder_height": _f(0.0, unit=_UM),
        "grid_spacing": _f(0.1, 1000.0, lo_open=True, unit=_UM, ref=""),
        "grid_nz": _i(3, 201, unit="levels", ref=""),
    },
    "transport3d": {
        # bacteria in the 3D cavity (squidflow.transport3d, docs/3d.md "Bacteria in 3D")
        "heights": _Spec("vector", unit="fractions of h"),
        "grid_spacing": _f(0.1, 1000.0, lo_open=True, unit=_UM, ref=""),
        "grid_nz": _i(4, 401, unit="levels", ref=""),
        "grid_margin": _f(0.0, 1e4, unit=_UM, ref=""),
        "grid_sum": _choice("cells", "direct", ref=""),
        "grid_near": _f(0.5, 1000.0, unit="force spacings", ref=""),
    },
    "transport": {
        "n_bacteria": _i(1, 100000),
        "particle_radius": _f(0.0, unit=_UM, ref="§4, §10"),
        "contact_k": _f(0.0, unit=_PER_S),
        "horizon": _choice("cycles", "fixed", ref="§4, §10"),
        "horizon_cycles": _pos("breath cycles"),
        "horizon_fixed_s": _pos(_S, ref="§10"),
        "figure_cycles": _pos("breath cycles", ref="§4, §7"),
        "integration": _choice("independent", "coupled", ref="§4, §10"),
        "rtol": _f(1e-14, 1.0, lo_open=False, hi_open=True),
        "atol": _f(0.0, None, lo_open=True, unit=_UM),
        "max_steps": _i(1, 10**9, unit="steps", ref=""),
        "output_interval": _pos(_S, ref="§5, §7"),
    },
    "metrics": {
        "zone_margin": _pos(_UM),
        "method": _choice("continuous", "sampled", ref="§5, §10"),
        "sample_interval": _pos(_S, ref="§10"),
        "streak_bug": _bool(ref="§10"),
    },
    "study": {
        "U_B_range": _pair(_UM_S),
        "omega_range": _pair(_OMEGA),
        "U_C_range": _pair(_UM_S, ref="§6, §10"),
        "Y0_range": _pair(_UM),
        "n_base": _i(1, 2**24, unit="samples"),
        "seed": _i(1, 2**63 - 1),
        "chunk_size": _i(1, 10**7, unit="parameter sets", ref=""),
        "bootstrap_resamples": _i(10, 100000),
        "confidence": _f(0.5, 1.0, hi_open=True),
        "analysis_seed": _i(1, 2**63 - 1),
        "significance": _f(0.0, 1.0),
        "subset_fraction": _f(0.0, 1.0, lo_open=True),
        "heatmap_bins": _i(2, 1000, unit="bins per axis", ref="§7"),
        "quick_n_base": _i(1, 2**24, unit="samples", ref=""),
        "parameters": _Spec("tables", ref="§12"),
        "method": _choice("sobol", "morris", "fast", "rbd-fast", "delta", "pawn", ref="§12"),
        "n_samples": _i(1, 2**24, unit="samples", ref="§12"),
        "morris_trajectories": _i(2, 10**6, unit="trajectories", ref="§12"),
        "morris_levels": _i(2, 1000, unit="levels", ref="§12"),
        "fast_m": _i(1, 100, ref="§12"),
        "dummy": _bool(ref="§12"),
        "max_cost_s": _pos("CPU s", ref="§12"),
        "flow_solver": _choice("gmres", "lu", ref="§12"),
        "oneoff_evaluator": _choice("local", "direct", ref="§12"),
    },
    "motility": {
        "enabled": _bool(),
        "strategy": _choice("abp", "run-tumble", "run-reverse", "run-reverse-flick"),
        "swim_speed": _f(0.0, unit=_UM_S),
        "rotational_diffusion": _f(0.0, unit="rad²/s"),
        "translational_diffusion": _f(0.0, unit="µm²/s"),
        "forward_rate": _f(0.0, unit=_PER_S),
        "backward_rate": _f(0.0, unit=_PER_S),
        "tumble_mean_cosine": _f(-1.0, 1.0),
        "flick_angle_deg": _f(0.0, 180.0, unit=_DEG),
        "aspect_ratio": _pos(),
        "absorbing": _bool(),
        "hard_contact": _bool(),
        "realisations": _i(1, 10**6),
        "seed": _i(0, 2**63 - 1),
        "time_step": _f(1e-7, 1.0, unit=_S),
    },
    "figures": {
        "grid_nx": _i(10, 4000, unit="points"),
        "grid_ny": _i(10, 4000, unit="points"),
        "animation_frames": _i(2, 1000, unit="frames per breath cycle"),
        "animation_format": _choice("gif", "mp4"),
        "dpi": _i(30, 1200, unit="dots per inch", ref=""),
    },
}


def model_reference(dotted: str) -> str:
    """The MODEL.md section a config key implements.

    Parameters
    ----------
    dotted : str
        A key ``"section.key"`` of the schema, e.g. ``"transport.rtol"``, or one a
        geometry file declares (it implements its config section's MODEL.md section).

    Returns
    -------
    str
        E.g. ``"§4"`` or ``"§5, §10"``; ``""`` for a setting of squidflow's own that
        MODEL.md leaves open (the grid evaluator, chunk sizes, ...).
    """
    section, key = _split_key(dotted)
    spec = SCHEMA[section].get(key)  # None: a key a geometry file declares
    return SECTION_REFS[section] if spec is None or spec.ref is None else spec.ref


# Sections whose values determine the two basis fields v_c, v_b (MODEL.md §3).
GEOMETRY_SECTIONS = ("geometry", "cilia", "discretisation")

# Keys outside GEOMETRY_SECTIONS that change the basis fields (each value is another flow).
FLOW_KEYS = ("flow.depth",)


def brinkman_alpha(depth: float) -> float:
    """α = √12 / h (1/µm) of the depth-averaged flow in a slab of depth h µm (MODEL.md §14); 0 for h = inf."""
    return 0.0 if depth == math.inf else math.sqrt(12.0) / depth

# Sections a geometry file may add keys to (its [parameters.SECTION] tables).
FILE_SECTIONS = ("geometry", "cilia", "transport")


# --------------------------------------------------------------------------- geometry files
@lru_cache(maxsize=1)
def packaged_geometries() -> tuple[str, ...]:
    """Names of the geometry files shipped with squidflow (``presets/geometry/NAME.toml``; listed once)."""
    root = resources.files("squidflow.presets").joinpath("geometry")
    return tuple(sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml")))


@lru_cache(maxsize=None)
def _packaged_path(name: str) -> Path:
    return Path(str(resources.files("squidflow.presets").joinpath("geometry").joinpath(f"{name}.toml")))


def geometry_path(name: str) -> Path:
    """The file a ``geometry.file`` value names: a packaged geometry or a path to a TOML file."""
    if name in packaged_geometries():
        return _packaged_path(name)
    path = Path(name)
    if not path.is_file():
        raise ConfigError(f"config key 'geometry.file': bad value {name!r}; allowed: a packaged geometry "
                          f"({', '.join(packaged_geometries())}) or the path of a geometry TOML file")
    return path


def _resolve_geometry_file(name: Any, base: Path | None = None) -> Any:
    """A ``geometry.file`` value as stored: packaged names as they are, paths made absolute
    (relative to ``base``, the folder of the config file that set it, else the working folder)."""
    if not isinstance(name, str) or not name or name in packaged_geometries():
        return name
    path = Path(name).expanduser()
    if not path.is_absolute():
        path = (base if base is not None else Path.cwd()) / path
    return str(path.resolve())


_FILE_PARAMS: dict[tuple[str, float, int], dict[str, dict[str, Any]]] = {}


def geometry_parameters(name: str) -> dict[str, dict[str, Any]]:
    """The config keys a geometry file declares, by section, with their default values.

    Parameters
    ----------
    name : str
        A ``geometry.file`` value (packaged name or path).

    Returns
    -------
    dict
        ``{section: {key: default}}`` for the sections of :data:`FILE_SECTIONS`.
    """
    return copy.deepcopy(_declared(name))


def _declared(name: str) -> dict[str, dict[str, Any]]:
    """:func:`geometry_parameters`, read once per file version; shared, so never modified."""
    path = geometry_path(name)
    st = path.stat()
    memo = (str(path), st.st_mtime, st.st_size)
    if memo not in _FILE_PARAMS:
        tree = _read_toml(path.read_text(), f"geometry file {str(path)!r}")
        params = tree.get("parameters", {})
        if not isinstance(params, Mapping):
            raise ConfigError(f"geometry file {str(path)!r}: [parameters] must be a table of sections")
        out: dict[str, dict[str, Any]] = {}
        for section, keys in params.items():
            if section not in FILE_SECTIONS or not isinstance(keys, Mapping):
                raise ConfigError(f"geometry file {str(path)!r}: bad [parameters.{section}]; allowed sections: "
                                  f"{', '.join(FILE_SECTIONS)}, each a table of numbers or lists of numbers")
            for key, value in keys.items():
                if key in SCHEMA[section]:
                    raise ConfigError(f"geometry file {str(path)!r}: parameters.{section}.{key} is a squidflow "
                                      f"config key already; choose another name")
                _file_spec(f"{section}.{key}", value, path)
            out[section] = dict(keys)
        _FILE_PARAMS[memo] = out
    return _FILE_PARAMS[memo]


def _file_spec(dotted: str, value: Any, path: Path | None = None) -> _Spec:
    """The spec of a file-declared key, from the type of its default."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return _f()
    if isinstance(value, list) and value and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                  for v in value):
        return _pair() if len(value) == 2 else _Spec("vector")
    where = f"geometry file {str(path)!r}: " if path is not None else ""
    raise ConfigError(f"{where}parameter {dotted!r} has default {value!r}; allowed: a number or a list of numbers")


def section_schema(section: str, geometry_file: str | None) -> dict[str, _Spec]:
    """The keys of one config section: squidflow's own, then those the geometry file declares."""
    specs = dict(SCHEMA[section])
    if geometry_file is not None and section in FILE_SECTIONS:
        for key, value in _declared(geometry_file).get(section, {}).items():
            specs[key] = _file_spec(f"{section}.{key}", value)
    return specs


# --------------------------------------------------------------------------- Config
class Config(Mapping[str, Any]):
    """A validated, resolved configuration: a read-only mapping of dotted keys to values.

    Access values as ``cfg["discretisation.rho"]`` or ``cfg.section("discretisation")["rho"]``;
    iterating gives every dotted key in schema order.  A Config is immutable:
    :meth:`with_overrides` returns a new one.  Build it with :func:`load_config`
    (every key, with its unit and range, is in the configuration reference).

    Parameters
    ----------
    data : mapping of str to mapping
        ``{section: {key: value}}`` with every key of the schema and ``geometry.file``;
        keys the geometry file declares that are missing take its defaults.  Each value
        is checked and coerced (raises :class:`ConfigError` naming the key, the value
        and what is allowed).
    preset : str
        Name of the preset the values came from, recorded with the config (one of
        :data:`PRESETS`).
    """

    def __init__(self, data: Mapping[str, Mapping[str, Any]], preset: str):
        self._data = _validate_tree(data)
        self.preset = preset

    # Mapping protocol over dotted keys
    def __getitem__(self, dotted: str) -> Any:
        section, _, key = dotted.partition(".")
        if section not in self._data or key not in self._data[section]:
            raise KeyError(dotted)
        return copy.deepcopy(self._data[section][key])

    def __iter__(self):
        for s, keys in self._data.items():
            for k in keys:
                yield f"{s}.{k}"

    def __len__(self) -> int:
        return sum(len(v) for v in self._data.values())

    def section(self, name: str) -> dict[str, Any]:
        """A copy of one section as a plain dict.

        Parameters
        ----------
        name : str
            A section of the schema, e.g. ``"transport"``.

        Returns
        -------
        dict
            ``{key: value}`` of that section (a copy: changing it changes nothing).
        """
        if name not in self._data:
            raise ConfigError(f"unknown config section {name!r}; allowed: {', '.join(SCHEMA)}")
        # values are scalars, strings or flat lists of numbers: copying the lists suffices
        return {k: list(v) if isinstance(v, list) else v for k, v in self._data[name].items()}

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Every value as nested plain dicts.

        Returns
        -------
        dict
            ``{section: {key: value}}``, a deep copy, loadable back with ``Config(data, preset)``.
        """
        return copy.deepcopy(self._data)

    def with_overrides(self, overrides: Mapping[str, Any]) -> "Config":
        """A new Config with dotted ``key: value`` overrides applied and validated.

        Parameters
        ----------
        overrides : mapping of str to value
            Dotted keys to their new values, e.g. ``{"nominal.U_B": 150.0}`` (µm/s).

        Returns
        -------
        Config
            The new config, with the same preset name.
        """
        data = self.to_dict()
        _merge(data, _nest(overrides.items()), origin="overrides")
        return Config(data, self.preset)

    def hash(self, sections: Iterable[str] | None = None, *, omit: Iterable[str] = ()) -> str:
        """SHA-256 of the canonical JSON of the given sections; it keys caches and results.

        Parameters
        ----------
        sections : iterable of str, optional
            Section names; all sections by default.
        omit : iterable of str
            Dotted keys left out (e.g. a key added later, at the value that keeps the older key).

        Returns
        -------
        str
            64 hexadecimal digits.
        """
        names = list(sections) if sections is not None else list(self._data)
        left_out = {tuple(k.split(".", 1)) for k in omit}
        sub = {s: {k: v for k, v in self._data[s].items() if (s, k) not in left_out} for s in names}
        blob = json.dumps(sub, sort_keys=True, separators=(",", ":")).encode()
        return hashlib.sha256(blob).hexdigest()

    def hash_as_of(self, old: Mapping[str, Mapping[str, Any]] | None) -> str:
        """The hash an older squidflow recorded for this config, given the config it recorded.

        Keys this config has and ``old`` lacks were added to squidflow after ``old``
        was written.  Every new key's preset default keeps the older behaviour (the
        rule for adding keys, docs/model.md), so when each such key is at its preset
        default the hash covers only the keys ``old`` has; otherwise, or without
        ``old``, it is :meth:`hash`.

        Parameters
        ----------
        old : mapping or None
            The ``{section: {key: value}}`` config recorded beside an older result
            (e.g. a sweep manifest's ``"config"``), or None.

        Returns
        -------
        str
            64 hexadecimal digits, comparable with the hash recorded with ``old``.
        """
        if not isinstance(old, Mapping):
            return self.hash()
        defaults = load_config(self.preset)._data
        sub: dict[str, dict[str, Any]] = {}
        for s, keys in self._data.items():
            for k, v in keys.items():
                if s in old and k in old[s]:
                    sub.setdefault(s, {})[k] = v
                elif defaults.get(s, {}).get(k, object()) != v:
                    return self.hash()
        blob = json.dumps(sub, sort_keys=True, separators=(",", ":")).encode()
        return hashlib.sha256(blob).hexdigest()

    def geometry_hash(self) -> str:
        """Hash of everything that determines the basis fields v_c, v_b (MODEL.md §3).

        Returns
        -------
        str
            SHA-256 of the ``geometry``, ``cilia`` and ``discretisation`` keys, the text
            of the geometry file and a finite ``flow.depth``: the key of the cached flow solves.
        """
        text = geometry_path(self._data["geometry"]["file"]).read_bytes()
        blob = self.hash(GEOMETRY_SECTIONS) + hashlib.sha256(text).hexdigest()
        depth = self._data["flow"]["depth"]
        if depth != math.inf:  # a finite depth is another flow; inf keeps the 2D model's keys
            blob += f"|flow.depth={depth!r}"
        return hashlib.sha256(blob.encode()).hexdigest()

    def to_toml(self) -> str:
        """The resolved config as TOML text.

        Returns
        -------
        str
            Every section and key, loadable with ``--config FILE`` or :func:`load_config`.
        """
        lines = [f"# resolved squidflow config (preset {self.preset!r})"]
        for s, keys in self._data.items():
            lines.append(f"\n[{s}]")
            for k, v in keys.items():
                lines.append(f"{k} = {_toml_value(v)}")
        return "\n".join(lines) + "\n"

    def write(self, directory: str | Path, name: str = "config.toml") -> Path:
        """Write the resolved config beside an output (MODEL.md §9).

        Parameters
        ----------
        directory : str or Path
            Folder to write into (created if missing).
        name : str
            File name, ``config.toml`` by default.

        Returns
        -------
        Path
            The file written (:meth:`to_toml`).
        """
        path = Path(directory) / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(self.to_toml())
        return path

    def __repr__(self) -> str:
        return f"Config(preset={self.preset!r}, hash={self.hash()[:12]})"


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, Mapping):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return str(v)


def _split_key(dotted: str) -> tuple[str, str]:
    """``section.key`` split and checked against squidflow's schema; keys of :data:`FILE_SECTIONS`
    that squidflow does not define may be declared by the geometry file, and are checked against
    it when the whole config is validated (:func:`_validate_tree`)."""
    section, sep, key = dotted.partition(".")
    if not sep or not key:
        raise ConfigError(f"config key {dotted!r}: expected 'section.key', e.g. 'discretisation.rho'")
    if section not in SCHEMA:
        raise ConfigError(f"unknown config section {section!r} in {dotted!r}; allowed: {', '.join(SCHEMA)}")
    if key not in SCHEMA[section] and section not in FILE_SECTIONS:
        raise ConfigError(
            f"unknown config key {dotted!r}; allowed in [{section}]: {', '.join(SCHEMA[section])}"
        )
    return section, key


def _validate_tree(data: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    for section, keys in data.items():
        if section not in SCHEMA:
            raise ConfigError(f"unknown config section {section!r}; allowed: {', '.join(SCHEMA)}")
        if not isinstance(keys, Mapping):
            raise ConfigError(f"config section {section!r} must be a table, got {keys!r}")
    raw_file = data.get("geometry", {}).get("file")
    if raw_file is None:
        raise ConfigError("config is missing keys: geometry.file")
    geo_file = _resolve_geometry_file(SCHEMA["geometry"]["file"].coerce("geometry.file", raw_file))
    declared = _declared(geo_file)
    schema = {s: section_schema(s, geo_file) for s in SCHEMA}
    out: dict[str, dict[str, Any]] = {}
    for section, keys in data.items():
        for key, value in keys.items():
            if key not in schema[section]:
                who = (f" (squidflow's keys and those geometry file {geo_file!r} declares)"
                       if section in FILE_SECTIONS else "")
                raise ConfigError(f"unknown config key '{section}.{key}'; allowed in [{section}]{who}: "
                                  f"{', '.join(schema[section])}")
            out.setdefault(section, {})[key] = schema[section][key].coerce(f"{section}.{key}", value)
    out["geometry"]["file"] = geo_file
    for section, keys in declared.items():
        for key, value in keys.items():
            out.setdefault(section, {}).setdefault(key, schema[section][key].coerce(f"{section}.{key}", value))
    missing = [f"{s}.{k}" for s, keys in schema.items() for k in keys if k not in out.get(s, {})]
    if missing:
        raise ConfigError(f"config is missing keys: {', '.join(missing)}")
    # keep schema order for stable output
    return {s: {k: out[s][k] for k in schema[s]} for s in schema}


# --------------------------------------------------------------------------- loading
def _read_toml(text: str, origin: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"cannot parse {origin}: {exc}") from None


def _preset_tree(name: str, _seen: tuple[str, ...] = ()) -> dict[str, Any]:
    if name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r}; allowed: {', '.join(PRESETS)}")
    if name in _seen:
        raise ConfigError(f"preset inheritance loop: {' -> '.join(_seen + (name,))}")
    text = resources.files("squidflow.presets").joinpath(f"{name}.toml").read_text()
    tree = _read_toml(text, f"preset {name!r}")
    parent = tree.pop("inherits", None)
    if parent is None:
        return tree
    base = _preset_tree(parent, _seen + (name,))
    _merge(base, tree, origin=f"preset {name!r}")
    return base


def _merge(base: dict[str, Any], layer: Mapping[str, Any], origin: str, folder: Path | None = None) -> None:
    """Layer ``layer`` onto ``base``; a relative ``geometry.file`` path is taken relative to ``folder``."""
    for section, keys in layer.items():
        if not isinstance(keys, Mapping):
            raise ConfigError(f"{origin}: top-level key {section!r} must be a [section] table")
        if section == "geometry" and "file" in keys:  # the file first: it decides which keys exist
            keys = {"file": keys["file"], **{k: v for k, v in keys.items() if k != "file"}}
        for key, value in keys.items():
            _split_key(f"{section}.{key}")
            if (section, key) == ("geometry", "file"):
                value = _resolve_geometry_file(value, folder)
                _drop_file_keys(base, value)
            base.setdefault(section, {})[key] = value


def _drop_file_keys(tree: dict[str, Any], new_file: Any) -> None:
    """Before ``geometry.file`` changes in a layer: forget the keys the previous file declared
    that the new one does not (a file's keys belong to it)."""
    old = tree.get("geometry", {}).get("file")
    if old is None or old == new_file or not isinstance(new_file, str):
        return
    try:
        before, after = _declared(old), _declared(new_file)
    except ConfigError:
        return
    for section, keys in before.items():
        for key in keys:
            if key not in after.get(section, {}):
                tree.get(section, {}).pop(key, None)


def parse_override(text: str) -> tuple[str, Any]:
    """Parse one ``--set section.key=value`` override; the value is read as TOML.

    Bare words that are not TOML (``blob=cortez-common``) are taken as strings.

    Parameters
    ----------
    text : str
        ``"section.key=value"``, e.g. ``"nominal.U_B=150"``.

    Returns
    -------
    tuple of (str, value)
        The dotted key (checked against the schema) and the value (not yet validated:
        :func:`load_config` and :meth:`Config.with_overrides` validate it).
    """
    dotted, sep, raw = text.partition("=")
    dotted = dotted.strip()
    if not sep:
        raise ConfigError(f"override {text!r}: expected section.key=value")
    _split_key(dotted)
    raw = raw.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return dotted, value


def load_config(
    preset: str = "paper",
    config_file: str | Path | None = None,
    overrides: Iterable[str] | Mapping[str, Any] | None = None,
) -> Config:
    """Load a preset, optionally layer a TOML file and ``key=value`` overrides.

    Parameters
    ----------
    preset : str
        ``"paper"`` (default), ``"published-code"`` or ``"motile"`` (:data:`PRESETS`).
    config_file : str or Path, optional
        A TOML file whose sections and keys override the preset (it may set
        ``inherits = "<preset>"`` to choose the base preset itself).
    overrides : iterable of str or mapping, optional
        Strings ``"section.key=value"`` (as from ``--set``) or a mapping of
        dotted keys to values, applied last.

    Returns
    -------
    Config
        The validated config.

    Raises
    ------
    ConfigError
        For an unknown preset, section or key, a value of the wrong type or out of
        range, or an unreadable file; the message names the key, the value and what
        is allowed.
    """
    if config_file is not None:
        path = Path(config_file)
        if not path.is_file():
            raise ConfigError(f"--config {str(path)!r}: no such file")
        layer = _read_toml(path.read_text(), f"config file {str(path)!r}")
        preset = layer.pop("inherits", preset)
        tree = _preset_tree(preset)
        _merge(tree, layer, origin=f"config file {str(path)!r}", folder=path.resolve().parent)
    else:
        tree = _preset_tree(preset)
    if overrides:
        items = overrides.items() if isinstance(overrides, Mapping) else map(parse_override, overrides)
        _merge(tree, _nest(items), origin="overrides")
    return Config(tree, preset)


def _nest(items: Iterable[tuple[str, Any]]) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for dotted, value in items:
        section, key = _split_key(dotted)
        out.setdefault(section, {})[key] = value
    return out

