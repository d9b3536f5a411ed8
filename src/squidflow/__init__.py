"""squidflow: regularised-Stokeslet flow and bacterial transport in the bobtail-squid cavity.

The pipeline, one subpackage per stage (see docs/model.md):

    config -> cavity (geometry, boundary, breathing, flow) -> transport -> metrics
           -> study -> figures

Curated public API:

- :func:`load_config` - presets ``paper`` and ``published-code`` with overrides
- :mod:`squidflow.mrs` - a general Method of Regularised Stokeslets
- :func:`build_geometry`, :func:`build_flow` - the cavity and its breathing flow
"""

from .cavity import CavityFlow, Geometry, build_flow, build_geometry
from .config import Config, ConfigError, load_config

__version__ = "0.1.0"

__all__ = ["CavityFlow", "Config", "ConfigError", "Geometry", "build_flow", "build_geometry",
           "load_config", "__version__"]
