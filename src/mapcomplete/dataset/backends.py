"""Where the runs of a build execute: this process, a local process pool, or a Dask cluster.

Every backend maps :func:`mapcomplete.dataset.runs.build_run` over the runs still missing and
yields each :class:`~mapcomplete.dataset.runs.RunOutcome` as its run finishes; since
``build_run`` is idempotent and writes atomically, none of them has to track files.

* local processes (:func:`_run_local`): ``concurrent.futures.ProcessPoolExecutor`` over
  ``spawn``-started workers with one BLAS / numba thread each. A worker that dies (OOM killer,
  ``kill -9``) ends the build with a :class:`DatasetError` naming its run instead of hanging;
  SIGTERM of the build stops the workers too;
* Dask (:func:`_run_dask`): runs submitted as futures with keys unique to the build; a lost
  worker's runs are rescheduled by the scheduler.
"""

from __future__ import annotations

import contextlib
import hashlib
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict
from typing import Any

from mapcomplete.dataset.runs import RunOutcome, RunTask, build_run
from mapcomplete.errors import DatasetError

__all__: list[str] = []


@contextlib.contextmanager
def _single_threaded_children() -> Iterator[None]:
    """Child processes get one BLAS/numba thread each (the parallelism is over runs)."""
    keys = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")
    saved = {k: os.environ.get(k) for k in keys}
    for k in keys:
        os.environ.setdefault(k, "1")
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """Turn SIGTERM into KeyboardInterrupt while the pool runs, so that ``kill PID`` of the
    build also stops its worker processes instead of orphaning them (``kill -9`` cannot be
    caught; the workers then end when their current run does, and the build resumes)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt(f"signal {signum}")

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


class _RecordingContext:
    """A multiprocessing context that keeps every worker Process it creates, so that the exit
    code of a dead worker can be read even after the pool has forgotten it (the pool spawns its
    workers on demand and drops them from its own table when it breaks)."""

    def __init__(self, ctx: Any) -> None:
        self._ctx = ctx
        self.created: list[Any] = []

    def __getattr__(self, name: str) -> Any:
        return getattr(self._ctx, name)

    def Process(self, *args: Any, **kwargs: Any) -> Any:  # noqa: N802 - the multiprocessing name
        proc = self._ctx.Process(*args, **kwargs)
        self.created.append(proc)
        return proc

    def processes(self) -> dict[int, Any]:
        """pid -> Process of every worker started so far."""
        return {p.pid: p for p in self.created if p.pid is not None}


def _run_local(tasks: Sequence[RunTask], workers: int) -> Iterator[RunOutcome]:
    """:func:`build_run` over ``tasks`` in ``workers`` spawned processes (in this process when
    ``workers`` is 1), yielding each outcome as its run finishes.

    A worker process that dies (the OOM killer, ``kill -9``) breaks the pool: the build stops at
    once with a :class:`DatasetError` naming the run that worker was building (the old
    ``multiprocessing.Pool`` waited forever for it). Every run finished before is on disk and a
    rerun of the build resumes from there.
    """
    if workers <= 1 or len(tasks) <= 1:
        for t in tasks:
            yield build_run(t)
        return
    n = min(workers, len(tasks))
    ctx = multiprocessing.get_context("spawn")
    # per worker slot: its pid and 1 + the index of the task it is building (0: none), written
    # by the worker itself (shared memory: readable after the worker died)
    table = ctx.RawArray("q", 2 * n)
    counter = ctx.Value("i", 0)
    completed = False
    with _single_threaded_children():
        # workers are spawned by the first submissions, inside the one-thread environment
        recording = _RecordingContext(ctx)
        executor = ProcessPoolExecutor(max_workers=n, mp_context=recording,  # type: ignore[call-overload]
                                       initializer=_init_worker, initargs=(table, counter))
        futures = {executor.submit(_tracked_build_run, i, t): i for i, t in enumerate(tasks)}
    try:
        with _sigterm_as_interrupt():
            for fut in as_completed(futures):
                try:
                    outcome = fut.result()
                except BrokenProcessPool:
                    raise DatasetError(_lost_worker_message(tasks, table, n, recording.processes())) from None
                yield outcome
        completed = True
    finally:
        if not completed:  # interrupted, a worker lost, or a run failed: stop the other workers now
            for p in recording.processes().values():
                with contextlib.suppress(Exception):
                    p.terminate()
        executor.shutdown(wait=True, cancel_futures=True)


_WORKER_TABLE: Any = None
_WORKER_SLOT = -1


def _init_worker(table: Any, counter: Any) -> None:
    """Worker initializer: take a slot of the shared table and write this process's pid there."""
    global _WORKER_TABLE, _WORKER_SLOT
    with counter.get_lock():
        _WORKER_SLOT = int(counter.value)
        counter.value += 1
    _WORKER_TABLE = table
    table[2 * _WORKER_SLOT] = os.getpid()


def _tracked_build_run(index: int, task: RunTask) -> RunOutcome:
    """:func:`build_run`, with the task's index in this worker's slot while it runs."""
    table, slot = _WORKER_TABLE, _WORKER_SLOT
    if table is not None:
        table[2 * slot + 1] = index + 1
    try:
        return build_run(task)
    finally:
        if table is not None:
            table[2 * slot + 1] = 0


def _lost_worker_message(tasks: Sequence[RunTask], table: Any, n: int, processes: dict[int, Any]) -> str:
    """Which run the dead worker was building, how it died, and what to do."""
    for p in processes.values():
        with contextlib.suppress(Exception):
            p.join(timeout=5.0)
    busy: list[tuple[int, RunTask]] = []  # (pid, task) of every worker that was inside a run
    for slot in range(n):
        pid, index = int(table[2 * slot]), int(table[2 * slot + 1])
        if pid and index:
            busy.append((pid, tasks[index - 1]))

    codes = {pid: _exit_code(processes[pid]) for pid, _ in busy if pid in processes}

    def exitcode(pid: int) -> int | None:
        return codes.get(pid)

    # the pool terminates (SIGTERM) its other workers once one died: the dead one is the other
    dead = [(pid, t) for pid, t in busy if exitcode(pid) not in (None, -signal.SIGTERM)] or busy
    out_dir = tasks[0].out_dir if tasks else "?"
    if not dead:
        return (f"a worker process of the data set build died between two runs; the runs finished so far are "
                f"kept in {out_dir}: run the build again to resume")
    pid, task = dead[0]
    code = exitcode(pid)
    if code == -signal.SIGKILL:
        how = "killed by SIGKILL, as the OOM killer does: out of memory?"
    elif code is not None and code < 0:
        how = f"killed by {_signal_name(-code)}"
    else:
        how = f"exit status {code}" if code is not None else "exit status unknown"
    others = [f"{t.env_name} run {t.run}" for p_, t in busy if p_ != pid]
    also = f"; stopped with it: {', '.join(others)}" if others else ""
    return (f"environment {task.env_name} run {task.run}: the worker process building it died ({how}){also}; "
            f"the runs finished so far are kept in {out_dir}: run the build again to resume")


def _exit_code(process: Any, *, timeout_s: float = 10.0) -> int | None:
    """The exit code of a worker that has ended, ``None`` if it is still alive after ``timeout_s``.

    The pool's own management thread reaps its dead workers at the same time as this one: the
    thread whose ``waitpid`` loses that race reads ``None`` although the process has ended, until
    the winner has stored the code in the shared Process object a moment later. So read it again
    until it shows."""
    deadline = time.monotonic() + timeout_s
    while True:
        with contextlib.suppress(Exception):
            code = process.exitcode
            if code is not None:
                return int(code)
        if time.monotonic() >= deadline:
            return None
        time.sleep(0.02)


def _signal_name(signum: int) -> str:
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def _task_key(task: RunTask) -> str:
    """The Dask key of a run: readable, and unique to the task (output directory and every
    parameter included). Keys are shared by all clients of a scheduler: with ``ENV-RUN`` alone,
    a second build of the same environments into another directory, submitted while the first
    one's futures were held, got the first build's results and never wrote its own files."""
    import json

    token = hashlib.sha256(json.dumps(asdict(task), sort_keys=True, default=str).encode()).hexdigest()[:16]
    return f"mapcomplete-run-{task.env_name}-{task.run}-{token}"


def _run_dask(tasks: Sequence[RunTask], address: str) -> Iterator[RunOutcome]:
    """Map :func:`build_run` over a Dask cluster, in the order given (the scheduler runs the
    earlier submissions first). A worker lost in the middle of a run (killed, out of memory,
    its machine gone) costs nothing but time: the scheduler gives its runs to other workers
    (``build_run`` is idempotent and writes atomically), each future is yielded once. A run
    whose workers died ``distributed.scheduler.allowed-failures`` times (3) stops the build
    with a :class:`DatasetError` naming it; run the build again to resume."""
    try:
        from dask.distributed import Client, as_completed
        from distributed import KilledWorker
    except ImportError:
        raise DatasetError(
            "scheduler_address: dask.distributed is not installed (pip install 'mapcomplete[dask]')"
        ) from None
    try:
        client = Client(address, timeout="30s")
    except (OSError, TimeoutError) as exc:
        raise DatasetError(f"scheduler_address: cannot connect to the Dask scheduler at {address}: {exc}") from None
    try:
        by_key = {_task_key(t): t for t in tasks}
        futures = client.map(build_run, list(by_key.values()), pure=False, key=list(by_key))
        for fut in as_completed(futures):
            try:
                outcome = fut.result()
            except KilledWorker as exc:
                t = by_key[fut.key]
                raise DatasetError(
                    f"environment {t.env_name} run {t.run}: every Dask worker that took it died ({exc}); "
                    f"out of memory? Run the build again to resume"
                ) from None
            yield outcome
    finally:
        client.close()
