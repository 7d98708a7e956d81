"""``validate``, ``run``, ``runs``, ``export``: protocols in, stored runs out."""

from __future__ import annotations

import contextlib
import math
import signal
from pathlib import Path
from typing import Annotated

import pandas as pd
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
    check_writable,
    emit_json,
    open_run_store,
    resolve_run,
    stderr_console,
)
from seeprobe.cli.options import (
    JsonOpt,
    SchedulerOpt,
    SeedOpt,
    SetOpt,
    StoreOpt,
    WorkersOpt,
    default_report_path,
    run_executor,
)
from seeprobe.conventions import DeviceFault
from seeprobe.protocol import LoadedProtocol, ProtocolError
from seeprobe.store import (
    RunNotFound,
    RunStore,
    default_store,
    frames_table,
    is_server_url,
    samples_table,
)


def open_store(target: str | None) -> RunStore:
    """The store named by ``--store``, ``$SEEPROBE_STORE`` or the default file."""
    return open_run_store(target)


def open_existing_store(target: str | None) -> RunStore:
    """Like :func:`open_store`, but a store file that does not exist yet is an error."""
    return open_run_store(target, must_exist=True)


def _protocol_errors(exc: ProtocolError) -> UserError:
    for line in exc.problems[:-1]:
        stderr_console.print(line, highlight=False, soft_wrap=True, markup=False)
    return UserError(exc.problems[-1] if len(exc.problems) == 1 else
                     f"{exc.problems[-1]}  ({len(exc.problems)} problems)")


@app.command("validate")
def validate_cmd(
    protocols: Annotated[list[Path], typer.Argument(help="protocol YAML files")],
    set_: SetOpt = None,
    json_: JsonOpt = False,
) -> None:
    """Check protocol files; every problem is printed as FILE:LINE: field.path: message."""
    problems: list[str] = []
    checked = []
    for path in protocols:
        try:
            loaded = api.load_protocol(path, set_ or [])
            checked.append({"protocol": str(path), "ok": True, "kind": loaded.kind,
                            "hash": loaded.hash, "steps": len(api.plan(loaded))})
        except ProtocolError as exc:
            problems.extend(exc.problems)
            checked.append({"protocol": str(path), "ok": False, "problems": exc.problems})
    if json_:
        if problems:
            emit_json({"error": "; ".join(problems), "exit_code": 2, "protocols": checked})
            raise typer.Exit(2)
        emit_json(checked)
        return
    if problems:
        out = Console(stderr=True, highlight=False, soft_wrap=True)
        for line in problems:
            out.print(line, markup=False)
        raise typer.Exit(2)
    for item in checked:
        typer.echo(f"{item['protocol']}: ok ({item['kind']}, {item['steps']} samples)")


def _operator(loaded: LoadedProtocol, yes: bool, bar: Progress | None = None):
    if loaded.model.device.driver != "manual":  # type: ignore[attr-defined]
        return None
    from seeprobe.devices.operator import make_operator

    @contextlib.contextmanager
    def pause():  # the progress bar would redraw over the operator's prompt
        if bar is not None:
            bar.stop()
        try:
            yield
        finally:
            if bar is not None:
                bar.start()

    return make_operator(yes=yes, pause=pause)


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
    try:
        loaded = api.load_protocol(protocol, overrides)
    except ProtocolError as exc:
        raise _protocol_errors(exc) from None
    db = open_store(store)
    if resume is not None:
        resume = resolve_run(db, resume)
        try:
            run = db.get_run(resume)
        except RunNotFound as exc:
            raise UserError(str(exc)) from None
        if run.protocol_hash != loaded.hash:
            raise UserError(
                f"run {resume} was made with another effective protocol (hash "
                f"{run.protocol_hash[:12]} != {loaded.hash[:12]}): resume with the same "
                "protocol file and --set overrides"
            )
        if run.status == "completed":
            raise UserError(f"run {resume} is already completed ({run.samples} samples)")
    with run_executor(workers, scheduler), _progress(enabled=True) as (bar, hook):
        try:
            runner = api.runner(loaded, db, operator=_operator(loaded, yes, bar), progress=hook)
        except ProtocolError as exc:
            raise _protocol_errors(exc) from None
        bar.update(bar.task_ids[0], total=len(runner.steps), description=loaded.name)
        with _sigterm_as_interrupt():
            try:
                outcome = runner.resume(resume) if resume else runner.start()
            except api.ResumeMismatch as exc:
                raise UserError(str(exc)) from None
            except ProtocolError as exc:
                raise _protocol_errors(exc) from None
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
def _progress(enabled: bool):
    progress = Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[step]}"),
        TimeRemainingColumn(),
        console=stderr_console,
        disable=not enabled,
        transient=False,
    )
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


def _fmt(value: float, digits: int = 2) -> str:
    return "—" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.{digits}f}"


def _print_summary(db: RunStore, run_id: str) -> None:
    """Per group: n, failed, mean and std of each value column."""
    run = db.get_run(run_id)
    table = samples_table(db, run_id)
    console = Console(width=None if Console().is_terminal else 120)
    console.print(
        f"run [bold]{run_id}[/bold]: {run.status}, {run.samples} samples "
        f"({run.failed} failed), protocol {run.protocol_name} (seed {run.seed})"
    )
    value_cols = [c for c in table.columns[5:] if not c.startswith(("nominal_", "true_", "u_", "us_"))]
    if table.empty or not value_cols:
        return
    if len(value_cols) > 6 or table.groupby(["condition", "sample"]).ngroups > 40:
        # too wide or too long for a terminal table: counts per condition, statistics in analyze
        grid = Table(title="Samples per condition")
        for col in ("condition", "samples", "failed"):
            grid.add_column(col, justify="left" if col == "condition" else "right")
        for cond, rows in table.groupby("condition", sort=False):
            grid.add_row(str(cond), str(len(rows)), str(int((rows["status"] != "ok").sum())))
        console.print(grid)
        _print_next(console, run_id)
        return
    multi = table.groupby("condition")["sample"].nunique().max() > 1
    grid = Table(title="Summary (mean ± std of the samples; no outlier removal)")
    grid.add_column("group", no_wrap=True)
    grid.add_column("n", justify="right")
    grid.add_column("failed", justify="right")
    for col in value_cols:
        grid.add_column(col, justify="right", no_wrap=True)
    for (cond, sample), rows in table.groupby(["condition", "sample"], sort=False):
        ok = rows[rows["status"] == "ok"]
        cells = []
        for col in value_cols:
            if col.endswith("_deg"):
                from scipy.stats import circmean, circstd

                vals = ok[col].dropna()
                mean = circmean(vals, high=180, low=-180) if len(vals) else math.nan
                std = circstd(vals, high=180, low=-180) if len(vals) > 1 else math.nan
            else:
                mean, std = ok[col].mean(), ok[col].std(ddof=1)
            cells.append(f"{_fmt(mean)} ± {_fmt(std)}")
        group = f"{cond}/{sample}" if multi else str(cond)
        grid.add_row(group, str(len(ok)), str(len(rows) - len(ok)), *cells)
    console.print(grid)
    _print_next(console, run_id)


def _print_next(console: Console, run_id: str) -> None:
    """The next commands, one a line and never wrapped inside a command (copy-pastable)."""
    for i, line in enumerate((f"seeprobe analyze {run_id}",
                              f"seeprobe report {run_id}",
                              f"  (writes {default_report_path(run_id)}; -o FILE.pdf for another path)")):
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
    from seeprobe.store import is_listed, run_listing

    target = store or default_store()
    if not is_server_url(target) and not Path(target).exists():
        runs, path = [], target  # no store file yet: no runs
    else:
        with open_store(target) as db:
            runs, path = db.list_runs(), db.location
    hidden = 0 if all_ else sum(not is_listed(r) for r in runs)
    runs = [r for r in runs if all_ or is_listed(r)]
    rows = [run_listing(r) for r in runs]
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


def _export_images(db: RunStore, run_id: str, folder: Path, as_json: bool) -> None:
    from seeprobe.api import ExportImagesError, export_images

    if folder.exists() and not folder.is_dir():
        raise UserError(f"--images {folder}: is a file, expected a folder")
    with _bar_for("rendering frames") as say:
        try:
            doc = export_images(db, run_id, folder, progress=say)
        except ExportImagesError as exc:
            raise UserError(str(exc)) from None
        except OSError as exc:
            raise RuntimeFault(f"{folder}: cannot be written ({exc.strerror or exc})") from None
    stderr_console.print(f"wrote {doc['images']} images of {run_id} and their camera.yaml to {folder}",
                         highlight=False)
    stderr_console.print(f"next: {doc['next']}", highlight=False, soft_wrap=True, markup=False)
    if as_json:
        emit_json(doc)


@contextlib.contextmanager
def _bar_for(description: str):
    """``say(i, n, name)`` updates a progress bar on stderr."""
    from seeprobe.cli.common import progress_bar

    state: dict = {}
    with contextlib.ExitStack() as stack:
        def say(i: int, n: int, name: str) -> None:
            if "advance" not in state:
                state["advance"] = stack.enter_context(progress_bar(description, n))
            state["advance"]()

        yield say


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
    db = open_existing_store(store)
    run_id = resolve_run(db, run_id)
    if images is not None:
        _export_images(db, run_id, images, json_)
        if output is None:
            return
    try:
        table: pd.DataFrame = frames_table(db, run_id) if frames else samples_table(db, run_id, truth=truth)
    except RunNotFound as exc:
        raise UserError(str(exc)) from None
    if json_ and output is None:
        emit_json(table.astype(object).where(table.notna(), None).to_dict(orient="records"))
        return
    if output is None:
        typer.echo(table.to_csv(index=False), nl=False)
        return
    check_writable(output)
    tmp = output.with_name(f".{output.name}.tmp")  # a failed write keeps the old file
    try:
        table.to_csv(tmp, index=False)
        tmp.replace(output)
    except OSError as exc:  # checked writable above: a disk that filled up
        raise RuntimeFault(f"{output}: cannot be written ({exc.strerror or exc})") from None
    finally:
        tmp.unlink(missing_ok=True)
    stderr_console.print(f"wrote {len(table)} rows to {output}", highlight=False)
    if json_:  # with -o: what was written, like report --json
        emit_json({"run_id": run_id, "path": str(output), "rows": len(table),
                   "columns": list(table.columns)})
