"""``validate``, ``run``, ``runs``, ``export``: protocols in, stored runs out."""

from __future__ import annotations

import contextlib
import signal
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

from seeprobe import api
from seeprobe.cli.app import app
from seeprobe.cli.common import (
    Interrupted,
    RuntimeFault,
    UserError,
    emit_json,
    fmt,
    lazy_bar,
    stderr_console,
    table,
)
from seeprobe.cli.options import JsonOpt, SchedulerOpt, SeedOpt, SetOpt, StoreOpt, WorkersOpt
from seeprobe.conventions import DeviceFault


@app.command("validate")
def validate_cmd(protocols: Annotated[list[Path], typer.Argument(help="protocol YAML files")],
                 set_: SetOpt = None, json_: JsonOpt = False) -> None:
    """Check protocol files; every problem is printed as FILE:LINE: field.path: message."""
    problems: list[str] = []
    checked = []
    for path in protocols:
        try:
            loaded = api.load_protocol(path, set_ or [])
            checked.append({"protocol": str(path), "ok": True, "kind": loaded.kind,
                            "hash": loaded.hash, "steps": len(api.plan(loaded))})
        except api.ProtocolError as exc:
            problems.extend(exc.problems)
            checked.append({"protocol": str(path), "ok": False, "problems": exc.problems})
    if json_:
        emit_json({"error": "; ".join(problems), "exit_code": 2, "protocols": checked}
                  if problems else checked)
    elif problems:
        for line in problems:
            stderr_console.print(line, markup=False, highlight=False, soft_wrap=True)
    else:
        for item in checked:
            typer.echo(f"{item['protocol']}: ok ({item['kind']}, {item['steps']} samples)")
    if problems:
        raise typer.Exit(2)


def _operator(loaded, yes: bool, bar: Progress):
    @contextlib.contextmanager
    def pause():  # the progress bar would redraw over the operator's prompt
        bar.stop()
        try:
            yield
        finally:
            bar.start()

    return api.operator_for(loaded, yes=yes, pause=pause)


@app.command("run")
def run_cmd(
    protocol: Annotated[Path, typer.Argument(help="protocol YAML file")],
    store: StoreOpt = None,
    seed: SeedOpt = None,
    set_: SetOpt = None,
    resume: Annotated[str | None, typer.Option(
        "--resume", metavar="RUN_ID", help="continue this run (whole id, unique prefix, or latest)")] = None,
    yes: Annotated[bool, typer.Option("--yes", help="read operator answers from stdin")] = False,
    images: Annotated[Path | None, typer.Option(
        "--images", metavar="DIR",
        help="when the run completes, write its camera frames to DIR (as export --images)")]
    = None,
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    json_: JsonOpt = False,
) -> None:
    """Run a protocol (simulated by default) and store every sample."""

    overrides = list(set_ or [])
    if images is not None and images.exists() and not images.is_dir():
        raise UserError(f"--images {images}: is a file, expected a folder")
    if seed is not None:
        if seed < 0:
            raise UserError(f"--seed: must be an integer >= 0, got {seed}")
        overrides.append(f"seed={seed}")
    loaded = api.load_protocol(protocol, overrides)
    db = api.open_store(store)
    if resume is not None:
        resume = api.check_resume(db, resume, loaded)
    with api.use_executor(workers, scheduler), _progress() as (bar, hook):
        runner = api.runner(loaded, db, operator=_operator(loaded, yes, bar), progress=hook)
        bar.update(bar.task_ids[0], total=len(runner.steps), description=loaded.name)
        with _sigterm_as_interrupt():
            try:
                outcome = runner.resume(resume) if resume else runner.start()
            except DeviceFault as exc:
                raise RuntimeFault(f"{exc} (nothing was recorded)") from None
            except KeyboardInterrupt:
                raise Interrupted("interrupted while connecting the devices (nothing was recorded)") from None
    if outcome.status == "interrupted":
        raise Interrupted(
            f"run {outcome.run_id} interrupted after {outcome.samples}/{outcome.planned} samples;"
            f" continue with: seeprobe run {protocol} --resume {outcome.run_id}"
        )
    if outcome.status == "failed":
        raise RuntimeFault(
            f"run {outcome.run_id} failed: {outcome.message} ({outcome.samples}/{outcome.planned}"
            f" samples kept; continue with --resume {outcome.run_id})"
        )
    if images is not None:
        _export_images(db, outcome.run_id, images, as_json=False)
    if json_:
        emit_json({**outcome.to_dict(), "seed": runner.seed, "overrides": list(loaded.overrides),
                   "measurement": loaded.model.measurement})  # type: ignore[attr-defined]
        return
    _print_summary(db, outcome.run_id)


@contextlib.contextmanager
def _progress():
    progress = Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                        TextColumn("{task.fields[step]}"), TimeRemainingColumn(),
                        console=stderr_console, transient=False)
    task = progress.add_task("run", total=None, step="")

    def hook(step, done: int, total: int) -> None:
        progress.update(task, completed=done, total=total, step=step.label)

    with progress:
        yield progress, hook


@contextlib.contextmanager
def _sigterm_as_interrupt():
    """SIGTERM ends a run like Ctrl-C: the run is marked interrupted and stays resumable."""

    def handler(signum, frame):
        raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not in the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _print_summary(db, run_id: str) -> None:
    """Per group: n, failed, mean and std of each value column."""
    summary = api.run_summary(db, run_id)
    console = Console(width=None if Console().is_terminal else 120)
    console.print(
        f"run [bold]{run_id}[/bold]: {summary['status']}, {summary['samples']} samples "
        f"({summary['failed']} failed), protocol {summary['protocol']} (seed {summary['seed']})"
    )
    cols = summary["value_columns"]
    if not cols:
        return
    if summary["groups"] is None:
        # too wide or too long for a terminal table: counts per condition, statistics in analyze
        grid = table("Samples per condition", "condition", "samples", "failed",
                     right=("samples", "failed"))
        for cond, n, failed in summary["conditions"]:
            grid.add_row(cond, str(n), str(failed))
        console.print(grid)
        _print_next(console, run_id)
        return
    grid = table("Summary (mean ± std of the samples; no outlier removal)", "group", "n",
                 "failed", *cols, right=("n", "failed", *cols), no_wrap=("group", *cols))
    for g in summary["groups"]:
        grid.add_row(g["group"], str(g["n"]), str(g["failed"]),
                     *(f"{fmt(mean, 2, 'f')} ± {fmt(std, 2, 'f')}" for mean, std in g["mean_std"]))
    console.print(grid)
    _print_next(console, run_id)


def _print_next(console: Console, run_id: str) -> None:
    """The next commands, one a line and never wrapped inside a command (copy-pastable)."""
    for i, line in enumerate((f"seeprobe analyze {run_id}",
                              f"seeprobe report {run_id}",
                              f"  (writes {api.default_report_path(run_id)}; -o FILE.pdf for another path)")):
        console.print(("next: " if i == 0 else "      ") + line, soft_wrap=True, highlight=False,
                      markup=False)


@app.command("runs")
def runs_cmd(
    store: StoreOpt = None,
    all_: Annotated[bool, typer.Option(
        "--all", help="also failed runs that hold no sample (hidden by default)")] = False,
    json_: JsonOpt = False,
) -> None:
    """List the runs in the store, oldest first (ids in full: copy one, or type a unique
    prefix, or latest)."""
    rows, path, hidden = api.list_runs(store, all_runs=all_)
    if json_:
        emit_json(rows)
        return
    console = Console()
    console.print(_runs_table(rows, console.width, title=f"Runs in {path}"))
    if hidden:
        stderr_console.print(f"{hidden} failed run(s) with no sample not shown (--all shows them)",
                             highlight=False)


#: ``runs`` columns after the id, most telling first; dropped from the end to fit the terminal.
_RUN_COLUMNS = (
    ("status", lambda r: f"{r['status']} (stale: resume it)" if r["stale"] else r["status"]),
    ("samples", lambda r: f"{r['samples']}/{r['planned_samples']}"),
    ("mode", lambda r: r["measurement"] or "—"),
    ("seed", lambda r: str(r["seed"])),
    ("started", lambda r: (r["started"] or "")[:16].replace("T", " ")),
    ("time", lambda r: _duration_text(r["duration_s"])),
    ("overrides", lambda r: " ".join(o for o in r["overrides"] if not o.startswith("seed=")) or "—"),
)


def _duration_text(seconds: float | None) -> str:
    """``12 s``, ``3 min``, ``1.5 h``, or ``—`` for a run that has not ended.

    Examples
    --------
    >>> _duration_text(12.3), _duration_text(200), _duration_text(5400), _duration_text(None)
    ('12 s', '3 min', '1.5 h', '—')
    """
    if seconds is None:
        return "—"
    if seconds < 100:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def _runs_table(rows: list[dict], width: int, title: str) -> Table:
    """The run id in full (never cut), then as many columns of :data:`_RUN_COLUMNS` as fit in
    ``width``; the last one shown (overrides) may wrap."""
    grid = Table(title=title, title_justify="left")
    id_width = max([len("run id")] + [len(r["run_id"]) for r in rows])
    grid.add_column("run id", no_wrap=True, min_width=id_width)
    used = id_width + 4  # borders and padding of the first column
    chosen = []
    for name, cell in _RUN_COLUMNS:
        cells = [cell(r) for r in rows]
        need = max([len(name)] + [len(c) for c in cells])
        if name == "overrides":
            need = min(need, max(12, width - used - 3))
        if used + need + 3 > width:
            continue  # a narrower later column may still fit
        grid.add_column(name, no_wrap=name != "overrides", overflow="fold")
        chosen.append(cells)
        used += need + 3
    for i, r in enumerate(rows):
        grid.add_row(r["run_id"], *(cells[i] for cells in chosen))
    return grid


def _export_images(db, run_id: str, folder: Path, as_json: bool) -> None:
    with lazy_bar(lambda _n: "rendering frames") as bar:
        doc = api.export_images(db, run_id, folder, progress=bar)
    stderr_console.print(f"wrote {doc['images']} images of {run_id} and their camera.yaml to {folder}",
                         highlight=False)
    stderr_console.print(f"next: {doc['next']}", highlight=False, soft_wrap=True, markup=False)
    if as_json:
        emit_json(doc)


@app.command("export")
def export_cmd(
    run_id: Annotated[str, typer.Argument(help="run id (whole, a unique prefix, or latest)")],
    store: StoreOpt = None,
    frames: Annotated[bool, typer.Option("--frames", help="one row per frame")] = False,
    truth: Annotated[bool, typer.Option("--truth", help="add the simulated ground truth")] = False,
    output: Annotated[Path | None, typer.Option("-o", "--output", metavar="TABLE.csv",
                                                help="CSV file (default stdout)")] = None,
    images: Annotated[Path | None, typer.Option(
        "--images", metavar="DIR",
        help="write the run's camera frames to DIR instead of the table: a DATA_DIR for "
             "calibrate-platform (five-axis) or map frames for track (simulated runs)")] = None,
    json_: JsonOpt = False,
) -> None:
    """Write a run's long measurement table as CSV (--json: as JSON records, or with -o what
    was written), or with --images its camera frames for the offline commands."""
    db = api.open_store(store, must_exist=True)
    run_id = db.resolve_run_id(run_id)
    if images is not None:
        _export_images(db, run_id, images, json_)
        if output is None:
            return
    table = api.export_table(db, run_id, frames=frames, truth=truth)
    if json_ and output is None:
        emit_json(api.table_records(table))
        return
    if output is None:
        typer.echo(table.to_csv(index=False), nl=False)
        return
    written = api.write_table(table, output)
    stderr_console.print(f"wrote {written['rows']} rows to {output}", highlight=False)
    if json_:  # with -o: what was written, like report --json
        emit_json({"run_id": run_id, **written})
