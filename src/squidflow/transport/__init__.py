"""Bacterial transport: compiled Dormand–Prince integration with contact repulsion (MODEL.md §4)."""

from .run import PARAMETERS, TransportError, TransportResult, horizon, simulate, start_positions

__all__ = ["PARAMETERS", "TransportError", "TransportResult", "horizon", "simulate", "start_positions"]
from .batch import BatchResult, simulate_batch  # noqa: E402

__all__ += ["BatchResult", "simulate_batch"]
from .ensemble import MotileBatchResult, MotileResult, simulate_motile_sets  # noqa: E402  (MODEL.md §11)

__all__ += ["MotileBatchResult", "MotileResult", "simulate_motile_sets"]
