"""``seeprobe reproduce STUDY [--data DIR] [-o REPORT.pdf] [--json]``: re-derive and audit a
seed's published numbers (studies declared in ``analysis/STUDY.yaml``)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from seeprobe import api
from seeprobe.cli.app import app
from seeprobe.cli.common import emit_json, fmt, make_progress, say, warn
from seeprobe.cli.options import JsonOpt, SchedulerOpt, SetOpt, WorkersOpt

VERDICT_STYLE = {"reproduced": "green", "differs": "yellow", "not recomputable": "cyan",
                 "inconsistent": "red"}


def _print_table(result) -> None:
    """Every audited row (``--verbose``)."""
    console = Console()
    table = Table(title=f"{result.study}: published against recomputed")
    for col in ("id", "published", "recomputed", "verdict", "note"):
        table.add_column(col, overflow="fold")
    for r in result.rows:
        table.add_row(r.id, fmt(r.published, 6), fmt(r.recomputed, 6),
                      f"[{VERDICT_STYLE[r.verdict]}]{r.verdict}[/]", r.note or "")
    console.print(table)


def _print_summary(result, runs, output: Path | None) -> None:
    """The verdicts per section and the findings; the rows are in --verbose, --json, the PDF."""
    console = Console()
    counts = ", ".join(f"{v} {k}" for k, v in result.counts().items() if v)
    console.print(f"[bold]{result.title or result.study}[/bold]", highlight=False)
    console.print(f"{len(result.rows)} published values audited: {counts}", highlight=False)
    table = Table(title="verdicts per section", title_justify="left")
    table.add_column("section", overflow="fold")
    for verdict in VERDICT_STYLE:
        table.add_column(verdict, justify="right", style=VERDICT_STYLE[verdict])
    for heading, rows in api.reproduction_sections(result):
        n = {v: sum(r["verdict"] == v for r in rows) for v in VERDICT_STYLE}
        table.add_row(heading, *(str(n[v]) if n[v] else "·" for v in VERDICT_STYLE))
    console.print(table)
    if result.findings:
        console.print("[bold]findings[/bold]")
        for finding in result.findings:
            console.print(f"- {finding}", highlight=False, markup=False)
    for run in runs:
        console.print(f"simulated run {run['run_id']} (seed {run['seed']}, {run['planned']} "
                      f"samples)", highlight=False)
    more = "--verbose for every row, --json for the document"
    console.print(more + ("" if output else ", -o REPORT.pdf for the report"), highlight=False)


@app.command("reproduce")
def reproduce_cmd(
    study: Annotated[str, typer.Argument(help="see-nxt | see-youbot | five-axis")],
    data: Annotated[Path | None, typer.Option(
        "--data", help=f"data folder (see-nxt; default ${api.NXT_DATA_ENV})")] = None,
    output: Annotated[Path | None, typer.Option("-o", "--output",
                                                help="write the PDF report here")] = None,
    set_: SetOpt = None,
    verbose: Annotated[bool, typer.Option(
        "--verbose", "-v", help="print every audited row, not only the summary")] = False,
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    json_: JsonOpt = False,
) -> None:
    """Re-derive a seed's published numbers and audit each: reproduced, differs, not
    recomputable or inconsistent (with the reason)."""
    bar = make_progress()
    tasks: list = []

    def on_run(run: dict) -> None:
        tasks.append(bar.add_task(f"simulating {run['protocol']}", total=run["planned"]))

    def on_step(done: int, total: int) -> None:
        if tasks:
            bar.update(tasks[-1], completed=done, total=total)

    with bar, api.use_executor(workers, scheduler):  # the simulated runs' frames
        done = api.reproduce(study, data, overrides=set_ or (), output=output, on_run=on_run,
                             on_step=on_step, warn=warn, say=say)
    if output is not None:
        say(f"wrote {output}")
    if json_:
        emit_json(done.to_dict())
    else:
        _print_summary(done.result, done.runs, output)
        if verbose:
            _print_table(done.result)
