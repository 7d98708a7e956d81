"""What a listing shows of a run (``seeprobe runs``), the same for every backend.

Run ids resolve (``latest``, unique prefixes) in :meth:`seeprobe.store.db.RunStore.resolve_run_id`.
"""

from __future__ import annotations

from typing import Any

from seeprobe.store.db import RunRecord, _seconds_between


def is_listed(run: RunRecord) -> bool:
    """False for a failed run that holds no sample (a device that never answered): ``runs``
    hides it unless ``--all``, and ``latest`` skips it. The store keeps it (append-only).

    Examples
    --------
    >>> r = RunRecord("a", "p", "t", "k", "failed", "", "", 0, 3, {}, "2026-01-01", None)
    >>> is_listed(r)
    False
    """
    return not (run.status == "failed" and run.samples == 0)


def duration_s(run: RunRecord) -> float | None:
    """Seconds from start to end of a run (``None`` while it runs or if a time is unreadable).

    Examples
    --------
    >>> r = RunRecord("a", "p", "t", "k", "completed", "", "", 0, 1, {},
    ...               "2026-01-01T00:00:00.000+00:00", "2026-01-01T00:01:30.500+00:00")
    >>> duration_s(r)
    90.5
    """
    if not run.ended:
        return None
    try:
        return _seconds_between(run.started, run.ended)
    except ValueError:
        return None


def run_listing(run: RunRecord) -> dict[str, Any]:
    """What ``runs --json`` shows of a run: identity, status, counts, measurement mode, seed,
    overrides, start, end and duration."""
    return {"run_id": run.run_id, "protocol": run.protocol_name, "title": run.title,
            "kind": run.kind, "status": run.status, "stale": run.is_stale(), "samples": run.samples,
            "failed": run.failed, "planned_samples": run.planned_samples,
            "measurement": run.provenance.measurement, "seed": run.seed,
            "overrides": list(run.provenance.overrides), "started": run.started, "ended": run.ended,
            "last_activity": run.last_activity, "duration_s": duration_s(run)}
