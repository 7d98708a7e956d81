"""The local backend: a process pool on this machine (``--workers N``)."""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import signal
import threading
from collections.abc import Iterable
from typing import Any

from seeprobe.execute import Context, Executor, Handle, JobResult, one_thread_opencv, run_job, warm_job

#: Imported once by the fork server, before it forks the workers, with the modules of the
#: first jobs' function and context recipe (:func:`_job_modules`): each worker then starts
#: with OpenCV and the job's imports (scipy, the vision modules: 1.5-2.5 s on this 2-core
#: machine) in memory instead of importing them itself. The fork server skips a module
#: that fails to import.
PRELOAD = ("numpy", "cv2", "seeprobe.execute")


def _job_modules(fn: Any, context: Context | None) -> tuple[str, ...]:
    """The modules a job needs imported: its function's and its context factory's."""
    names = (getattr(fn, "__module__", None),
             getattr(getattr(context, "factory", None), "__module__", None))
    return tuple(n for n in names if n and n != "__main__")


def _init_worker() -> None:
    # Ctrl-C reaches the whole process group: the parent cancels and shuts the pool down,
    # the workers must not print a traceback each
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    one_thread_opencv()


class LocalExecutor(Executor):
    """``workers`` processes of a :class:`concurrent.futures.ProcessPoolExecutor`, started
    at :meth:`warm` or the first job and kept until :meth:`close`; jobs, arguments and
    contexts are pickled (as they would be for Dask), each worker builds a
    :class:`Context` once."""

    backend = "local"

    def __init__(self, workers: int) -> None:
        self.workers = int(workers)
        self._pool: cf.ProcessPoolExecutor | None = None
        self._futures: dict[int, cf.Future] = {}
        self._lock = threading.Lock()
        self._warming: threading.Thread | None = None

    def _get_pool(self, modules: tuple[str, ...] = ()) -> cf.ProcessPoolExecutor:
        with self._lock:
            if self._pool is None:
                # forkserver, not fork: a fork of this process after OpenCV started its
                # thread pool (or while rich's refresh thread holds a lock) hangs the child.
                # The fork server is one per process: the first pool's preload stays.
                context = multiprocessing.get_context("forkserver")
                context.set_forkserver_preload(list(dict.fromkeys(PRELOAD + modules)))
                self._pool = cf.ProcessPoolExecutor(self.workers, mp_context=context,
                                                    initializer=_init_worker)
            return self._pool

    def warm(self, context: Context | None = None) -> None:
        """Start the workers now, in the background (the fork server's imports and each
        worker's ``context`` build overlap what this process does until the first job);
        returns at once."""
        def start() -> None:
            try:
                pool = self._get_pool(_job_modules(None, context))
                for _ in range(self.workers):
                    pool.submit(warm_job, context)
            except RuntimeError:  # closed meanwhile: nothing to warm
                pass

        self._warming = threading.Thread(target=start, name="seeprobe-warm", daemon=True)
        self._warming.start()

    def submit(self, fn, *args, context=None, seed=None, index=0) -> Handle:
        fut = self._get_pool(_job_modules(fn, context)).submit(run_job, index, fn, args,
                                                               context, seed)
        self._futures[id(fut)] = fut

        def get() -> JobResult:
            try:
                return fut.result()
            except cf.process.BrokenProcessPool as exc:  # a worker died (killed, out of memory)
                return JobResult(index, error=f"worker lost: {exc}")
            finally:
                self._futures.pop(id(fut), None)

        return Handle(get, fut.cancel, fut)

    def _wait_each(self, handles: list[Handle]) -> Iterable[JobResult]:
        # results as they complete, for the progress callback; map restores the order
        pending = {h.future: h for h in handles}
        for fut in cf.as_completed(pending):
            yield pending[fut].result()

    def close(self, cancel: bool = False) -> None:
        if self._warming is not None:
            self._warming.join()
            self._warming = None
        with self._lock:
            pool, self._pool = self._pool, None
        if pool is None:
            return
        if cancel:
            for fut in list(self._futures.values()):
                fut.cancel()
            # the workers ignore SIGINT; end the ones still rendering instead of waiting
            for proc in list(getattr(pool, "_processes", {}).values()):
                proc.terminate()
        pool.shutdown(wait=True, cancel_futures=cancel)
        self._futures.clear()
