"""Exudyn's SolveDynamic run quietly, its failures turned into one-line reasons."""

from __future__ import annotations

import contextlib
import signal
import threading

import exudyn


class SolverFailure(RuntimeError):
    """Exudyn's time integration stopped; the message says where and why (Newton's state)."""


def solve(mbs, settings) -> None:
    """SolveDynamic without Exudyn's console banner on failure (the failure is reported by the
    caller; a sweep's JSON output must stay clean). A failure raises :class:`SolverFailure`
    with the time, the step size and the Newton residual against its tolerance (Exudyn's own
    exception says only "SolveDynamic terminated")."""
    previous = exudyn.config.printToConsole
    exudyn.config.printToConsole = False
    with _interrupts_noted() as interrupted:
        try:
            exudyn.SolveDynamic(
                mbs, settings, updateInitialValues=True, storeSolver=True, showHints=False, showCausingItems=False
            )
        except Exception as exc:
            if interrupted:  # Ctrl-C inside a Python hook, which Exudyn reports as a failed step
                raise KeyboardInterrupt from None
            raise SolverFailure(_failure_text(mbs, settings, exc)) from exc
        finally:
            exudyn.config.printToConsole = previous


@contextlib.contextmanager
def _interrupts_noted():
    """Note a Ctrl-C during the solve (a list that is non-empty after one). Exudyn calls this
    project's pre-step hook and symbolic loads from C++; a KeyboardInterrupt raised in them comes
    back as a failed step, which a sweep would record (and cache) as the speed's solver failure.
    With the note, the caller raises KeyboardInterrupt instead. Only the main thread can set a
    signal handler; elsewhere nothing changes."""
    interrupted: list = []
    if threading.current_thread() is not threading.main_thread():
        yield interrupted
        return
    previous = signal.getsignal(signal.SIGINT)

    def note(signum, frame):
        interrupted.append(signum)
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, note)
    try:
        yield interrupted
    finally:
        signal.signal(signal.SIGINT, previous)
    if interrupted:
        raise KeyboardInterrupt


def _failure_text(mbs, settings, exc: Exception) -> str:
    solver = mbs.sys.get("dynamicSolver")
    if solver is None:
        return message(exc)
    it, conv = solver.it, solver.conv
    newton = settings.timeIntegration.newton
    if conv.linearSolverFailed:
        why = f"linear solver failed (equation {conv.linearSolverCausingRow})"
    elif conv.newtonSolutionDiverged:
        why = f"Newton diverged (residual {conv.residual:.3g} N)"
    else:
        why = (
            f"Newton did not converge: residual {conv.residual:.3g} N after {it.newtonSteps} iterations, "
            f"tolerance {newton.absoluteTolerance:.3g} N"
        )
    return f"{why} at t = {it.currentTime:.6g} s (step size {it.currentStepSize:.3g} s)"


def set_state(mbs, q, v) -> None:
    mbs.systemData.SetODE2Coordinates(coordinates=list(q), configuration=exudyn.ConfigurationType.Initial)
    mbs.systemData.SetODE2Coordinates_t(coordinates=list(v), configuration=exudyn.ConfigurationType.Initial)


def message(exc: Exception) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__
