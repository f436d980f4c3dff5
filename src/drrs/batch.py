"""Many closed-loop runs in one call: in process, over local cores, or on Dask.

:func:`run_batch` maps a picklable function over payloads and returns the
results in payload order, whatever order they finish in. Three executors:

* in process (``jobs=1``), or a pool of ``jobs`` worker processes
  (``jobs=0``: one per core);
* a Dask cluster: ``scheduler="local"`` starts a ``LocalCluster`` on this
  machine, any other string is the address of a running scheduler
  (``tcp://host:8786``). Dask re-runs the tasks of a lost worker.

With a :class:`~drrs.store.ResultStore`, each result is committed as it
arrives and payloads whose index is already stored are not run again, so an
interrupted batch resumes where it stopped.

Interrupts stop a batch cleanly, however many arrive: on Ctrl-C, SIGTERM
(raised as :class:`Terminated`, see :func:`terminate_as_interrupt`) or any
error, the pool's queued work is cancelled, its workers are terminated (then
killed if they linger) and joined, and a Dask client and cluster are closed,
with further SIGINT and SIGTERM held off until that is done. Workers ignore
SIGINT (the parent decides), and on Linux die with their parent
(``PR_SET_PDEATHSIG``), so no worker outlives it.

Controllers registered at run time with
:func:`~drrs.control.registry.register_controller` are registered again in
every worker, pool or Dask, from the module path of their factory
(:func:`~drrs.control.registry.worker_registrations`); built-ins and entry
points of ``drrs.controllers`` are found by name there.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import logging
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Generator, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from types import FrameType
from typing import Any, TextIO

from drrs.control.registry import ensure_registered, worker_registrations
from drrs.errors import ConfigError
from drrs.store import ResultStore
from drrs.validate import check_arguments, check_scheduler


class Progress:
    """A one-line progress bar on a stream, with rate and ETA."""

    def __init__(
        self,
        total: int,
        *,
        label: str = "runs",
        stream: TextIO | None = None,
        enabled: bool = True,
        done: int = 0,
    ) -> None:
        self.total = total
        self.count = done
        self.start_count = done
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        self.enabled = enabled
        self.t0 = time.monotonic()
        self._last = 0.0
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def update(self, n: int = 1) -> None:
        """Count ``n`` more finished runs and redraw.

        On a terminal the line is redrawn in place at most 10 times a second;
        elsewhere (a log file) a new line is written at most every 5 s.
        """
        self.count += n
        if not self.enabled:
            return
        now = time.monotonic()
        last = self.count == self.total
        if self._tty and (now - self._last > 0.1 or last):
            self.stream.write("\r" + self.line(now) + "\x1b[K" + ("\n" if last else ""))
        elif not self._tty and (now - self._last > 5.0 or last):
            self.stream.write(self.line(now) + "\n")
        else:
            return
        self._last = now
        self.stream.flush()

    def line(self, now: float | None = None) -> str:
        """The progress line."""
        now = time.monotonic() if now is None else now
        elapsed = max(now - self.t0, 1e-9)
        rate = (self.count - self.start_count) / elapsed
        left = self.total - self.count
        eta = left / rate if rate > 0 else float("inf")
        width = 30
        filled = int(width * self.count / max(self.total, 1))
        bar = "#" * filled + "-" * (width - filled)
        eta_s = f"{eta:6.1f} s" if eta != float("inf") else "     ? s"
        return (
            f"[{bar}] {self.count}/{self.total} {self.label}  {rate:7.1f}/s  "
            f"elapsed {elapsed:6.1f} s  ETA {eta_s}"
        )


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so that every cleanup path runs for it too."""


#: Worker processes per core a local pool (or a LocalCluster) may have: more
#: run no faster, and each loads its own copy of the kernels.
JOBS_PER_CORE = 4


def check_local_jobs(jobs: int, scheduler: str | None) -> None:
    """Refuse more local worker processes than :data:`JOBS_PER_CORE` per core.

    A remote Dask scheduler's workers are the cluster's, and are not bounded
    here.

    Raises
    ------
    ConfigError
        Naming the bound and the fix.
    """
    if scheduler not in (None, "local"):
        return
    cores = os.cpu_count() or 1
    limit = JOBS_PER_CORE * cores
    if jobs > limit:
        raise ConfigError(
            f"jobs={jobs} worker processes: at most {limit} on this machine ({cores} cores, "
            f"{JOBS_PER_CORE} per core; more run no faster and each loads the kernels); give "
            "--jobs 0 for one per core"
        )


def _raise_terminated(signum: int, frame: FrameType | None) -> None:
    raise Terminated


@contextlib.contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """In the block, SIGTERM raises :class:`Terminated` (main thread only; else a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
    """Hold off SIGINT and SIGTERM for the block (cleanup that must not be cut short).

    A signal that arrives meanwhile is remembered; when the block ends, it is
    raised (:class:`KeyboardInterrupt` or :class:`Terminated`) unless an
    exception is already on its way. Outside the main thread, a no-op.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []

    def hold(signum: int, frame: FrameType | None) -> None:
        caught.append(signum)

    old_int = signal.signal(signal.SIGINT, hold)
    old_term = signal.signal(signal.SIGTERM, hold)
    failed = False
    try:
        yield
    except BaseException:
        failed = True
        raise
    finally:
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)
        if caught and not failed:
            raise Terminated if caught[0] == signal.SIGTERM else KeyboardInterrupt


_PR_SET_PDEATHSIG = 1


@contextlib.contextmanager
def _sigint_blocked() -> Iterator[None]:
    """Block SIGINT in this thread for the block (where the platform allows)."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _watch_parent(parent: int) -> None:
    while True:
        if os.getppid() != parent:
            os._exit(1)
        time.sleep(0.5)


def _register(registrations: Sequence[tuple[str, str]]) -> None:
    """Register the parent's run-time controllers in this worker (what imports)."""
    if not registrations:
        return
    for name, reference in registrations:
        # one that does not import here is reported by name when a run asks for it
        with contextlib.suppress(Exception):
            ensure_registered(name, reference)


def _call_registered(
    registrations: Sequence[tuple[str, str]], fn: Callable[[Any], Any], payload: Any
) -> Any:
    """``fn(payload)`` on a Dask worker, after registering the parent's controllers."""
    _register(registrations)
    return fn(payload)


def _registrations() -> tuple[tuple[str, str], ...]:
    return worker_registrations()


def _worker_init(parent: int, registrations: Sequence[tuple[str, str]] = ()) -> None:
    """Set up a pool worker: leave SIGINT to the parent, die with the parent.

    Then register the parent's run-time controllers (``(name, reference)``).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})  # ignored now
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent:  # the parent died before the line above
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()
    _register(registrations)


def dask_setup(worker: object) -> None:
    """Dask preload hook: a LocalCluster worker leaves SIGINT to this process.

    A Ctrl-C at the terminal reaches the whole process group; the parent
    closes the cluster, and a worker that raised KeyboardInterrupt on its own
    would only print a traceback.
    """
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def _stop_pool(pool: ProcessPoolExecutor, *, grace: float = 2.0) -> None:
    """Cancel a pool's queued work, terminate its workers and join them (then kill).

    A worker terminated while it sends a result leaves half a message in the
    result pipe, and the pool's manager thread waits for the rest forever
    (and the interpreter, at exit, for that thread). Once the workers are
    gone, this process closes its own end of the pipe, so that the wait ends
    (end of file) and the thread stops.
    """
    procs = getattr(pool, "_processes", None) or {}
    workers = list(procs.values())
    manager = getattr(pool, "_executor_manager_thread", None)
    results = getattr(pool, "_result_queue", None)
    pool.shutdown(wait=False, cancel_futures=True)
    for w in workers:
        with contextlib.suppress(Exception):
            w.terminate()
    deadline = time.monotonic() + grace
    for w in workers:
        w.join(max(0.0, deadline - time.monotonic()))
    for w in workers:
        if w.is_alive():
            with contextlib.suppress(Exception):
                w.kill()
            w.join(1.0)
    if isinstance(manager, threading.Thread):
        manager.join(0.2)
        if manager.is_alive() and results is not None:
            with contextlib.suppress(Exception):
                results._writer.close()
        manager.join(grace)


#: Environment variables that set the thread count of the BLAS libraries numpy
#: and scipy may load (OpenBLAS, MKL, OpenMP-based ones).
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS")


@contextlib.contextmanager
def _worker_blas_threads(jobs: int) -> Iterator[None]:
    """Start the workers with ``cpu_count // jobs`` BLAS threads each (at least 1).

    Each worker's numpy would otherwise start one BLAS thread per core, and
    ``jobs`` such pools on the same cores spin against each other on the small
    matrix work of a run (``lqr``'s Riccati solve: 2.9x slower on two workers).
    A value the user set in the environment is kept. The variables are set
    while the workers start (they read them when numpy loads) and restored.
    Dask's nanny workers get one thread each from Dask itself
    (``distributed.nanny.pre-spawn-environ``).
    """
    per_worker = str(max(1, (os.cpu_count() or 1) // max(1, jobs)))
    saved = {k: os.environ.get(k) for k in BLAS_THREAD_VARIABLES}
    for k, v in saved.items():
        if v is None:
            os.environ[k] = per_worker
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)


def _in_process(
    fn: Callable[[Any], Any], items: Sequence[tuple[int, Any]], jobs: int
) -> Generator[tuple[int, Any], None, None]:
    if jobs <= 1 or len(items) <= 1:
        for i, payload in items:
            yield i, fn(payload)
        return
    ctx = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(
        max_workers=jobs,
        mp_context=ctx,
        initializer=_worker_init,
        initargs=(os.getpid(), _registrations()),
    )
    finished = False
    try:
        # The workers start at the first submit. They inherit a blocked SIGINT
        # (a Ctrl-C is the parent's to handle, even while a worker imports);
        # the parent's own Ctrl-C stays pending until the mask is restored.
        with _sigint_blocked(), _worker_blas_threads(jobs):
            futures = {pool.submit(fn, payload): i for i, payload in items}
        for fut in as_completed(futures):
            yield futures[fut], fut.result()
        finished = True
    finally:
        with signals_held():
            if finished:
                pool.shutdown(wait=True)
            else:
                _stop_pool(pool)


def _on_dask(
    fn: Callable[[Any], Any], items: Sequence[tuple[int, Any]], jobs: int, scheduler: str
) -> Generator[tuple[int, Any], None, None]:
    try:
        # Threads Dask starts here inherit the blocked SIGINT, and so do the
        # worker processes they start.
        with _sigint_blocked():
            from dask.distributed import Client, LocalCluster
            from dask.distributed import as_completed as dask_completed
    except ImportError:
        raise ConfigError("--scheduler needs Dask: pip install 'drrs[distributed]'") from None
    cluster: Any = None
    client: Any = None
    finished = False
    try:
        if scheduler == "local":
            # Dask's workers log a warning for each task cut short; an
            # interrupted study expects that.
            os.environ.setdefault("DASK_LOGGING__DISTRIBUTED", "critical")
            with _sigint_blocked():
                cluster = LocalCluster(
                    n_workers=jobs,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    # no dashboard; its HTTP server on any free port, not 8787
                    scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                    host="127.0.0.1",
                    preload=["drrs.batch"],  # dask_setup: workers leave SIGINT to us
                )
                client = Client(cluster)
        else:
            try:
                client = Client(scheduler, timeout=10)
            except (OSError, ValueError, TypeError) as exc:
                raise ConfigError(
                    f"cannot reach the Dask scheduler at {scheduler!r}: {exc}"
                ) from None
        registrations = _registrations()
        task = functools.partial(_call_registered, registrations, fn) if registrations else fn
        futures = client.map(task, [p for _, p in items], pure=False)
        index = {f.key: i for f, (i, _) in zip(futures, items, strict=True)}
        for fut in dask_completed(futures):
            yield index[fut.key], fut.result()
        finished = True
    finally:
        with signals_held():
            if not finished:
                # Stopped early: busy workers are killed after a few seconds;
                # that is expected here, not worth Dask's warnings.
                logging.getLogger("distributed").setLevel(logging.CRITICAL)
            if client is not None:
                with contextlib.suppress(Exception):
                    client.close(timeout=10)
            if cluster is not None:
                with contextlib.suppress(Exception):
                    cluster.close(timeout=10)


def run_batch(
    fn: Callable[[Any], Any],
    payloads: Sequence[Any],
    *,
    jobs: int = 0,
    scheduler: str | None = None,
    store: ResultStore | None = None,
    progress: bool = True,
    label: str = "runs",
    sizes: Sequence[int] | None = None,
) -> list[Any]:
    """Run ``fn(payload)`` for every payload; results in payload order.

    Parameters
    ----------
    fn : callable
        A module-level (picklable) function. With a ``store`` it must return a
        JSON-serializable ``dict``.
    payloads : sequence
        Picklable inputs; payload ``i`` has index ``i`` in the store.
    jobs : int
        Worker processes (``0``: one per core; ``1``: in this process).
    scheduler : str, optional
        ``"local"`` for a Dask LocalCluster, or a Dask scheduler address,
        checked (and tried) first by :func:`drrs.validate.check_scheduler`.
    store : ResultStore, optional
        Commit each result as it arrives; skip payloads already stored.
    progress : bool
        Draw a progress bar with rate and ETA on standard error.
    label : str
        What the progress bar counts.
    sizes : sequence of int, optional
        How many of ``label`` each payload holds (default one each), for
        payloads that bundle several runs; the progress bar counts these.
    """
    check_arguments(jobs=jobs, scheduler=scheduler, progress=progress)
    if jobs < 0:
        raise ConfigError(f"jobs={jobs} must be 0 (one per core) or a number of processes")
    check_local_jobs(jobs, scheduler)
    scheduler = check_scheduler(scheduler)
    jobs = (os.cpu_count() or 1) if jobs == 0 else jobs
    done = store.done() if store is not None else set()
    items = [(i, p) for i, p in enumerate(payloads) if i not in done]
    weight = [1] * len(payloads) if sizes is None else [int(k) for k in sizes]
    if len(weight) != len(payloads):
        raise ConfigError(f"sizes has {len(weight)} entries for {len(payloads)} payloads")
    bar = Progress(
        sum(weight),
        label=label,
        enabled=progress,
        done=sum(weight[i] for i in done if 0 <= i < len(weight)),
    )
    results: dict[int, Any] = {}
    stream = (
        _in_process(fn, items, jobs) if scheduler is None else _on_dask(fn, items, jobs, scheduler)
    )
    try:
        for i, res in stream:
            if store is not None:
                store.add(i, res)
            else:
                results[i] = res
            bar.update(weight[i])
    finally:
        stream.close()  # stops the pool or the Dask client now, not when collected
    if store is not None:
        return store.records()
    return [results[i] for i in range(len(payloads))]
