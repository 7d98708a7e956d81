"""The Python entry point behind every command: the CLI, ``reproduce`` and the benchmarks
call these functions; the CLI only parses flags and prints what they return.

Bad input raises :class:`seeprobe.conventions.InputError` (the CLI's exit 2) with a
one-line message naming the file, line or field; a protocol problem raises
:class:`seeprobe.protocol.ProtocolError` with ``FILE:LINE: field: message`` lines.

Every result document (analysis, report, run outcome, exported images) names the protocol
kind it comes from under ``"protocol_kind"`` (``null`` for a table file or a raw data folder,
which have no protocol).
"""

from __future__ import annotations

import contextlib
import itertools
import re
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from seeprobe.conventions import InputError, RuntimeFault
from seeprobe.kinds import Kind, get_kind, kinds, schemas
from seeprobe.kinds.analysis import (
    AnalysisSettings,
    acceptance_of,
    add_conformity,
    analyze_table,
    protocol_doc,
    resolve_settings,
)
from seeprobe.kinds.export_images import ExportImagesError
from seeprobe.kinds.export_images import export_images as _export_images
from seeprobe.protocol import LoadedProtocol, ProtocolError, Step
from seeprobe.protocol import load_protocol as _load_protocol
from seeprobe.protocol import load_protocol_text as _load_protocol_text
from seeprobe.protocol.loader import locate_problems
from seeprobe.reproduce.pdf import pdf_sections as reproduction_sections  # (heading, rows)
from seeprobe.run import ResumeMismatch, Runner
from seeprobe.run.runner import RunObserver, check_same_protocol, observe_runs, package_versions
from seeprobe.store import (
    RunStore,
    StoreError,
    StoreUnavailable,
    open_store,  # bad input: StoreError; no server: StoreUnavailable (exit 1)
)

__all__ = [  # the entry points and the types and errors they raise or return
    "AnalysisSettings", "ExportImagesError", "Kind", "ProtocolError", "Reproduction",
    "ResumeMismatch", "RunObserver", "StoreError", "StoreUnavailable", "analyze",
    "analyze_run", "calibrate_camera", "calibrate_platform", "catalogue", "check_resume",
    "copy_runs", "default_report_path", "export_images", "export_table", "get_kind",
    "kinds", "list_devices", "list_runs", "load_camera", "load_priors", "load_protocol",
    "load_protocol_text", "observe_runs", "open_executor", "open_store", "operator_for",
    "package_versions", "plan", "pose", "predict_pose", "report", "reproduce",
    "reproduction_sections", "run_summary", "runner", "track", "use_executor", "write_report",
    "write_table",
]

#: file suffixes that name a table, so a missing one is "no such table file", not a run id
TABLE_SUFFIXES = (".csv", ".tsv", ".txt", ".dat")


@contextlib.contextmanager
def _bad_input(prefix: str = "") -> Iterator[None]:
    """A ``ValueError`` in the block is bad input: an :class:`InputError`, ``prefix`` + its text."""
    try:
        yield
    except ValueError as exc:
        raise InputError(f"{prefix}{exc}") from None


@contextlib.contextmanager
def _writing(path: Path) -> Iterator[None]:
    """An ``OSError`` in the block (``path`` was checked writable: a disk that filled up) is
    a :class:`RuntimeFault` naming ``path``."""
    try:
        yield
    except OSError as exc:
        raise RuntimeFault(f"{path}: cannot be written ({exc.strerror or exc})") from None


# -- what is installed ---------------------------------------------------------------------
def catalogue() -> list[dict[str, Any]]:
    """Every kind and driver with the package (and version) it comes from, kinds first.

    Kinds: ``{"name", "type": "kind", "package", "version", "title", ...}``; drivers:
    ``{"name", "type": "driver", "role": "device"|"camera", "package", "version", ...}``.
    A broken plugin is left out (one line on stderr names it).
    """
    from seeprobe.conventions.plugins import drivers

    out = [{"name": k.name, "type": "kind", **k.to_dict()}
           for k in sorted(kinds().values(), key=lambda k: (k.package != "seeprobe", k.name))]
    out += [d.to_dict() for d in sorted(drivers().values(),
                                        key=lambda d: (d.role, d.package != "seeprobe", d.name))]
    return out


# -- protocols and runs -------------------------------------------------------------------
def load_protocol(path: str | Path, overrides: Sequence[str] = ()) -> LoadedProtocol:
    """Read, override and validate a protocol file against its kind's schema."""
    return _load_protocol(path, tuple(overrides), schemas=schemas())


def load_protocol_text(text: str, *, file: str = "<string>", overrides: Sequence[str] = (),
                       path: Path | None = None) -> LoadedProtocol:
    """Validate protocol text (``file`` names it in the messages)."""
    return _load_protocol_text(text, file=file, overrides=tuple(overrides), path=path,
                               schemas=schemas())


def plan(loaded: LoadedProtocol) -> list[Step]:
    """The steps of the protocol's plan; what planning can check is checked here."""
    experiment = get_kind(loaded.kind).experiment_class()(loaded.model, loaded.base_dir)
    try:
        return experiment.plan()
    except ProtocolError as exc:
        raise ProtocolError(locate_problems(loaded, exc.problems)) from None


def runner(loaded: LoadedProtocol, store: RunStore, *, operator: Any | None = None,
           progress: Callable[..., Any] | None = None) -> Runner:
    """A :class:`seeprobe.run.Runner` of the protocol's experiment (``.start()``,
    ``.resume(run_id)``, which raises :class:`ResumeMismatch`)."""
    return Runner(loaded, store, experiment=get_kind(loaded.kind).experiment_class(),
                  operator=operator, progress=progress)


# -- analysis -----------------------------------------------------------------------------
def analyze_run(store: RunStore, run_id: str, *, metrics: Sequence[str] | None = None,
                outliers: str | None = None, alpha: float | None = None,
                pairs: str | None = None) -> dict[str, Any]:
    """The analysis document of a stored run, by its kind's analysis.

    ``None`` for a setting means: the run's protocol ``analysis`` section, else the default.
    ``run_id`` may be a whole id, ``latest`` or a unique prefix.
    """
    run = store.get_run(store.resolve_run_id(run_id))
    run_id = run.run_id
    protocol = protocol_doc(run.protocol_yaml)
    warnings = [] if protocol is not None else [
        f"run {run_id}: stored protocol cannot be read; analysis defaults used"]
    protocol = protocol or {}
    acceptance = acceptance_of(protocol)
    section = protocol.get("analysis")  # the stored YAML, parsed once above
    settings = resolve_settings(section if isinstance(section, dict) else {}, metrics,
                                outliers, alpha, pairs)
    # refused for every kind, also those whose analysis does not use them (not ignored)
    from seeprobe.stats.analysis import check_settings

    check_settings(settings.outliers, settings.alpha, settings.metrics, settings.pairs)
    try:
        kind = get_kind(run.kind)
    except LookupError as exc:
        raise InputError(f"run {run_id}: {exc}") from None
    doc = kind.analysis_function()(store, run, settings)
    doc["protocol_kind"] = kind.name
    doc["warnings"] = warnings + list(doc.get("warnings") or [])
    add_conformity(doc, acceptance)
    return doc


def read_source_table(path: Path):
    """The measurement table of a table file (CSV, PSI ISO 230-2 ``.dat``) or of a folder
    of raw NXT marker files."""
    if not path.is_dir():
        from seeprobe.stats.table import read_table  # scipy loads only when used

        return read_table(path)
    from seeprobe.reproduce.nxt_data import NXT_FILES, load_nxt_runs

    if not any((path / f"{stem}.txt").is_file() for stem in NXT_FILES):
        raise InputError(f"{path}: is a directory, expected a table file, a run id or a"
                         " folder of raw NXT marker files (start/forward/left/right.txt)")
    return load_nxt_runs(path)


def _analyze_source_table(path: Path, table, *, metrics: Sequence[str] | None,
                          outliers: str | None, alpha: float | None,
                          pairs: str | None) -> dict[str, Any]:
    """The analysis document of a table file or raw data folder already read as ``table``."""
    settings = resolve_settings({}, metrics, outliers, alpha, pairs)
    doc = analyze_table(table, settings, str(path))
    doc["source"] = ({"table": str(path)} if path.is_file() else
                     {"nxt_data": str(path),
                      "units": "pixels, y up (seeprobe.reproduce.nxt_data)"})
    doc["protocol_kind"] = None
    return doc


def _not_a_missing_table(source: str) -> None:
    """Raise the clear error of a table file that does not exist, before ``source`` is taken
    for a run id (a run id may hold a dot: "nxt.v2.yaml" makes runs "nxt.v2-...")."""
    if Path(source).suffix.lower() in TABLE_SUFFIXES or "/" in source:
        raise InputError(f"{Path(source)}: no such table file")


def analyze(source: str, store_path: str | Path | None = None, *,
            metrics: Sequence[str] | None = None, outliers: str | None = None,
            alpha: float | None = None, pairs: str | None = None) -> dict[str, Any]:
    """What ``analyze --json`` prints for ``source``: an existing table file, a folder of
    raw NXT marker files, else a run id in the store."""
    path = Path(source)
    if path.is_file() or path.is_dir():
        return _analyze_source_table(path, read_source_table(path), metrics=metrics,
                                     outliers=outliers, alpha=alpha, pairs=pairs)
    _not_a_missing_table(source)
    with open_store(store_path, must_exist=True) as store:
        return analyze_run(store, source, metrics=metrics, outliers=outliers, alpha=alpha,
                           pairs=pairs)


# -- the five-axis platform offline -------------------------------------------------------
def calibrate_platform(data_dir: Path, platform: Path, *, method: str = "gauss-newton",
                       fix: Sequence[str] = (), executor: Any = None,
                       encoder_noise_um: float = 0.0, encoder_noise_deg: float = 0.0,
                       refine_camera: bool = True, output: Path | None = None,
                       on_image: Callable[[int, int], None] | None = None,
                       say: Callable[[str], None] | None = None) -> tuple[dict, dict]:
    """Identify a platform's geometry (and, with ``refine_camera``, the camera's intrinsics)
    from DATA_DIR; returns ``(JSON document, MODEL.yaml document)``, and with ``output``
    writes the MODEL.yaml there (``doc["model"]`` names it). The images are measured on ``executor``
    (:func:`open_executor`; default: a local pool of the CPU count). ``on_image(done,
    total)`` after each measured image, ``say(message)`` at each stage."""
    import yaml

    from seeprobe.conventions.files import check_writable
    from seeprobe.kinds.five_axis.offline import calibrate_data_dir

    if method not in ("gauss-newton", "lm"):
        raise InputError(f"--method: expected gauss-newton or lm, got {method!r}")
    if encoder_noise_um < 0 or encoder_noise_deg < 0:
        raise InputError("--encoder-noise-um/--encoder-noise-deg: must be >= 0")
    if output is not None:
        check_writable(output)
    with contextlib.nullcontext(executor) if executor else open_executor() as executor:
        doc, model = calibrate_data_dir(data_dir, platform, method=method, fix=tuple(fix),
                                        executor=executor, encoder_noise_um=encoder_noise_um,
                                        encoder_noise_deg=encoder_noise_deg,
                                        refine_camera=refine_camera, on_image=on_image,
                                        say=say)
    if output is not None:
        try:
            output.write_text(yaml.safe_dump(model, sort_keys=False, default_flow_style=None))
        except OSError as exc:
            raise InputError(f"{output}: cannot be written ({exc.strerror})") from None
        doc["model"] = str(output)
        if say is not None:
            say(f"wrote {output}")
    return doc, model


def predict_pose(model: Path, motors: Path) -> list[dict[str, Any]]:
    """``T_cam_target`` predicted by PLATFORM.yaml / MODEL.yaml for each row of motors.csv."""
    from seeprobe.kinds.five_axis.offline import predict_pose as _predict

    return _predict(model, motors)


# -- reports ------------------------------------------------------------------------------
#: Where ``report`` writes when no output is given (relative to the current folder).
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
    path = Path(source)
    stem = path.stem if path.suffix.lower() in TABLE_SUFFIXES or path.is_file() else source
    return REPORTS_FOLDER / (re.sub(r"[^A-Za-z0-9._-]+", "_", stem) + ".pdf")


def _run_inputs(store: RunStore, run_id: str) -> tuple[dict, Any, Any]:
    """The run's record with provenance, its long table and (with > 1 frame) its frames."""
    from seeprobe.store import frames_table, samples_table

    record = store.get_run(run_id)
    # the effective protocol: environment, operator, frames for the report
    run = {**record.to_dict(), "provenance": record.provenance,
           "protocol_doc": protocol_doc(record.protocol_yaml) or {}}
    frames = frames_table(store, run_id)
    several = len(frames) and frames.groupby(["condition", "trial", "sample"]).size().max() > 1
    return run, samples_table(store, run_id), frames if several else None


def _map_sheet(run: dict | None) -> tuple[float, float, float, float] | None:
    """(x0, y0, width, height) of the map sheet from the run's camera map file
    (``sheet_origin_mm``, ``sheet_size_mm``), if it can be read."""
    if not run:
        return None
    prov = run["provenance"]
    camera = (prov.devices.camera if prov.devices else None) or {}
    map_path, protocol_path = camera.get("map"), prov.protocol_path
    if not map_path:
        return None
    path = Path(map_path)
    if not path.is_absolute() and protocol_path:
        path = Path(protocol_path).parent / path
    from seeprobe.vision.aruco_map import load_map

    try:
        amap = load_map(path)
    except ValueError:  # a missing or odd map file only costs the outline, never the report
        return None
    if amap.sheet_size_mm is None:
        return None
    (x0, y0), (w, h) = amap.sheet_origin_mm, amap.sheet_size_mm
    return (x0, y0, w, h) if w > 0 and h > 0 else None


def write_report(path: str | Path, *, analysis: dict, table, run: dict | None = None,
                 frames=None, title: str | None = None, source: str | None = None,
                 map_sheet_mm=None, progress: Callable[[str], None] | None = None):
    """The PDF of an analysis document, laid out for its protocol kind (the document's
    ``protocol_kind``, else the run's ``kind``); returns the ``ReportInfo``."""
    from seeprobe.report import build_report

    name = analysis.get("protocol_kind") or (run or {}).get("kind")
    kind = kinds().get(name) if name else None
    return build_report(path, analysis=analysis, table=table, run=run, frames=frames,
                        kind=name, kind_title=kind.title if kind else None,
                        kind_sections=kind.report_function() if kind else None, title=title,
                        source=source, map_sheet_mm=map_sheet_mm, progress=progress)


def report(source: str, output: Path | None = None, *, store_path: str | Path | None = None,
           metrics: Sequence[str] | None = None, outliers: str | None = None,
           alpha: float | None = None, pairs: str | None = None, title: str | None = None,
           progress: Callable[[str], None] | None = None) -> dict:
    """Analyse ``source`` (a table file or raw data folder, else a run id) and write its
    PDF report to ``output`` (default :func:`default_report_path`, named after the whole run
    id); returns ``ReportInfo.to_dict()``.

    Bad input (an unknown run, an unreadable table, an unwritable output) raises
    :class:`InputError` before anything is written; a disk that fails while writing raises
    :class:`seeprobe.conventions.RuntimeFault`.
    """
    from seeprobe.conventions.files import check_writable

    say = progress or (lambda _m: None)
    path = Path(source)
    settings = dict(metrics=metrics, outliers=outliers, alpha=alpha, pairs=pairs)
    with contextlib.ExitStack() as stack:
        store = None
        if not path.exists():  # "latest" or a prefix: the whole id names the PDF too
            _not_a_missing_table(source)  # before a run id, which may hold a dot
            store = stack.enter_context(open_store(store_path, must_exist=True))
            source = store.resolve_run_id(source)
        if output is None:
            output = default_report_path(source)
            if output.parent == REPORTS_FOLDER:
                REPORTS_FOLDER.mkdir(parents=True, exist_ok=True)
        check_writable(output)
        say("analysing")
        if store is None:  # read once: the analysis and the report share it
            table, run, frames = read_source_table(path), None, None
            analysis = _analyze_source_table(path, table, **settings)
        else:  # one store, opened once
            analysis = analyze_run(store, source, **settings)
            run, table, frames = _run_inputs(store, source)
    try:
        info = write_report(output, analysis=analysis, table=table, run=run, frames=frames,
                            title=title, source=None if run else source,
                            map_sheet_mm=_map_sheet(run), progress=say)
    except PermissionError as exc:
        raise InputError(f"{output}: cannot be written ({exc.strerror})") from None
    except OSError as exc:  # disk full, I/O error: nothing half-written is left behind
        raise RuntimeFault(f"{output}: writing the report failed ({exc.strerror or exc})") \
            from None
    return {**info.to_dict(), "protocol_kind": analysis.get("protocol_kind")}


# -- stores and runs ----------------------------------------------------------------------
def check_resume(store: RunStore, ref: str, loaded: LoadedProtocol) -> str:
    """The id of the run ``ref`` names, if ``loaded`` may continue it: made with the same
    effective protocol, and not completed."""
    run_id = store.resolve_run_id(ref)
    run = store.get_run(run_id)
    check_same_protocol(run, loaded)
    if run.status == "completed":
        raise InputError(f"run {run_id} is already completed ({run.samples} samples)")
    return run_id


def operator_for(loaded: LoadedProtocol, *, yes: bool = False, pause: Any = None) -> Any:
    """The operator of a ``manual`` device (answers from stdin with ``yes``; ``pause()`` is a
    context manager around each prompt), ``None`` for any other device."""
    if loaded.model.device.driver != "manual":  # type: ignore[attr-defined]
        return None
    from seeprobe.devices.operator import make_operator

    return make_operator(yes=yes, pause=pause)


def list_runs(store: str | Path | None = None, *, all_runs: bool = False
              ) -> tuple[list[dict[str, Any]], str, int]:
    """``(rows, store location, hidden)``: the runs oldest first as ``runs --json`` shows
    them; failed runs that hold no sample are hidden (counted) unless ``all_runs``."""
    from seeprobe.store import default_store, is_listed, is_server_url, run_listing

    target = store or default_store()
    if not is_server_url(target) and not Path(target).exists():
        return [], str(target), 0  # no store file yet: no runs
    with open_store(target) as db:
        runs, location = db.list_runs(), db.location
    shown = [r for r in runs if all_runs or is_listed(r)]
    return [run_listing(r) for r in shown], location, len(runs) - len(shown)


def run_summary(store: RunStore, run_id: str) -> dict[str, Any]:
    """What ``run`` prints of a stored run: per group n, failed and the mean ± std of each
    value column (circular for ``_deg``; no outlier removal). ``groups`` is ``None`` when
    the table is too wide or too long for a terminal (``conditions`` gives the counts)."""
    from seeprobe.stats.circular import circular_mean_deg, circular_std_deg
    from seeprobe.store import samples_table

    run = store.get_run(run_id)
    table = samples_table(store, run_id)
    doc: dict[str, Any] = {"run_id": run_id, "status": run.status, "samples": run.samples,
                           "failed": run.failed, "protocol": run.protocol_name,
                           "seed": run.seed, "value_columns": [], "conditions": [],
                           "groups": None}
    cols = [c for c in table.columns[5:]
            if not c.startswith(("nominal_", "true_", "u_", "us_"))]
    if table.empty or not cols:
        return doc
    doc["value_columns"] = cols
    doc["conditions"] = [(str(c), len(rows), int((rows["status"] != "ok").sum()))
                         for c, rows in table.groupby("condition", sort=False)]
    if len(cols) > 6 or table.groupby(["condition", "sample"]).ngroups > 40:
        return doc
    multi = table.groupby("condition")["sample"].nunique().max() > 1

    def mean_std(values, col: str) -> tuple[float, float]:
        if col.endswith("_deg"):  # headings: circular statistics
            return circular_mean_deg(values), (circular_std_deg(values) if values.count() > 1
                                               else float("nan"))
        return float(values.mean()), float(values.std(ddof=1))

    doc["groups"] = []
    for (cond, sample), rows in table.groupby(["condition", "sample"], sort=False):
        ok = rows[rows["status"] == "ok"]
        doc["groups"].append({"group": f"{cond}/{sample}" if multi else str(cond),
                              "n": len(ok), "failed": len(rows) - len(ok),
                              "mean_std": [mean_std(ok[c], c) for c in cols]})
    return doc


def export_table(store: RunStore, run_id: str, *, frames: bool = False, truth: bool = False):
    """The run's long measurement table (one row per frame with ``frames``; ``truth`` adds
    the simulated ground truth), a ``pandas.DataFrame``."""
    from seeprobe.store import frames_table, samples_table

    return frames_table(store, run_id) if frames else samples_table(store, run_id,
                                                                      truth=truth)


def table_records(table) -> list[dict[str, Any]]:
    """A table as JSON records (missing values ``null``)."""
    return table.astype(object).where(table.notna(), None).to_dict(orient="records")


def write_table(table, output: Path) -> dict[str, Any]:
    """Write ``table`` as CSV to ``output`` (a failed write keeps the old file); returns
    ``{"path", "rows", "columns"}``."""
    from seeprobe.conventions.files import check_writable

    check_writable(output)
    tmp = output.with_name(f".{output.name}.tmp")
    try:
        with _writing(output):
            table.to_csv(tmp, index=False)
            tmp.replace(output)
    finally:
        tmp.unlink(missing_ok=True)
    return {"path": str(output), "rows": len(table), "columns": list(table.columns)}


def export_images(store: RunStore, run_id: str, folder: Path,
                  progress: Callable[[int, int, str], None] | None = None) -> dict[str, Any]:
    """Write the camera frames of simulated run ``run_id`` to ``folder`` (a DATA_DIR for
    ``calibrate-platform``, map frames for ``track``); returns what was written."""
    if folder.exists() and not folder.is_dir():
        raise InputError(f"--images {folder}: is a file, expected a folder")
    with _writing(folder):
        return _export_images(store, run_id, folder, progress=progress)


def copy_runs(source: str | Path, destination: str | Path, run_ids: Sequence[str] = ()):
    """Copy runs (default all) from one store to another (:func:`seeprobe.store.copy.copy_runs`);
    returns ``(CopyResult, destination location)``."""
    from seeprobe.store.copy import copy_runs as _copy

    with open_store(source, must_exist=True) as src, open_store(destination) as dst:
        if src.location == dst.location:
            raise InputError(f"{src.location}: source and destination are the same store")
        return _copy(src, dst, tuple(run_ids)), dst.location


# -- executors for per-image work ---------------------------------------------------------
#: Below this many images the default (no ``workers``) runs in this process: starting the
#: worker processes (imports, detectors) costs more than a few images take.
POOL_MIN_IMAGES = 8

#: ``progress(done, total, image, reason)`` after each image (``reason`` None when it gave
#: a result)
ImageProgress = Callable[[int, int, Any, "str | None"], None]


def open_executor(workers: int | None = None, scheduler: str | None = None,
                  n_images: int | None = None):
    """The executor ``--workers``/``--scheduler`` ask for (:func:`seeprobe.execute.make_executor`);
    bad values are bad input; a scheduler (or ``$SEEPROBE_SCHEDULER``) wins over workers."""
    from seeprobe.execute import make_executor

    if workers is None and n_images is not None and n_images < POOL_MIN_IMAGES:
        workers = 1
    return make_executor(workers, scheduler)


@contextlib.contextmanager
def use_executor(workers: int | None = None, scheduler: str | None = None):
    """Inside the block, the rendered frames of a run go to the executor ``workers`` /
    ``scheduler`` ask for; without either, each kind's default (the CPU count, a five-axis
    protocol's ``optics.workers``)."""
    import os

    from seeprobe.execute import SCHEDULER_ENV
    from seeprobe.execute import use_executor as _use

    if workers is None and not (scheduler or os.environ.get(SCHEDULER_ENV)):
        yield None
        return
    with open_executor(workers, scheduler) as executor, _use(executor):
        yield executor


def _map_images(fn, jobs: list[tuple], names: list, *, context, workers, scheduler,
                progress: ImageProgress | None, error_of=None) -> list:
    """``executor.map`` over one job per image, ``progress`` as each result arrives
    (``error_of(value)``: why an ok job's value failed); results in input order."""
    done = itertools.count(1)

    def report(r) -> None:
        if progress is not None:
            reason = r.error if not r.ok else (error_of(r.value) if error_of else None)
            progress(next(done), len(jobs), names[r.index], reason)

    with open_executor(workers, scheduler, len(jobs)) as executor:
        return executor.map(fn, jobs, context=context, progress=report)


def _images(paths: Sequence[str | Path]) -> list[Path]:
    from seeprobe.conventions.files import require_file

    return [require_file(Path(p), "image") for p in paths]


def _board(text: str, option: str):
    from seeprobe.vision.boards import parse_board

    with _bad_input(f"{option}: "):
        return parse_board(text)


def load_camera(path: str | Path):
    """A CAMERA.yaml (or OpenCV FileStorage) file as a ``CameraModel``."""
    from seeprobe.conventions.files import require_file
    from seeprobe.vision.camera_model import load_camera as _load

    require_file(Path(path), "camera file")
    with _bad_input():
        return _load(path)


# -- calibrate-camera, track, pose --------------------------------------------------------
def _detect_view(context: tuple, image: str):
    """One image's board view or rejection (an executor job; ``context`` = board, detector)."""
    from seeprobe.devices.cameras import quiet_opencv  # decoders log failures we report
    from seeprobe.vision.calibration import detect_board

    board, detector = context
    with quiet_opencv():
        return detect_board(image, board, detector=detector)


def calibrate_camera(images: Sequence[str | Path], board: str, *, detector: str = "opencv",
                     fix_k3: bool = False, zero_tangent: bool = False,
                     output: Path | None = None, workers: int | None = None,
                     scheduler: str | None = None, progress: ImageProgress | None = None,
                     say: Callable[[str], None] | None = None):
    """Zhang calibration from board views (``board``: ``checkerboard:COLSxROWS:PITCH_MM`` or
    ``charuco:...``); with ``output`` the CAMERA.yaml is written. Returns the
    :class:`seeprobe.vision.calibration.CalibrationResult`."""
    from seeprobe.conventions.files import check_writable
    from seeprobe.execute import Context
    from seeprobe.vision.calibration import DETECTORS, Rejection, calibrate_views
    from seeprobe.vision.camera_model import save_camera

    spec = _board(board, "--board")
    if detector not in DETECTORS:
        raise InputError(f"--detector: expected one of {', '.join(DETECTORS)}, got {detector!r}")
    paths = _images(images)
    if output is not None:
        check_writable(output)
    say = say or (lambda _m: None)
    say(f"calibrating from {len(paths)} images of {spec.spec()}")
    done = _map_images(_detect_view, [(str(p),) for p in paths], paths,
                       context=Context.of((spec, detector)), workers=workers,
                       scheduler=scheduler, progress=progress,
                       error_of=lambda v: f"rejected: {v.reason}" if isinstance(
                           v, Rejection) else None)
    found = [r.value if r.ok else Rejection(str(paths[r.index]), r.error) for r in done]
    with _bad_input():
        result = calibrate_views([v for v in found if not isinstance(v, Rejection)],
                                 rejected=[v for v in found if isinstance(v, Rejection)],
                                 board=spec.spec(), fix_k3=fix_k3, zero_tangent=zero_tangent)
    if output is not None:
        with _writing(output):
            save_camera(result.camera, output,
                        comment=f"seeprobe calibrate-camera, board {spec.spec()}, "
                                f"{result.images_used} views, RMS {result.rms_px:.3f} px")
        say(f"wrote {output}")
    return result


def _track_image(tracker, image: str):
    """One image's track result (an executor job; ``tracker`` is the context)."""
    from seeprobe.devices.cameras import quiet_opencv

    with quiet_opencv():
        return tracker.track(image)


def track(images: Sequence[str | Path], map_path: str | Path,
          camera_path: str | Path | None = None, *, refine: str = "edges",
          workers: int | None = None, scheduler: str | None = None,
          progress: ImageProgress | None = None,
          warn: Callable[[str], None] | None = None) -> list:
    """The robot's pose on an ArUco map in each image (without a camera file: a sheet-plane
    homography, never ``ok``, and ``warn`` says so); one
    :class:`seeprobe.vision.aruco_map.TrackResult` an image."""
    from seeprobe.conventions.files import require_file
    from seeprobe.execute import Context
    from seeprobe.vision.aruco_map import MapTracker, TrackResult, load_map

    require_file(Path(map_path), "map file")
    with _bad_input():
        amap = load_map(map_path)
    camera = load_camera(camera_path) if camera_path is not None else None
    if refine not in ("edges", "subpix", "none"):
        raise InputError(f"--refine: expected edges, subpix or none, got {refine!r}")
    paths = _images(images)
    with _bad_input():
        tracker = MapTracker(amap, camera, refine=refine)
    if camera is None and warn is not None:
        warn("no --camera: a homography on the sheet plane corrects neither the robot markers'"
             " height (parallax) nor the lens distortion; no result is ok (the estimate is"
             " under uncorrected_mm)")
    # the tracker holds OpenCV detectors (not picklable): a worker builds its own
    context = Context.prebuilt(tracker, MapTracker, amap, camera, refine)
    done = _map_images(_track_image, [(str(p),) for p in paths], paths, context=context,
                       workers=workers, scheduler=scheduler, progress=progress,
                       error_of=lambda r: None if r.ok else r.error)
    return [r.value if r.ok else TrackResult(image=str(paths[r.index]), ok=False,
                                             error=r.error) for r in done]


def _prior_entry(entry, where: str):
    """One prior: a mapping with ``R`` (3x3) and ``t_mm`` (3); ``None`` for an unknown one."""
    import numpy as np

    if entry is None:
        return None
    if not isinstance(entry, dict):
        raise InputError(f"{where}: expected a mapping with R and t_mm")
    if entry.get("ok") is False:
        return None  # an earlier `pose --json` result that found nothing
    for key in ("R", "t_mm"):
        if key not in entry:
            raise InputError(f"{where}: {key}: missing")
    try:
        R = np.asarray(entry["R"], dtype=np.float64)
        t = np.asarray(entry["t_mm"], dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{where}: R and t_mm must be numbers") from None
    if R.shape != (3, 3):
        raise InputError(f"{where}: R: expected a 3x3 matrix, got shape {R.shape}")
    if t.shape != (3,):
        raise InputError(f"{where}: t_mm: expected 3 numbers, got shape {t.shape}")
    if not np.isfinite(np.append(R, t)).all():
        raise InputError(f"{where}: R and t_mm must be finite")
    if np.max(np.abs(R.T @ R - np.eye(3))) > 1e-3 or np.linalg.det(R) < 0:
        raise InputError(f"{where}: R: not a rotation matrix (R^T R != I or det R < 0)")
    return R, t


def load_priors(path: Path, n_images: int) -> list:
    """Priors of ``T_cam_target`` from YAML/JSON: one ``{R, t_mm}`` for every image, or a
    list in image order (an earlier ``pose --json`` output: entries with ``"ok": false`` give
    no prior for that image)."""
    import json

    import yaml

    from seeprobe.conventions import yaml_line
    from seeprobe.conventions.files import require_file

    require_file(path, "prior file")
    text = path.read_text(errors="replace")
    is_json = path.suffix.lower() == ".json"
    try:
        doc = json.loads(text) if is_json else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as exc:
        line = yaml_line(exc)
        where = f":{line}" if line else ""
        raise InputError(f"{path}{where}: not valid {'JSON' if is_json else 'YAML'}") from None
    if isinstance(doc, dict) and "poses" in doc:
        doc = doc["poses"]
    if isinstance(doc, dict):
        return [_prior_entry(doc, str(path))] * n_images
    if isinstance(doc, list):
        if len(doc) != n_images:
            raise InputError(f"{path}: {len(doc)} priors for {n_images} images "
                             f"(give one pose, or one per image in image order)")
        return [_prior_entry(e, f"{path}: [{i}]") for i, e in enumerate(doc)]
    raise InputError(f"{path}: expected a mapping with R and t_mm, or a list of them")


def _pose_of_image(context: tuple, path: str, prior):
    """One image's target pose (an executor job; ``context`` = camera, board, detector)."""
    import cv2

    from seeprobe.vision.target_pose import estimate_target_pose

    cam, board, detector = context
    img = cv2.imread(path, cv2.IMREAD_ANYDEPTH | cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise InputError(f"{path}: cannot be read as an image")
    return estimate_target_pose(img, cam, board, detector=detector, prior=prior)


def pose(images: Sequence[str | Path], camera_path: str | Path, target: str, *,
         detector: str = "robust", prior: Path | None = None, workers: int | None = None,
         scheduler: str | None = None, progress: ImageProgress | None = None
         ) -> list[dict[str, Any]]:
    """``T_cam_target`` of the board ``target`` in each image: one ``{"image", **TargetPose
    .to_dict()}`` (or ``{"image", "ok": false, "error"}``) an image; ``prior`` (a file)
    picks the labelling."""
    import cv2

    from seeprobe.execute import Context
    from seeprobe.vision.target_pose import DETECTORS

    if detector not in DETECTORS:
        raise InputError(f"--detector: must be one of {', '.join(DETECTORS)}, got {detector!r}")
    board = _board(target, "--target")
    cam = load_camera(camera_path)
    paths = _images(images)
    priors = load_priors(prior, len(paths)) if prior is not None else [None] * len(paths)
    for path in paths:  # bad input before any work (the header only; decoded in the jobs)
        if not cv2.haveImageReader(str(path)):
            raise InputError(f"{path}: cannot be read as an image")
    done = _map_images(_pose_of_image, [(str(p), q) for p, q in zip(paths, priors, strict=True)],
                       paths, context=Context.of((cam, board, detector)), workers=workers,
                       scheduler=scheduler, progress=progress,
                       error_of=lambda r: None if r.ok else r.error)
    return [{"image": str(path), **(r.value.to_dict() if r.ok else
                                    {"ok": False, "error": r.error})}
            for path, r in zip(paths, done, strict=True)]


# -- devices ------------------------------------------------------------------------------
def list_devices(*, probe: bool = False, baud: int = 115200, max_index: int = 4
                 ) -> dict[str, Any]:
    """The serial ports (with ``probe`` each one's GRBL banner: it resets an Arduino) and
    the cameras that open: ``{"serial_ports", "cameras", "cameras_tried"}``."""
    from seeprobe.devices.ports import list_cameras, list_serial_ports

    ports = list_serial_ports(probe=probe, baud=baud)
    cameras, tried = list_cameras(max_index)
    return {"serial_ports": ports, "cameras": cameras, "cameras_tried": tried}


# -- reproduce ----------------------------------------------------------------------------
#: the environment variable naming the see-nxt data folder when ``--data`` is not given
NXT_DATA_ENV = "SEEPROBE_NXT_DATA"


@dataclass(frozen=True)
class Reproduction:
    """A study's audit (:class:`seeprobe.reproduce.ReproductionResult`), the data folder it
    read, the overrides of its simulated runs and those runs (id, protocol, seed, ...)."""

    result: Any
    data_dir: Path | None
    overrides: tuple[str, ...]
    runs: tuple[dict[str, Any], ...]

    def to_dict(self) -> dict[str, Any]:
        """What ``reproduce --json`` prints."""
        doc = self.result.to_dict()
        doc["provenance"] = {**doc.get("provenance", {}),
                             "data": None if self.data_dir is None else str(self.data_dir),
                             "overrides": list(self.overrides), "versions": package_versions()}
        doc["simulated_runs"] = list(self.runs)
        return doc


def reproduction_data_dir(study: str, data: Path | None) -> Path | None:
    """The data folder ``study`` reads (``data``, else ``$SEEPROBE_NXT_DATA``); ``None`` for
    a study that reads none."""
    from seeprobe.reproduce import STUDIES
    from seeprobe.reproduce.nxt_sheet import EXPECTED_FILES

    if study not in STUDIES:
        raise InputError(f"unknown study {study!r} (known: {', '.join(STUDIES)})")
    if not STUDIES[study]:
        return None
    if data is not None:
        return data
    import os

    env = os.environ.get(NXT_DATA_ENV)
    if not env:
        raise InputError(f"reproduce {study}: pass --data DIR (or set ${NXT_DATA_ENV}), the"
                         f" folder with {', '.join(EXPECTED_FILES)} -- the authors publish"
                         " them at https://github.com/njanirudh/SEE-Project")
    return Path(env)


def reproduce(study: str, data: Path | None = None, *, overrides: Sequence[str] = (),
              output: Path | None = None,
              on_run: Callable[[dict[str, Any]], None] | None = None,
              on_step: Callable[[int, int], None] | None = None,
              warn: Callable[[str], None] | None = None,
              say: Callable[[str], None] | None = None) -> Reproduction:
    """Re-derive and audit a seed's published numbers (``analysis/STUDY.yaml``); with
    ``output`` also its PDF. ``on_run(run)`` when a simulated run starts, ``on_step(done,
    total)`` after each of its samples; ``warn`` for ignored options."""
    from seeprobe.conventions.files import check_writable
    from seeprobe.reproduce import reproduce as _reproduce
    from seeprobe.reproduce.pdf import write_reproduction_pdf

    warn = warn or (lambda _m: None)
    data_dir = reproduction_data_dir(study, data)
    if data is not None and data_dir is None:
        warn(f"{study} reads no data; --data ignored")
    if output is not None:
        check_writable(output)
    options = {}
    if overrides and study != "see-nxt":
        options["overrides"] = list(overrides)
    elif overrides:
        warn(f"{study} runs no protocol; --set ignored")
    if say is not None:
        say(f"reproducing {study} ...")
    runs: list[dict[str, Any]] = []

    def started(run_id, loaded, planned):
        runs.append({"run_id": run_id, "protocol": loaded.name, "seed": int(loaded.model.seed),
                     "overrides": list(loaded.overrides), "protocol_hash": loaded.hash,
                     "planned": planned})
        if on_run is not None:
            on_run(runs[-1])

    try:
        with observe_runs(RunObserver(started=started, step=on_step or (lambda d, t: None))):
            result = _reproduce(study, data_dir, figures=output is not None, **options)
    except RuntimeError as exc:  # a simulated run that did not complete
        raise RuntimeFault(str(exc)) from None
    if output is not None:
        with _writing(output):
            write_reproduction_pdf(result, output, data_dir)
    return Reproduction(result, data_dir, tuple(overrides), tuple(runs))
