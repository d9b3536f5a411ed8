"""Fixtures of the evaluator tests: the paper preset at ρ = 10 with 10 bacteria, and its flow."""

from __future__ import annotations

import pytest

from squidflow.config import load_config
from squidflow.flow import build_flow


@pytest.fixture(scope="module")
def cfg10():
    return load_config("paper", overrides={"discretisation.rho": 10.0, "transport.n_bacteria": 10})


@pytest.fixture(scope="module")
def flow10(cfg10):
    return build_flow(cfg10)
