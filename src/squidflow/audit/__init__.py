"""Reproduction audit (MODEL.md §13): the paper's claims as data, trajectory proxies, the time
factor, the numerical error budget and the scorecard. ``squidflow audit`` is :mod:`squidflow.jobs.audit`."""

from .claims import CLAIMS, Claim, Outcome, evaluate
from .evidence import Evidence
from .timescale import HYPOTHESIS, fit_time_factor

__all__ = ["CLAIMS", "Claim", "Evidence", "HYPOTHESIS", "Outcome", "evaluate", "fit_time_factor"]
