"""The executor for per-image work: run many independent jobs on a local process pool (the
default), in this process (one worker), or on a Dask distributed cluster.

A job is a picklable function and its arguments. What every job of a batch needs (a camera
model, a board, a sensor that renders) is a :class:`Context`: a picklable *recipe* built
once per worker process and kept there — it replaces the hand-written pool initialisers
with module globals, and it reaches machines a ``fork`` never does. A job that draws random
numbers gets its own :class:`numpy.random.SeedSequence` (``seed=``: the ``i``-th child of
one root), never one per worker, so results do not depend on the
backend or on the number of workers.

Results come back in input order as :class:`JobResult`; an exception in a job is that job's
failure (``ok`` false, ``error`` one line), as a failed image is today. ``progress`` is
called as results arrive; Ctrl-C (``KeyboardInterrupt``) cancels what is pending, shuts the
pool down and propagates.

Examples
--------
>>> with make_executor(workers=1) as ex:
...     [r.value for r in ex.map(pow, [(2, 3), (3, 2)])]
[8, 9]
"""

from __future__ import annotations

import contextlib
import contextvars
import itertools
import os
import threading
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from seeprobe.conventions.errors import InputError

__all__ = ["Context", "Executor", "ExecutorError", "Handle", "JobResult", "SCHEDULER_ENV",
           "current_or_new", "default_workers", "job_seeds", "make_executor",
           "use_executor"]

#: The environment variable naming a Dask scheduler (``tcp://HOST:8786``) when
#: ``--scheduler`` is not given.
SCHEDULER_ENV = "SEEPROBE_SCHEDULER"

_TOKENS = itertools.count()


class ExecutorError(InputError, ValueError):
    """The executor cannot be set up (bad worker count, Dask missing, scheduler unreachable);
    the message is one line for the command line (exit 2)."""


@dataclass(frozen=True)
class JobResult:
    """One job's outcome: ``value`` when ``ok``, else ``error`` (``"Type: message"``)."""

    index: int
    value: Any = None
    error: str | None = None

    @property
    def ok(self) -> bool:
        return self.error is None


@dataclass(frozen=True)
class Context:
    """A picklable recipe ``factory(*args)`` for what every job of a batch shares; built
    once per worker (and once in this process for one worker).

    Examples
    --------
    >>> ctx = Context(dict, ([("a", 1)],))
    >>> ctx.build()
    {'a': 1}
    """

    factory: Callable[..., Any]
    args: tuple = ()
    token: str = field(default_factory=lambda: f"{os.getpid()}-{next(_TOKENS)}")

    def build(self) -> Any:
        return self.factory(*self.args)

    @classmethod
    def of(cls, value: Any) -> Context:
        """A context that is ``value`` itself (picklable), sent once per worker.

        Examples
        --------
        >>> Context.of([1, 2]).build()
        [1, 2]
        """
        return cls(_same, (value,))

    @classmethod
    def prebuilt(cls, value: Any, factory: Callable[..., Any], *args: Any) -> Context:
        """A context whose value in this process is ``value`` (already built, used when the
        jobs run here) and in a worker ``factory(*args)`` — for values that do not pickle
        (OpenCV detectors).

        Examples
        --------
        >>> ctx = Context.prebuilt([1], list, (1,))
        >>> _context_value(ctx)
        [1]
        """
        ctx = cls(factory, args)
        with _BUILT_LOCK:
            _BUILT[ctx.token] = value
        return ctx


def _same(value: Any) -> Any:
    return value


# -- what runs in the worker ----------------------------------------------------------------
_BUILT: dict[str, Any] = {}
_BUILT_LOCK = threading.Lock()


def _context_value(ctx: Context | None) -> Any:
    if ctx is None:
        return None
    with _BUILT_LOCK:  # threads of one Dask worker share the cache
        if ctx.token not in _BUILT:
            if len(_BUILT) > 8:  # a long-lived Dask worker sees many batches
                _BUILT.pop(next(iter(_BUILT)))
            _BUILT[ctx.token] = ctx.build()
        return _BUILT[ctx.token]


def _error_text(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def run_job(index: int, fn: Callable[..., Any], args: tuple, ctx: Context | None,
            seed: np.random.SeedSequence | None) -> JobResult:
    """Run one job where it lands: ``fn([context,] *args[, seed=seed])`` -> :class:`JobResult`."""
    try:
        call_args = args if ctx is None else (_context_value(ctx), *args)
        value = fn(*call_args) if seed is None else fn(*call_args, seed=seed)
    except Exception as exc:  # a job's failure is its result, as a failed image is
        return JobResult(index, error=_error_text(exc))
    return JobResult(index, value=value)


def warm_job(ctx: Context | None) -> None:
    """A warm-up job (:meth:`Executor.warm`): build the context where it lands."""
    _context_value(ctx)


def one_thread_opencv() -> None:
    """A worker's set-up: two OpenCV thread pools per core only slow the renders down."""
    import cv2  # a dependency; imported here, in the worker, not by seeprobe.execute

    cv2.setNumThreads(1)


def job_seeds(seed: np.random.SeedSequence | int | None, n: int
              ) -> list[np.random.SeedSequence | None]:
    """One seed sequence per job: the ``i``-th child of a root (an int or a SeedSequence,
    spawned afresh so the children do not depend on earlier spawns).

    Examples
    --------
    >>> a = job_seeds(7, 3); b = job_seeds(7, 5)
    >>> [s.generate_state(1)[0] for s in a] == [s.generate_state(1)[0] for s in b[:3]]
    True
    """
    if seed is None:
        return [None] * n
    if isinstance(seed, (int, np.integer)):
        seed = np.random.SeedSequence(int(seed))
    key = tuple(seed.spawn_key)
    return [np.random.SeedSequence(seed.entropy, spawn_key=(*key, i), pool_size=seed.pool_size)
            for i in range(n)]


@dataclass(frozen=True)
class Handle:
    """A submitted job: ``result()`` waits for its :class:`JobResult`, ``cancel()`` drops
    it if it has not started; ``future`` is the backend's own (concurrent.futures or
    distributed), for waiting on many."""

    result: Callable[[], JobResult]
    cancel: Callable[[], Any]
    future: Any = None


class Executor(ABC):
    """What every backend offers: :meth:`submit` one job, :meth:`map` a batch in input order."""

    backend = "abstract"
    workers = 1

    @abstractmethod
    def submit(self, fn: Callable[..., Any], *args: Any, context: Context | None = None,
               seed: np.random.SeedSequence | None = None, index: int = 0) -> Handle:
        """Start one job; its result through the returned handle."""

    def _wait_each(self, handles: list[Handle]) -> Iterable[JobResult]:
        """Results as they arrive (any order); the local pool and Dask override it."""
        for h in handles:
            yield h.result()

    def map(self, fn: Callable[..., Any], jobs: Iterable[tuple], *,
            context: Context | None = None,
            seed: np.random.SeedSequence | int | None = None,
            progress: Callable[[JobResult], None] | None = None) -> list[JobResult]:
        """Run ``fn`` on every tuple of ``jobs``; results in input order.

        ``progress(result)`` is called in this process as each result arrives (any order).
        On Ctrl-C the pending jobs are cancelled, the backend is closed and the
        ``KeyboardInterrupt`` propagates.
        """
        jobs = [tuple(j) for j in jobs]
        seeds = job_seeds(seed, len(jobs))
        handles: list[Handle] = []
        out: list[JobResult | None] = [None] * len(jobs)
        try:
            handles = [self.submit(fn, *args, context=context, seed=s, index=i)
                       for i, (args, s) in enumerate(zip(jobs, seeds, strict=True))]
            for r in self._wait_each(handles):
                out[r.index] = r
                if progress is not None:
                    progress(r)
        except KeyboardInterrupt:
            for h in handles:
                h.cancel()
            self.close(cancel=True)
            raise
        return out  # type: ignore[return-value]

    def warm(self, context: Context | None = None) -> None:  # noqa: B027 - in-process: nothing
        """Get the workers ready for jobs with ``context`` (started, the context built) in
        the background, so their start-up overlaps what this process does before the first
        job; returns at once."""

    def close(self, cancel: bool = False) -> None:  # noqa: B027 - in-process: nothing to release
        """Release the workers (``cancel``: drop what is pending, do not wait)."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(cancel=exc_type is not None)


class InlineExecutor(Executor):
    """One worker: every job runs here, when submitted (no pool, no pickling)."""

    backend = "inline"

    def submit(self, fn, *args, context=None, seed=None, index=0) -> Handle:
        r = run_job(index, fn, args, context, seed)
        return Handle(lambda: r, lambda: None)


def default_workers() -> int:
    """The CPU count this process may use (affinity-aware)."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except (AttributeError, OSError):
        return max(os.cpu_count() or 1, 1)


def make_executor(workers: int | None = None, scheduler: str | None = None) -> Executor:
    """The executor the options ask for.

    ``scheduler`` (else ``$SEEPROBE_SCHEDULER``) ``tcp://HOST:8786`` or ``"local:N"``
    (a LocalCluster of N worker processes here, for tests and benchmarks) selects Dask;
    otherwise ``workers`` local processes (default: the CPU count); one (or zero, the old
    "no pool") runs every job in this process.

    Raises
    ------
    ExecutorError
        ``--workers`` below 0, the Dask extra missing, or a scheduler that does not answer.
    """
    scheduler = scheduler or os.environ.get(SCHEDULER_ENV) or None
    if scheduler:
        from seeprobe.execute.dask import DaskExecutor

        return DaskExecutor(scheduler)
    if workers is None:
        workers = default_workers()
    if workers < 0:
        raise ExecutorError(f"--workers: must be >= 0 (got {workers})")
    if workers <= 1:
        return InlineExecutor()
    from seeprobe.execute.local import LocalExecutor

    return LocalExecutor(workers)


# -- the executor the current command asked for ---------------------------------------------
_CURRENT: contextvars.ContextVar[Executor | None] = contextvars.ContextVar(
    "seeprobe_executor", default=None)


@contextlib.contextmanager
def use_executor(executor: Executor) -> Iterator[Executor]:
    """Make ``executor`` the one :func:`current_or_new` returns inside the block (the
    command line's ``--workers``/``--scheduler`` for the code deep in a run); it stays open
    (the caller closes it)."""
    token = _CURRENT.set(executor)
    try:
        yield executor
    finally:
        _CURRENT.reset(token)


def current_or_new(workers: int | None = None) -> tuple[Executor, bool]:
    """``(executor, owned)``: the current executor (``owned`` false: leave it open), else a
    new local one of ``workers`` (default the CPU count) the caller closes."""
    executor = _CURRENT.get()
    if executor is not None:
        return executor, False
    return make_executor(workers), True
