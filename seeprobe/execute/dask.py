"""The Dask backend: jobs on a ``dask.distributed`` cluster (``--scheduler tcp://HOST:8786``
or ``$SEEPROBE_SCHEDULER``; ``local:N`` starts a LocalCluster of N processes here).

Needs the optional extra: ``pip install 'seeprobe[dask]'``. The cluster's workers need
seeprobe importable (the same version) and, for jobs that read files, the same paths.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from typing import Any

from seeprobe.execute import (
    Executor,
    ExecutorError,
    Handle,
    JobResult,
    _error_text,
    one_thread_opencv,
    run_job,
    warm_job,
)

#: Dask settings of a ``local:N`` cluster (see :class:`DaskExecutor`).
LOCAL_CLUSTER_CONFIG = {"distributed.worker.profile.enabled": False,
                        "distributed.scheduler.worker-saturation": "inf",
                        "distributed.admin.system-monitor.gil.enabled": False}

EXTRA_HINT = "--scheduler: Dask is not installed (pip install 'seeprobe[dask]')"


def _distributed():
    try:
        import distributed
    except ImportError:
        raise ExecutorError(EXTRA_HINT) from None
    return distributed


class DaskExecutor(Executor):
    """Jobs on a Dask cluster; ``client`` to use one already connected (tests)."""

    backend = "dask"

    def __init__(self, scheduler: str | None = None, *, client: Any = None,
                 timeout_s: float = 10.0) -> None:
        distributed = _distributed()
        self._cluster = None
        self._own_client = client is None
        for name in ("distributed", "distributed.worker", "distributed.scheduler",
                     "distributed.nanny", "distributed.core"):
            logging.getLogger(name).setLevel(logging.ERROR)
        if client is None:
            if scheduler and scheduler.startswith("local:"):
                try:
                    n = int(scheduler.split(":", 1)[1])
                except ValueError:
                    raise ExecutorError(f"--scheduler: {scheduler!r}: expected local:N") from None
                import dask

                # a cluster of this machine's cores for image jobs of ~0.1-1 s each: no
                # statistical profiler sampling every worker's stack each 10 ms, and every
                # job sent to a worker at once (its next image waits there, as the local
                # pool's queued call does) instead of a scheduler round trip per job
                with dask.config.set(LOCAL_CLUSTER_CONFIG):
                    self._cluster = distributed.LocalCluster(
                        n_workers=n, threads_per_worker=1, processes=True,
                        dashboard_address=":0", silence_logs=logging.ERROR)
                address: Any = self._cluster
            else:
                address = scheduler
            try:
                client = distributed.Client(address, timeout=timeout_s)
            except (OSError, TimeoutError, ValueError) as exc:
                if self._cluster is not None:
                    self._cluster.close()
                raise ExecutorError(f"--scheduler: {scheduler}: cannot connect "
                                    f"({_error_text(exc)})") from None
            client.run(one_thread_opencv)
        self.client = client
        self._futures: dict[str, Any] = {}

    @property
    def workers(self) -> int:  # type: ignore[override]
        try:
            return max(sum(w.get("nthreads", 1) for w in
                           self.client.scheduler_info()["workers"].values()), 1)
        except Exception:  # a cluster gone away: the count is only for display
            return 1

    def submit(self, fn, *args, context=None, seed=None, index=0) -> Handle:
        fut = self.client.submit(run_job, index, fn, args, context, seed, pure=False)
        self._futures[fut.key] = fut

        def get() -> JobResult:
            try:
                return fut.result()
            except Exception as exc:  # lost worker, unpicklable arguments, cancelled
                return JobResult(index, error=_error_text(exc))
            finally:
                self._futures.pop(fut.key, None)

        return Handle(get, fut.cancel, fut)

    def warm(self, context=None) -> None:
        """One warm-up job per worker (each builds ``context`` before the real jobs)."""
        if context is None:
            return
        try:
            workers = list(self.client.scheduler_info()["workers"])
        except Exception:  # a cluster gone away: the jobs will say so
            return
        # kept: a released future's task is forgotten by the scheduler
        self._warming = [self.client.submit(warm_job, context, workers=[w], pure=False)
                         for w in workers]

    def _wait_each(self, handles: list[Handle]) -> Iterable[JobResult]:
        distributed = _distributed()
        pending = {h.future.key: h for h in handles}
        for fut in distributed.as_completed([h.future for h in handles]):
            yield pending[fut.key].result()

    def close(self, cancel: bool = False) -> None:
        client = getattr(self, "client", None)
        if client is None:
            return
        if cancel and self._futures:
            try:
                client.cancel(list(self._futures.values()))
            except Exception:  # the cluster may already be gone
                pass
        self._futures.clear()
        self._warming = []
        if self._own_client:
            client.close()
            if self._cluster is not None:
                self._cluster.close()
        self.client = None
