"""Options several commands share, defined once so their names, help and defaults cannot drift.

Importing this module costs nothing beyond typer: the metric names come from
:mod:`seeprobe.conventions.analysis`, which imports no statistics.
"""

from __future__ import annotations

from typing import Annotated

import typer

from seeprobe.conventions.analysis import ALL_METRICS, DEFAULT_POLICY, POLICY_FORMS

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
                      "$SEEPROBE_SCHEDULER; needs seeprobe\\[dask])"),
]
