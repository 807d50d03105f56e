"""Ctrl-C during a serial Exudyn run (found by the issue-21 new-user trial): Exudyn calls this
project's pre-step hook from C++, and a KeyboardInterrupt raised there came back as a failed
step, which the sweep recorded and cached as the speed's "solver failure: Newton did not
converge". It must reach the caller as KeyboardInterrupt."""

import os
import signal

import pytest

import exudyn_models.builder as builder
from exudyn_models.growth import run_growth
from exudyn_models.settings import RunSettings
from exudyn_models.solver import SolverFailure
from fem_core.mechanism import load_mechanism


def test_ctrl_c_inside_an_exudyn_hook_is_an_interrupt_not_a_solver_failure(monkeypatch):
    real = builder.update_load_variables
    calls = []

    def interrupted_hook(model, t):
        calls.append(t)
        if len(calls) == 20:  # well inside the first revolution's solve
            os.kill(os.getpid(), signal.SIGINT)
        return real(model, t)

    monkeypatch.setattr(builder, "update_load_variables", interrupted_hook)
    before = signal.getsignal(signal.SIGINT)
    with pytest.raises(KeyboardInterrupt):
        run_growth(load_mechanism("case1"), 114.7, RunSettings(revolutions=2, max_revolutions=2, transient=1))
    assert len(calls) >= 20
    assert signal.getsignal(signal.SIGINT) is before  # the handler is put back
    assert not issubclass(KeyboardInterrupt, SolverFailure)
