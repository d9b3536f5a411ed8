"""The compiling child of a cold ``squidflow run`` (squidflow.transport.warm): it must compile
exactly the kernel specialisation the parent then uses, and never change a result."""

from __future__ import annotations

import pytest

from squidflow.cavity import build_flow
from squidflow.config import load_config
from squidflow.jobs.run import build_evaluator
from squidflow.transport import integrator as I
from squidflow.transport import simulate, warm


@pytest.mark.parametrize("preset,kernel", [("paper", "integrate_tasks"), ("published-code", "integrate_coupled")])
def test_tiny_problem_compiles_the_parents_specialisation(preset, kernel, tmp_path, monkeypatch):
    """The argument types of the kernel call (what numba specialises on) are the same for the
    child's tiny problem (rho 2, direct evaluator) and the real runs (lazy and full grid, steady)."""
    import numba

    real = getattr(I, kernel)
    seen = []

    def recording(*args):
        seen.append(tuple(numba.typeof(x) for x in args))
        return real(*args)

    monkeypatch.setattr(I, kernel, recording)
    cfg = load_config(preset, overrides={"discretisation.rho": 10.0, "transport.n_bacteria": 4})
    assert warm.main([str(cfg.write(tmp_path))]) == 0  # the child's job, here in-process
    n_tiny = len(seen)
    flow = build_flow(cfg)
    lazy = build_evaluator(cfg, flow, verbose=False, lazy=True)
    simulate(cfg, flow=flow, evaluator=lazy, cycles=0.2)
    simulate(cfg, flow=flow, cycles=0.2, steady=True)
    assert n_tiny >= 1 and len(seen) > n_tiny
    assert len(set(seen)) == 1, set(seen)


def test_needed_and_the_child_process(tmp_path, monkeypatch):
    cfg = load_config("paper", overrides={"discretisation.rho": 10.0})
    simulate(cfg, cycles=0.05)  # compiled here: nothing to warm
    assert not warm.needed(cfg)
    assert warm.start(cfg) is None and warm.wait(None) is False
    monkeypatch.setattr(warm, "needed", lambda cfg: True)
    handle = warm.start(cfg)
    folder = handle[1]
    assert warm.wait(handle) is True  # the child ran the tiny problem and exited 0
    assert not folder.exists()


def test_not_needed_when_switched_off_or_motile(monkeypatch):
    cfg = load_config("paper")
    monkeypatch.setenv("SQUIDFLOW_NO_WARM", "1")
    assert not warm.needed(cfg)
    monkeypatch.delenv("SQUIDFLOW_NO_WARM")
    assert not warm.needed(cfg.with_overrides({"motility.enabled": True}))


def test_cancel_stops_the_child(tmp_path, monkeypatch):
    monkeypatch.setattr(warm, "needed", lambda cfg: True)
    handle = warm.start(load_config("paper"))
    warm.cancel(handle)
    assert handle[0].returncode is not None and not handle[1].exists()
