"""A piece of the report run in a background thread while this process computes the next.

The growth sweep's work and the designer's runs (``sections.STARTED``) are in the executor's
worker processes; their threads only hand out tasks and write records. Beside them, stage 1
(the paper's tables, the paper fit, the damping survival; one core) uses the core the workers
leave idle whenever they wait. With a serial
executor the piece runs at once, in this thread, as before: a second thread computing in this
process would only contend for the GIL and the BLAS thread limits.
"""

from __future__ import annotations

import threading
from collections.abc import Callable


class Background:
    """``work(stop)`` started now; :meth:`result` waits for it and returns its value (or raises
    its exception). :meth:`cancel` sets ``stop``, which the work checks (e.g. ``run_sweep``
    keeps no record that arrives after it): call it before the executor is terminated."""

    def __init__(self, work: Callable[[threading.Event], object], in_background: bool):
        self._stop = threading.Event()
        self._value, self._error = None, None
        if not in_background:
            self._value = work(self._stop)
            self._thread = None
            return
        self._thread = threading.Thread(target=self._run, args=(work,), name="report-background", daemon=True)
        self._thread.start()

    def _run(self, work) -> None:
        try:
            self._value = work(self._stop)
        except BaseException as exc:  # noqa: BLE001 - handed to the thread that waits for it
            self._error = exc

    def result(self):
        if self._thread is not None:
            self._thread.join()
        if self._error is not None:
            raise self._error
        return self._value

    def cancel(self) -> None:
        """Ask the work to stop (it ends once the executor's runs return or are killed)."""
        self._stop.set()
