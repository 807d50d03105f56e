"""Sweeps of independent tasks (one crank speed each) on one small executor interface.

An executor runs a picklable function over items and yields ``(item, result)`` as each task
finishes: :class:`SerialExecutor` in this process, :class:`ProcessExecutor` on a local process
pool (the default), :class:`DaskExecutor` on a Dask cluster (``tcp://HOST:PORT``, or ``local``
for a ``distributed.LocalCluster`` started here). :func:`run_sweep` writes each result as one
JSON line the moment it is known, skips the items a results file already holds (so an
interrupted sweep resumes), and turns an exception in a task into a recorded failure: the sweep
goes on and loses nothing already computed.
"""

from __future__ import annotations

import json
import math
import multiprocessing
import os
import threading
import traceback
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import CancelledError, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from fem_core.errors import FourbarInputError


class Executor(Protocol):
    """Runs ``fn`` over ``items``; yields (item, result) in completion order."""

    workers: int

    def map_unordered(self, fn: Callable, items: list) -> Iterator[tuple[object, object]]: ...

    def close(self) -> None: ...

    def start(self) -> None:
        """Start the workers now, from the calling thread (before other threads compute)."""

    def terminate(self) -> None:
        """Stop at once (Ctrl-C): running tasks are abandoned, results already written stay."""


class SerialExecutor:
    """Everything in this process, in order."""

    workers = 1

    def map_unordered(self, fn, items):
        for item in items:
            yield item, fn(item)

    def start(self) -> None:
        pass

    def close(self) -> None:
        pass

    def terminate(self) -> None:
        pass


class ProcessExecutor:
    """A local pool of worker processes (one task per process at a time, single-threaded BLAS in
    each: K workers on K cores rather than K times the cores' threads spinning against each
    other). A worker that dies (a crash inside a C++ extension) breaks the pool: the tasks that
    were pending then are retried one by one in fresh pools, and the one that kills its worker
    again is reported as failed."""

    def __init__(self, workers: int | None = None):
        self.workers = int(workers or os.cpu_count() or 1)
        self._pool = None
        self._terminated = False  # by terminate(): no retries in fresh pools after it
        self._closed = False  # by close() or terminate(): no new pool, so no fork from a late thread
        # Several threads may map at once (the report's sweep and its designer runs): one of them at
        # a time retries after a worker died, since a retry replaces the pool the others use.
        self._retry_lock = threading.Lock()
        # fork (fast: the workers inherit what is imported) for the pool start() starts; a pool
        # restarted after a worker died may start from any thread, so from a forkserver
        self._start_method = "fork"

    def start(self) -> None:
        """Start the workers now, from the calling thread. A fork copies every lock that other
        threads of this process hold at that moment, so the report calls this before its
        background sweep starts and this process goes on computing (a worker forked then hung
        in the BLAS limiter's lock). Python forks all of a pool's workers at its first task."""
        self._ensure_pool().submit(_ready).result()

    def _ensure_pool(self):
        if self._closed:
            raise RuntimeError("the executor is closed")
        if self._pool is None:
            context = multiprocessing.get_context(self._start_method)
            self._pool = ProcessPoolExecutor(max_workers=self.workers, initializer=_init_worker, mp_context=context)
        return self._pool

    def map_unordered(self, fn, items):
        suspects = []  # items that were running when a worker died
        futures = {self._ensure_pool().submit(fn, item): item for item in items}
        for future in as_completed(futures):
            try:
                result = future.result()
            except (BrokenProcessPool, CancelledError):  # a worker died, or another thread's retry
                suspects.append(futures[future])  # replaced the pool: this item did not run to its end
                continue
            except Exception as exc:  # noqa: BLE001 - reported for this item, the sweep goes on
                result = TaskError(f"{type(exc).__name__}: {exc}")
            yield futures[future], result
        # Retry each suspect alone in a fresh pool: the one that kills its worker again is the
        # culprit, the others were its innocent neighbours.
        for item in suspects:
            with self._retry_lock:
                if self._terminated or self._closed:
                    return
                self._restart()
                try:
                    result = self._ensure_pool().submit(fn, item).result()
                except BrokenProcessPool as exc:
                    result = TaskError(f"worker process died ({exc})")
                except Exception as exc:  # noqa: BLE001
                    result = TaskError(f"{type(exc).__name__}: {exc}")
            yield item, result

    def _restart(self) -> None:
        self._start_method = "forkserver"
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    def close(self) -> None:
        self._closed = True
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None

    def terminate(self) -> None:
        """Kill the workers instead of waiting for their tasks (an Exudyn run takes seconds)."""
        self._terminated = self._closed = True
        if self._pool is not None:
            processes = list(getattr(self._pool, "_processes", {}).values())
            for process in processes:
                process.kill()
            for process in processes:
                process.join(timeout=5)
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None


def _ready() -> bool:
    """The task that makes a pool start its workers (:meth:`ProcessExecutor.start`)."""
    return True


def _init_worker() -> None:
    """Single-threaded BLAS and Floquet, and Ctrl-C left to the parent: it stops the pool and
    keeps what is written (a worker would otherwise die printing its own KeyboardInterrupt
    traceback)."""
    import os
    import signal

    from threadpoolctl import threadpool_limits

    from fem_core.stability.kernel import THREADS_VAR

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threadpool_limits(1)
    os.environ[THREADS_VAR] = "1"  # the pool's workers are the parallelism


@dataclass(frozen=True)
class TaskError:
    """A task that produced no result (its worker died, or the executor failed)."""

    message: str


class DaskExecutor:
    """A Dask cluster: ``address`` is a scheduler (``tcp://HOST:PORT``) or ``local``, which
    starts a ``distributed.LocalCluster`` of ``workers`` single-threaded worker processes."""

    def __init__(self, address: str, workers: int | None = None):
        try:
            from distributed import Client, LocalCluster
        except ImportError:  # pragma: no cover - depends on the installation
            raise FourbarInputError(
                f"scheduler = {address!r}: needs the 'distributed' package (pip install 'flexible-fourbar[dask]')"
            ) from None
        self._cluster = None
        if address == "local":
            n = int(workers or os.cpu_count() or 1)
            self._cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None)
            self._client = Client(self._cluster)
        else:
            try:
                self._client = Client(address, timeout=10)
            except (OSError, ValueError, TypeError) as exc:  # refused, or not an address at all
                raise FourbarInputError(f"scheduler = {address!r}: cannot connect ({exc})") from None
        self.workers = max(1, sum(w.get("nthreads", 1) for w in self._client.scheduler_info()["workers"].values()))

    def map_unordered(self, fn, items):
        from distributed import as_completed as dask_completed

        futures = {self._client.submit(fn, item, pure=False): i for i, item in enumerate(items)}
        for future in dask_completed(list(futures)):
            try:
                result = future.result()
            except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: reported for this item
                result = TaskError(f"{type(exc).__name__}: {exc}")
            yield items[futures[future]], result

    def start(self) -> None:
        pass  # the cluster's workers are processes of their own

    def close(self) -> None:
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()

    def terminate(self) -> None:
        self._client.cancel(list(self._client.futures.values()), force=True)


def make_executor(workers: int | None = None, scheduler: str | None = None) -> Executor:
    """The executor for ``--workers`` / ``--scheduler``: Dask if a scheduler is given, else a
    process pool (serial for one worker)."""
    if workers is not None and workers < 1:
        raise FourbarInputError(f"workers = {workers}: must be at least 1")
    if scheduler:
        return DaskExecutor(scheduler, workers)
    if workers == 1:
        return SerialExecutor()
    return ProcessExecutor(workers)


class _Guarded:
    """``fn`` with any exception turned into a failure record (picklable for the workers)."""

    def __init__(self, fn: Callable, key: Callable):
        self.fn, self.key = fn, key

    def __call__(self, item):
        try:
            return self.fn(item)
        except Exception as exc:  # noqa: BLE001 - one failed task must not end the sweep
            last = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
            where = f" ({Path(last.filename).name}:{last.lineno})" if last else ""
            return {**self.key(item), "status": f"error: {type(exc).__name__}: {exc}{where}"}


def read_results(path: Path | None) -> list[dict]:
    """The records of a JSONL results file (a truncated last line, from an interrupted write,
    is ignored)."""
    if path is None or not Path(path).exists():
        return []
    out = []
    for line in Path(path).read_text().splitlines():
        line = line.strip()
        if not line:
            continue
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return out


class SweepStopped(Exception):
    """:func:`run_sweep` was stopped by its ``stop`` event: the records so far are written, the
    rest never will be."""


class SweepRecords(list):
    """The records of a sweep, one per item in the items' order, with what was reused:
    ``reused`` records came from the results file (their whole key matched), ``stale`` records
    of that file were for the same case and speed but differ in some other part of their key
    (another mechanism, setting or record format) and were recomputed."""

    reused: int = 0
    stale: int = 0

    def reuse_note(self, results: Path | None) -> str:
        if results is None:
            return ""
        note = f"{self.reused} of {len(self)} results reused from {results}"
        if self.stale:
            note += f"; {self.stale} records there were for a different mechanism or settings and were recomputed"
        return note


def _own_key(item) -> dict:
    return item.key()


def run_own(item) -> dict:
    """A sweep task's own record: every task of this project has ``key()`` (everything that
    determines its result) and ``run()`` (its JSON record); picklable for the workers."""
    return item.run()


def run_sweep(
    fn: Callable[[object], dict],
    items: Iterable,
    key: Callable[[object], dict] | None = None,
    results: Path | None = None,
    executor: Executor | None = None,
    progress: str | None = None,
    stop: threading.Event | None = None,
) -> SweepRecords:
    """Run ``fn`` over ``items`` and return one record per item, in the items' order.

    Parameters
    ----------
    fn : picklable; returns a JSON-serialisable dict per item
    key : the identifying fields of an item as a dict: everything that determines its result;
        default the item's own ``key()`` (e.g. :meth:`exudyn_models.tasks.SpeedTask.key`: case,
        speed and the fingerprints of the whole mechanism and every setting); each record
        carries them, and their canonical JSON text as ``task``, by which a rerun recognises the
        items already done
    results : JSONL file: records already in it are reused, new ones appended as they finish
    executor : default :class:`SerialExecutor`
    progress : label of a progress bar on stderr (None: no bar)
    stop : set by another thread to end the sweep (e.g. on Ctrl-C there): no record that
        arrives after it is kept, since the runs it would come from were being cancelled, and
        :class:`SweepStopped` is raised
    """
    items = list(items)
    key = key or _own_key
    executor = executor or SerialExecutor()
    done = {record["task"]: record for record in read_results(results) if isinstance(record.get("task"), str)}
    keys = [key_text(key(item)) for item in items]
    todo = [item for item, k in zip(items, keys, strict=True) if k not in done]
    out = SweepRecords()
    out.reused = len(items) - len(todo)
    # records for the same case and speed whose key differs elsewhere: a changed design or setting
    same_place = {_place(r) for r in done.values()}
    out.stale = sum(_place(key(item)) in same_place for item in todo)
    bar = _progress(progress, len(items), len(items) - len(todo))
    handle = None
    if results is not None:
        Path(results).parent.mkdir(parents=True, exist_ok=True)
        handle = open(results, "a+")  # noqa: SIM115 - kept open for the whole sweep
        if handle.tell() > 0:  # an interrupted write leaves a partial last line: end it
            handle.seek(handle.tell() - 1)
            if handle.read(1) != "\n":
                handle.write("\n")
    try:
        if stop is not None and stop.is_set():  # stopped before it began: submit nothing
            todo = []
        for item, record in executor.map_unordered(_Guarded(fn, key), todo):
            if stop is not None and stop.is_set():
                break
            if isinstance(record, TaskError):
                record = {"status": f"error: {record.message}"}
            record = {**key(item), **record, "task": key_text(key(item))}
            done[record["task"]] = record
            if handle is not None:
                handle.write(json.dumps(jsonable(record)) + "\n")
                handle.flush()
                os.fsync(handle.fileno())
            if bar is not None:
                bar.update(1)
    finally:
        if handle is not None:
            handle.close()
        if bar is not None:
            bar.close()
    if stop is not None and stop.is_set():
        raise SweepStopped(f"stopped with {len(done)} of {len(items)} records")
    out.extend(done[k] for k in keys)
    return out


def key_text(fields: dict) -> str:
    """The canonical JSON text of a task's key: what a results file is searched by."""
    return json.dumps(jsonable(fields), sort_keys=True)


def _place(fields: dict) -> tuple:
    return (fields.get("case"), fields.get("model"), str(fields.get("speed_rad_s", fields.get("speeds_rad_s"))))


def jsonable(value):
    """NaN and infinities as null (JSON has neither), numpy scalars as Python numbers,
    containers recursively."""
    if isinstance(value, np.generic):
        value = value.item()
    if hasattr(value, "as_dict") and not isinstance(value, type):  # a typed record: its JSON
        return jsonable(value.as_dict())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple | np.ndarray):
        return [jsonable(v) for v in value]
    return value


def _progress(label: str | None, total: int, initial: int):
    if label is None:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=label, unit="task", leave=False, dynamic_ncols=True, disable=None)
