"""Options several commands share, defined once so their names, help and defaults cannot drift.

Importing this module costs nothing beyond typer: the metric names come from
:mod:`seeprobe.conventions.analysis`, which imports no statistics.
"""

from __future__ import annotations

import contextlib
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, Any

import typer

from seeprobe.conventions.analysis import ALL_METRICS, DEFAULT_POLICY

#: Where ``report`` writes when ``-o`` is not given (relative to the current folder).
REPORTS_FOLDER = Path("reports")



def default_report_path(source: str) -> Path:
    """Where ``report SOURCE`` writes without ``-o``: ``reports/<run id or table stem>.pdf``.

    Examples
    --------
    >>> default_report_path("nxt-arcs-20260101T000000-ab12").as_posix()
    'reports/nxt-arcs-20260101T000000-ab12.pdf'
    >>> default_report_path("data/table 1.csv").as_posix()
    'reports/table_1.pdf'
    """
    stem = Path(source).stem if Path(source).suffix.lower() in (".csv", ".tsv", ".txt", ".dat") \
        or Path(source).is_file() else source
    return REPORTS_FOLDER / (re.sub(r"[^A-Za-z0-9._-]+", "_", stem) + ".pdf")


StoreOpt = Annotated[
    str | None,
    typer.Option("--store", metavar="DB",
                 help="run store: an SQLite file or a postgresql:// URL (default "
                      "$SEEPROBE_STORE, else ./seeprobe-runs.sqlite in the current folder)"),
]
JsonOpt = Annotated[bool, typer.Option("--json", help="print one JSON document on stdout")]
SetOpt = Annotated[
    list[str] | None,
    typer.Option("--set", metavar="KEY=VALUE",
                 help="override a protocol field by its dotted path (repeatable)"),
]
SeedOpt = Annotated[int | None, typer.Option("--seed", help="override the protocol's seed")]
MetricOpt = Annotated[
    list[str] | None,
    typer.Option("--metric", metavar="NAME",
                 help=f"metric to compute (repeatable): {', '.join(ALL_METRICS)}; default all "
                      "that apply"),
]
OutliersOpt = Annotated[
    str | None,
    typer.Option("--outliers", metavar="POLICY",
                 help="none | chebyshev:P1,P2 | chebyshev-unimodal:P1,P2 | mahalanobis:ALPHA "
                      f"(default: the protocol's, else {DEFAULT_POLICY})"),
]
AlphaOpt = Annotated[
    float | None,
    typer.Option("--alpha", help="significance level (default: the protocol's, else 0.05)"),
]
PairsOpt = Annotated[
    str | None,
    typer.Option("--pairs", metavar="PAIRS",
                 help="Welch pairs: all (every pair of conditions) | same-nominal (only "
                      "conditions with the same commanded pose); default: the protocol's, "
                      "else same-nominal"),
]
StrictOpt = Annotated[
    bool,
    typer.Option("--strict", help="exit 1 if any image fails (default: only if none succeeds)"),
]
WorkersOpt = Annotated[
    int | None,
    typer.Option("--workers", metavar="N",
                 help="image worker processes (default: the CPU count, in this process for fewer "
                      "than 8 images; 1: in this process)"),
]
SchedulerOpt = Annotated[
    str | None,
    typer.Option("--scheduler", metavar="URL",
                 help="run the per-image work on a Dask cluster, tcp://HOST:8786 (default "
                      "$SEEPROBE_SCHEDULER; needs seeprobe[dask])"),
]


#: Below this many images the default (no ``--workers``) runs in this process: starting
#: the worker processes (imports, detectors) costs more than a few images take.
POOL_MIN_IMAGES = 8


def open_executor(workers: int | None, scheduler: str | None, n_images: int | None = None):
    """The executor ``--workers``/``--scheduler`` ask for; bad values exit 2 in one line."""
    import os

    from seeprobe.cli.common import UserError
    from seeprobe.execute import SCHEDULER_ENV, ExecutorError, make_executor

    if (workers is None and n_images is not None and n_images < POOL_MIN_IMAGES
            and not (scheduler or os.environ.get(SCHEDULER_ENV))):
        workers = 1
    try:
        return make_executor(workers, scheduler)
    except ExecutorError as exc:
        raise UserError(str(exc)) from None


@contextlib.contextmanager
def run_executor(workers: int | None, scheduler: str | None) -> Iterator[Any]:
    """The executor of a run's rendered frames when ``--workers``/``--scheduler`` ask for
    one, made current (:func:`seeprobe.execute.use_executor`) for the code deep in the run;
    else ``None`` and each kind's default (the CPU count, a five-axis protocol's
    ``optics.workers``)."""
    import os

    from seeprobe.execute import SCHEDULER_ENV, use_executor

    if workers is None and not (scheduler or os.environ.get(SCHEDULER_ENV)):
        yield None
        return
    with open_executor(workers, scheduler) as executor, use_executor(executor):
        yield executor


def map_images(executor, fn, jobs: list[tuple], names: list, *, context=None,
               error_of=None) -> list:
    """``executor.map`` over one job per image with the ``[i/n] IMAGE: ok|reason`` progress
    line as each result arrives (``error_of(value)``: the reason an ok job's value failed);
    results in input order (:class:`seeprobe.execute.JobResult`)."""
    from seeprobe.cli.common import image_progress

    done = [0]

    def progress(r) -> None:
        done[0] += 1
        reason = r.error if not r.ok else (error_of(r.value) if error_of else None)
        image_progress(done[0], len(jobs), names[r.index], reason)

    return executor.map(fn, jobs, context=context, progress=progress)
