"""``seeprobe reproduce STUDY [--data DIR] [-o REPORT.pdf] [--json]``: re-derive and audit a
seed's published numbers (studies declared in ``analysis/STUDY.yaml``)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from seeprobe.cli.app import app
from seeprobe.cli.common import RuntimeFault, UserError, check_writable, emit_json, stderr_console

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


def _print_table(result) -> None:
    console = Console(stderr=False)
    table = Table(title=f"{result.study}: published against recomputed", show_lines=False)
    for col in ("id", "published", "recomputed", "verdict", "note"):
        table.add_column(col, overflow="fold")
    for r in result.rows:
        def fmt(v):
            return "—" if v is None else (f"{v:.6g}" if isinstance(v, float) else str(v))
        table.add_row(r.id, fmt(r.published), fmt(r.recomputed),
                      f"[{VERDICT_STYLE[r.verdict]}]{r.verdict}[/]", r.note or "")
    console.print(table)
    counts = ", ".join(f"{v} {k}" for k, v in result.counts().items())
    console.print(f"{len(result.rows)} rows: {counts}")


def _write_pdf(result, path: Path, data: Path | None) -> None:
    from seeprobe.report.build import build_reproduction_report

    rows = [{"id": r.id, "quantity": r.quantity, "published": r.published,
             "recomputed": r.recomputed, "difference": r.difference, "verdict": r.verdict,
             "note": r.note or ""} for r in result.rows]
    counts = result.counts()
    summary = (f"{len(rows)} published values audited: " +
               ", ".join(f"{v} {k}" for k, v in counts.items()) + ".")
    provenance = {"study": result.study, "analysis": f"analysis/{result.study}.yaml"}
    if data is not None:
        provenance["data"] = str(data)
    try:
        build_reproduction_report(path, study=result.study, rows=rows,
                                  figures=list(result.figures), provenance=provenance,
                                  title=result.title or None, summary=summary,
                                  notes=list(result.findings))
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
    json_: Annotated[bool, typer.Option("--json", help="one JSON document on stdout")] = False,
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
    stderr_console.print(f"reproducing {study} ...", highlight=False)
    try:
        result = reproduce(study, data_dir, figures=output is not None, **options)
    except (NxtDataError, SpecError) as exc:
        raise UserError(str(exc)) from None
    for finding in result.findings:
        stderr_console.print(f"- {finding}", highlight=False, soft_wrap=True)
    if output is not None:
        _write_pdf(result, output, data_dir)
        stderr_console.print(f"wrote {output}", highlight=False)
    if json_:
        emit_json(result)
    else:
        _print_table(result)
