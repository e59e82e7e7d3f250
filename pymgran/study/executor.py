"""The one executor: a function mapped over plain-data tasks on local processes or a
dask.distributed cluster, results yielded as they finish.

``run_tasks(fn, tasks, workers=N)`` runs on ``N`` local processes (spawned, Ctrl-C
ignored in them and their progress bars off; a run in flight is stopped when the
caller stops iterating, and a SIGTERM to the caller stops them as Ctrl-C does);
``scheduler="tcp://HOST:PORT"`` sends the same tasks to
a running Dask cluster, whose workers need pymgran installed. ``workers=1`` runs
in this process, in order. ``fn`` must be a module-level function and the tasks
picklable. Every item is ``(index, result, exception)``: a task that raised, or
whose worker died, gives its exception and result None; the caller decides what
a failed task means. Used by sweeps, the benchmark and the scenario scripts.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Callable, Iterator, Sequence

from ..run.tables import SweepError


def _quiet_worker():
    """Process-pool workers: Ctrl-C is for the parent, which stops them; no bars."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.environ["PYMGRAN_NO_PROGRESS"] = "1"


@contextlib.contextmanager
def sigterm_as_interrupt():
    """A polite kill (SIGTERM) raises KeyboardInterrupt in the main thread, so the runs in
    flight stop as on Ctrl-C and what was asked to be written is kept, instead of the
    process dying and orphaning its worker processes."""
    old = None
    if threading.current_thread() is threading.main_thread():
        old = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        yield
    finally:  # (a generator holding this may be finalised in another thread)
        if old is not None and threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGTERM, old)


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def _in_process(fn, tasks) -> Iterator[tuple[int, object, BaseException | None]]:
    for i, task in enumerate(tasks):
        try:
            yield i, fn(task), None
        except Exception as exc:  # noqa: BLE001 - the caller decides
            yield i, None, exc


def _local(fn, tasks, workers: int):
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    ex = ProcessPoolExecutor(
        max_workers=workers, mp_context=multiprocessing.get_context("spawn"), initializer=_quiet_worker
    )
    clean = False
    with sigterm_as_interrupt():
        try:
            futures = {ex.submit(fn, t): i for i, t in enumerate(tasks)}
            for fut in as_completed(futures):
                try:
                    yield futures[fut], fut.result(), None
                except Exception as exc:  # the task raised, or its process died (BrokenProcessPool)
                    yield futures[fut], None, exc
            clean = True
        finally:
            if clean:
                ex.shutdown(wait=True)
            elif hasattr(ex, "terminate_workers"):  # interrupted (Python >= 3.14)
                ex.terminate_workers()
            else:  # interrupted: stop the runs in flight rather than wait for them
                procs = list((getattr(ex, "_processes", None) or {}).values())  # shutdown forgets them
                ex.shutdown(wait=False, cancel_futures=True)
                for proc in procs:
                    proc.terminate()
                for proc in procs:
                    proc.join(timeout=2)


def _dask(fn, tasks, address: str, keys):
    try:
        from dask.distributed import Client, as_completed
    except ImportError as exc:
        raise SweepError(f"--scheduler needs dask[distributed] ({exc})") from None
    try:
        client = Client(address, timeout="20s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise SweepError(
            f"cannot reach the dask scheduler at {address}: {type(exc).__name__}: {' '.join(str(exc).split())}"
        ) from None
    futures = {}
    try:
        for i, t in enumerate(tasks):
            kw = {} if keys is None else {"key": keys[i]}
            futures[client.submit(fn, t, retries=0, pure=False, **kw)] = i
        for fut in as_completed(list(futures)):
            try:
                yield futures[fut], fut.result(), None
            except Exception as exc:  # the task raised, a worker died (KilledWorker), a lost task
                yield futures[fut], None, exc
    finally:
        try:
            client.cancel(list(futures))
        finally:
            client.close()


def run_tasks(
    fn: Callable,
    tasks: Sequence,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    keys: Sequence[str] | None = None,
) -> Iterator[tuple[int, object, BaseException | None]]:
    """Yield ``(index into tasks, fn(task) or None, exception or None)`` as tasks finish.

    workers: local processes (default ``os.cpu_count()``, never more than the tasks;
    1: in this process, in order). scheduler: a dask.distributed address instead
    (keys: the tasks' Dask keys, default Dask's own). Close the iterator (or leave
    its loop) to stop what is still running."""
    tasks = list(tasks)
    if scheduler:
        return _dask(fn, tasks, scheduler, keys)
    n = max(1, min(workers or os.cpu_count() or 1, len(tasks) or 1))
    return _in_process(fn, tasks) if n == 1 else _local(fn, tasks, n)


def map_tasks(
    fn: Callable,
    tasks: Sequence,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    each: Callable[[int, object], None] | None = None,
) -> list:
    """fn over every task, results in the tasks' order; the first task that raised re-raises.
    each(index, result): called as each task finishes (in finishing order), e.g. to log it."""
    tasks = list(tasks)
    out = [None] * len(tasks)
    it = run_tasks(fn, tasks, workers=workers, scheduler=scheduler)
    try:
        for i, res, exc in it:
            if exc is not None:
                raise exc
            out[i] = res
            if each is not None:
                each(i, res)
    finally:
        it.close()
    return out
