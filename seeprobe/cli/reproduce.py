"""``seeprobe reproduce STUDY [--data DIR] [-o REPORT.pdf] [--json]``: re-derive and audit a
seed's published numbers (studies declared in ``analysis/STUDY.yaml``)."""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from seeprobe.cli.app import app
from seeprobe.cli.common import RuntimeFault, UserError, check_writable, emit_json, stderr_console
from seeprobe.cli.options import JsonOpt, SchedulerOpt, WorkersOpt, run_executor

NXT_DATA_ENV = "SEEPROBE_NXT_DATA"
VERDICT_STYLE = {"reproduced": "green", "differs": "yellow", "not recomputable": "cyan",
                 "inconsistent": "red"}


def _data_dir(study: str, data: Path | None) -> Path | None:
    from seeprobe.reproduce import STUDIES
    from seeprobe.reproduce.nxt_sheet import EXPECTED_FILES

    if not STUDIES[study]:
        return None
    if data is None:
        env = os.environ.get(NXT_DATA_ENV)
        if not env:
            raise UserError(f"reproduce {study}: pass --data DIR (or set ${NXT_DATA_ENV}), the"
                            f" folder with {', '.join(EXPECTED_FILES)} -- the authors publish"
                            " them at https://github.com/njanirudh/SEE-Project")
        data = Path(env)
    return data


def _fmt(v):
    return "—" if v is None else (f"{v:.6g}" if isinstance(v, float) else str(v))


def _print_table(result) -> None:
    """Every audited row (``--verbose``)."""
    console = Console(stderr=False)
    table = Table(title=f"{result.study}: published against recomputed", show_lines=False)
    for col in ("id", "published", "recomputed", "verdict", "note"):
        table.add_column(col, overflow="fold")
    for r in result.rows:
        table.add_row(r.id, _fmt(r.published), _fmt(r.recomputed),
                      f"[{VERDICT_STYLE[r.verdict]}]{r.verdict}[/]", r.note or "")
    console.print(table)


def _print_summary(result, runs: list[dict], output: Path | None) -> None:
    """The verdicts per section and the findings; the rows are in --verbose, --json, the PDF."""
    console = Console(stderr=False)
    counts = ", ".join(f"{v} {k}" for k, v in result.counts().items() if v)
    console.print(f"[bold]{result.title or result.study}[/bold]", highlight=False)
    console.print(f"{len(result.rows)} published values audited: {counts}", highlight=False)
    table = Table(title="verdicts per section", title_justify="left")
    table.add_column("section", overflow="fold")
    for verdict in VERDICT_STYLE:
        table.add_column(verdict, justify="right", style=VERDICT_STYLE[verdict])
    for heading, rows in pdf_sections(result):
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


#: id prefix -> section heading of the PDF
SECTION_HEADINGS = {
    "runs": "The protocol: runs per trajectory",
    "table2": "Table 2: observed parameters",
    "explain": "What the data shows",
    "sign": "Sign conventions",
    "icc": "Section 2.4.1: the true pose from the ICC",
    "fig16": "Fig. 16: right arc, true against achieved",
    "fig17": "Fig. 17: left arc, true against achieved",
    "fig18": "Fig. 18: straight, true against achieved",
    "chi2": "Section 2.4: chi-squared values",
    "welch": "Figs. 37-39: Welch tables (statcheck) and decisions",
    "precision": "Tables 6-8: precision = 1/sigma",
    "accuracy": "Tables 3-5: accuracy",
    "table9": "Table 9: one frame against the mean of 50",
    "sim": "Simulated arm: Table 9 done right",
    "position": "Position error on the validation circle (simulated platform)",
    "orientation": "Orientation error on the validation circle (simulated platform)",
    "reduction": "Reductions of the mean errors",
    "conclusion": "The paper's conclusions",
    "single_axis": "Single-axis distance checks (simulated platform)",
}


def _cell(v):
    if isinstance(v, float):
        return f"{v:.6g}"
    return v


def pdf_sections(result) -> list[tuple[str, list[dict]]]:
    """The rows grouped by their id prefix, in order, as (heading, rows) for the PDF."""
    groups: dict[str, list[dict]] = {}
    for r in result.rows:
        key = r.id.split(".", 1)[0]
        groups.setdefault(key, []).append({
            "quantity (id)": f"{r.quantity} [{r.id}]", "published": _cell(r.published),
            "recomputed": _cell(r.recomputed), "verdict": r.verdict, "note": r.note or ""})
    return [(SECTION_HEADINGS.get(k, k), rows) for k, rows in groups.items()]


def _data_origin(study: str, data: Path | None) -> str:
    """Page 1 of a reproduction: real published data, or a simulated rig."""
    if study == "see-nxt":
        return ("real measurements: the NXT study's published marker files"
                + (f" ({data})" if data else ""))
    return ("the study's printed numbers, audited against each other, and runs of its "
            "protocol on a simulated rig / synthetic camera (the study published no raw data)")


def _write_pdf(result, path: Path, data: Path | None) -> None:
    from seeprobe.report.build import build_reproduction_report

    counts = result.counts()
    summary = (f"{len(result.rows)} published values audited: "
               + ", ".join(f"{v} {k}" for k, v in counts.items())
               + ". 'reproduced': within the tolerance declared in analysis/"
               f"{result.study}.yaml; 'differs': outside it (the note says why); 'not"
               " recomputable': the data or method was not published; 'inconsistent': the"
               " document contradicts itself. The JSON (--json) also gives each difference.")
    provenance = {"study": result.study, "analysis": f"analysis/{result.study}.yaml",
                  **{k: str(v) for k, v in result.provenance.items()}}
    try:
        build_reproduction_report(path, study=result.study, rows=[],
                                  sections=pdf_sections(result),
                                  figures=list(result.figures), provenance=provenance,
                                  title=result.title or None, summary=summary,
                                  notes=list(result.findings),
                                  data_origin=_data_origin(result.study, data))
    except OSError as exc:
        raise RuntimeFault(f"{path}: cannot be written ({exc.strerror or exc})") from None


@app.command("reproduce")
def reproduce_cmd(
    study: Annotated[str, typer.Argument(help="see-nxt | see-youbot | five-axis")],
    data: Annotated[Path | None, typer.Option(
        "--data", help=f"data folder (see-nxt; default ${NXT_DATA_ENV})")] = None,
    output: Annotated[Path | None, typer.Option("-o", "--output",
                                                help="write the PDF report here")] = None,
    set_: Annotated[list[str] | None, typer.Option(
        "--set", help="KEY=VALUE override of the simulated run's protocol")] = None,
    verbose: Annotated[bool, typer.Option(
        "--verbose", "-v", help="print every audited row, not only the summary")] = False,
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    json_: JsonOpt = False,
) -> None:
    """Re-derive a seed's published numbers and audit each: reproduced, differs, not
    recomputable or inconsistent (with the reason)."""
    from seeprobe.reproduce import STUDIES, reproduce
    from seeprobe.reproduce.nxt_data import NxtDataError
    from seeprobe.reproduce.spec import SpecError

    if study not in STUDIES:
        raise UserError(f"unknown study {study!r} (known: {', '.join(STUDIES)})")
    data_dir = _data_dir(study, data)
    if data is not None and data_dir is None:
        stderr_console.print(f"[yellow]warning:[/yellow] {study} reads no data; --data ignored")
    if output is not None:
        check_writable(output)
    options = {}
    if set_ and study != "see-nxt":
        options["overrides"] = list(set_)
    elif set_:
        stderr_console.print(f"[yellow]warning:[/yellow] {study} runs no protocol; --set ignored")
    stderr_console.print(f"reproducing {study} ...", highlight=False)
    from seeprobe.protocol import ProtocolError

    runs: list[dict] = []
    try:
        with _run_progress(runs), run_executor(workers, scheduler):
            result = reproduce(study, data_dir, figures=output is not None, **options)
    except (NxtDataError, SpecError) as exc:
        raise UserError(str(exc)) from None
    except ProtocolError as exc:
        for line in exc.problems[:-1]:
            stderr_console.print(line, highlight=False, soft_wrap=True, markup=False)
        raise UserError(exc.problems[-1] if exc.problems else str(exc)) from None
    except RuntimeError as exc:  # a simulated run that did not complete
        raise RuntimeFault(str(exc)) from None
    if output is not None:
        _write_pdf(result, output, data_dir)
        stderr_console.print(f"wrote {output}", highlight=False)
    if json_:
        from seeprobe.api import package_versions

        doc = result.to_dict()
        doc["provenance"] = {**doc.get("provenance", {}),
                             "data": None if data_dir is None else str(data_dir),
                             "overrides": list(set_ or []), "versions": package_versions()}
        doc["simulated_runs"] = runs
        emit_json(doc)
    elif verbose:
        _print_summary(result, runs, output)
        _print_table(result)
    else:
        _print_summary(result, runs, output)


@contextlib.contextmanager
def _run_progress(runs: list[dict]):
    """A progress bar on stderr for each protocol the study runs; each run's id, protocol,
    seed and overrides are appended to ``runs`` (the temporary store goes, these stay)."""
    from seeprobe.api import RunObserver, observe_runs
    from seeprobe.cli.common import make_progress

    bar = make_progress()
    tasks: list = []

    def started(run_id, loaded, planned):
        runs.append({"run_id": run_id, "protocol": loaded.name, "seed": int(loaded.model.seed),
                     "overrides": list(loaded.overrides), "protocol_hash": loaded.hash,
                     "planned": planned})
        tasks.append(bar.add_task(f"simulating {loaded.name}", total=planned))

    def step(done, total):
        if tasks:
            bar.update(tasks[-1], completed=done, total=total)

    with bar, observe_runs(RunObserver(started=started, step=step)):
        yield
