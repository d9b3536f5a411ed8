"""Fixtures shared by the study tests."""

from __future__ import annotations

import pytest

from squidflow.config import load_config


@pytest.fixture(scope="module")
def tiny_squid():
    """The paper preset made tiny: ρ = 5, 3 bacteria, one breath cycle."""
    return load_config("paper", overrides={"discretisation.rho": 5.0, "transport.n_bacteria": 3,
                                           "transport.horizon_cycles": 1.0})
