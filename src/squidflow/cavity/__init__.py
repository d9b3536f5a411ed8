"""The squid mantle cavity: geometry, boundary velocities, breathing and the solved flow."""

from .breathing import amplitude, period
from .flow import CavityFlow, build_flow
from .geometry import APPENDAGES, Geometry, GeometryError, build_geometry

__all__ = ["APPENDAGES", "CavityFlow", "Geometry", "GeometryError", "amplitude", "build_flow",
           "build_geometry", "period"]
