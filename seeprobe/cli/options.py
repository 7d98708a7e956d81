"""Options several commands share, defined once so their names, help and defaults cannot drift.

Importing this module costs nothing beyond typer: the metric names come from
:mod:`seeprobe.conventions.analysis`, which imports no statistics.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Annotated

import typer

from seeprobe.conventions.analysis import ALL_METRICS, DEFAULT_POLICY, POLICY_FORMS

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
SourceArg = Annotated[str, typer.Argument(
    metavar="RUN_ID|TABLE.csv",
    help="run id (whole, a unique prefix, or latest), a table file (CSV, ISO 230-2 .dat) or a "
         "raw NXT data folder")]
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
                 help=f"{' | '.join(POLICY_FORMS)} (default: the protocol's, else "
                      f"{DEFAULT_POLICY})"),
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
