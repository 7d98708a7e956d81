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

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from seeprobe.conventions import InputError, RuntimeFault
from seeprobe.kinds import Kind, get_kind, kinds, schemas
from seeprobe.kinds.analysis import (
    AnalysisSettings,
    acceptance_of,
    add_conformity,
    analyze_table,
    check_settings,
    protocol_doc,
    resolve_settings,
)
from seeprobe.kinds.export_images import ExportImagesError, export_images
from seeprobe.protocol import LoadedProtocol, ProtocolError, Step
from seeprobe.protocol import load_protocol as _load_protocol
from seeprobe.protocol import load_protocol_text as _load_protocol_text
from seeprobe.protocol.loader import locate_problems
from seeprobe.run import ResumeMismatch, Runner
from seeprobe.run.runner import RunObserver, observe_runs, package_versions
from seeprobe.store import RunNotFound, RunStore, StoreError, StoreUnavailable
from seeprobe.store import open_store as _open_store

__all__ = [
    "AnalysisSettings",
    "ExportImagesError",
    "RunObserver",
    "Kind",
    "ResumeMismatch",
    "analyze",
    "analyze_run",
    "calibrate_platform",
    "catalogue",
    "export_images",
    "get_kind",
    "kinds",
    "load_protocol",
    "load_protocol_text",
    "observe_runs",
    "open_store",
    "package_versions",
    "plan",
    "predict_pose",
    "runner",
]

#: file suffixes that name a table, so a missing one is "no such table file", not a run id
TABLE_SUFFIXES = (".csv", ".tsv", ".txt", ".dat")


# -- what is installed ---------------------------------------------------------------------
def catalogue() -> list[dict[str, Any]]:
    """Every kind and driver with the package (and version) it comes from, kinds first.

    Kinds: ``{"name", "type": "kind", "package", "version", "title", ...}``; drivers:
    ``{"name", "type": "driver", "role": "device"|"camera", "package", "version", ...}``.
    A broken plugin is left out (one line on stderr names it).
    """
    from seeprobe.conventions.plugins import drivers

    out = [{"name": k.name, "type": "kind", **{key: v for key, v in k.to_dict().items()
                                                if key != "name"}}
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


def kind_of(loaded: LoadedProtocol) -> Kind:
    """The :class:`Kind` of a loaded protocol."""
    try:
        return get_kind(loaded.kind)
    except LookupError as exc:
        raise ProtocolError([f"{loaded.path or '<protocol>'}:1: kind: {exc}"]) from None


def plan(loaded: LoadedProtocol) -> list[Step]:
    """The steps of the protocol's plan; what planning can check is checked here."""
    experiment = kind_of(loaded).experiment_class()(loaded.model, loaded.base_dir)
    try:
        return experiment.plan()
    except ProtocolError as exc:
        raise ProtocolError(locate_problems(loaded, exc.problems)) from None


def runner(loaded: LoadedProtocol, store: RunStore, *, operator: Any | None = None,
           progress: Callable[..., Any] | None = None) -> Runner:
    """A :class:`seeprobe.run.Runner` of the protocol's experiment (``.start()``,
    ``.resume(run_id)``, which raises :class:`ResumeMismatch`)."""
    return Runner(loaded, store, experiment=kind_of(loaded).experiment_class(),
                  operator=operator, progress=progress)


def open_store(target: str | Path | None = None, *, must_exist: bool = False) -> RunStore:
    """The store ``target`` names (an SQLite file or a ``postgresql://`` URL; default
    ``$SEEPROBE_STORE``, else ``./seeprobe-runs.sqlite``): a store that cannot be used is
    bad input, a server that cannot be reached a :class:`RuntimeFault`."""
    try:
        return _open_store(target, must_exist=must_exist)
    except StoreUnavailable as exc:
        raise RuntimeFault(str(exc)) from None
    except StoreError as exc:
        raise InputError(str(exc)) from None


# -- analysis -----------------------------------------------------------------------------
def analyze_run(store: RunStore, run_id: str, *, metrics: Sequence[str] | None = None,
                outliers: str | None = None, alpha: float | None = None,
                pairs: str | None = None) -> dict[str, Any]:
    """The analysis document of a stored run, by its kind's analysis.

    ``None`` for a setting means: the run's protocol ``analysis`` section, else the default.
    ``run_id`` may be a whole id, ``latest`` or a unique prefix.
    """
    try:
        run = store.get_run(store.resolve_run_id(run_id))
    except RunNotFound as exc:
        raise InputError(str(exc)) from None
    run_id = run.run_id
    protocol = protocol_doc(run.protocol_yaml)
    warnings = [] if protocol is not None else [
        f"run {run_id}: stored protocol cannot be read; analysis defaults used"]
    protocol = protocol or {}
    section = protocol.get("analysis") if isinstance(protocol.get("analysis"), dict) else {}
    acceptance = acceptance_of(protocol)
    settings = resolve_settings(section, metrics, outliers, alpha, pairs)
    check_settings(settings)
    try:
        kind = get_kind(run.kind)
    except LookupError as exc:
        raise InputError(f"run {run_id}: {exc}") from None
    doc = kind.analysis_function()(store, run, settings)
    doc["protocol_kind"] = kind.name
    doc["warnings"] = warnings + list(doc.get("warnings") or [])
    add_conformity(doc, acceptance)
    return doc


def _nxt_table(path: Path):
    """The long table of a folder of the NXT study's raw marker files."""
    from seeprobe.reproduce.nxt_data import NXT_FILES, NxtDataError, load_nxt_runs

    if not any((path / f"{stem}.txt").is_file() for stem in NXT_FILES):
        raise InputError(f"{path}: is a directory, expected a table file, a run id or a"
                         " folder of raw NXT marker files (start/forward/left/right.txt)")
    try:
        return load_nxt_runs(path)
    except NxtDataError as exc:
        raise InputError(str(exc)) from None


def read_source_table(path: Path):
    """The measurement table of a table file (CSV, PSI ISO 230-2 ``.dat``) or of a folder
    of raw NXT marker files."""
    if path.is_dir():
        return _nxt_table(path)
    from seeprobe.stats.table import TableError, read_table  # scipy loads only when used

    try:
        return read_table(path)
    except TableError as exc:
        raise InputError(str(exc)) from None


def analyze(source: str, store_path: str | Path | None = None, *,
            metrics: Sequence[str] | None = None, outliers: str | None = None,
            alpha: float | None = None, pairs: str | None = None) -> dict[str, Any]:
    """What ``analyze --json`` prints for ``source``: an existing table file, a folder of
    raw NXT marker files, else a run id in the store."""
    path = Path(source)
    if path.is_file() or path.is_dir():
        table = read_source_table(path)
        settings = resolve_settings({}, metrics, outliers, alpha, pairs)
        doc = analyze_table(table, settings, str(path))
        doc["source"] = ({"table": str(path)} if path.is_file() else
                         {"nxt_data": str(path),
                          "units": "pixels, y up (seeprobe.reproduce.nxt_data)"})
        doc["protocol_kind"] = None
        return doc
    if path.suffix.lower() in TABLE_SUFFIXES or "/" in source:
        raise InputError(f"{path}: no such table file")
    with open_store(store_path, must_exist=True) as store:
        return analyze_run(store, source, metrics=metrics, outliers=outliers, alpha=alpha,
                           pairs=pairs)


# -- the five-axis platform offline -------------------------------------------------------
def calibrate_platform(data_dir: Path, platform: Path, *, method: str = "gauss-newton",
                       fix: Sequence[str] = (), executor: Any = None,
                       encoder_noise_um: float = 0.0, encoder_noise_deg: float = 0.0,
                       refine_camera: bool = True,
                       on_image: Callable[[int, int], None] | None = None,
                       say: Callable[[str], None] | None = None) -> tuple[dict, dict]:
    """Identify a platform's geometry (and, with ``refine_camera``, the camera's intrinsics)
    from DATA_DIR; returns ``(JSON document, MODEL.yaml document)``. The images are
    measured on ``executor`` (:func:`seeprobe.execute.make_executor`; default: a local
    pool of the CPU count). ``on_image(done, total)`` after each measured image,
    ``say(message)`` at each stage."""
    from seeprobe.execute import make_executor
    from seeprobe.kinds.five_axis.offline import calibrate_data_dir

    if method not in ("gauss-newton", "lm"):
        raise InputError(f"--method: expected gauss-newton or lm, got {method!r}")
    if encoder_noise_um < 0 or encoder_noise_deg < 0:
        raise InputError("--encoder-noise-um/--encoder-noise-deg: must be >= 0")
    if executor is None:
        with make_executor() as own:
            return calibrate_platform(data_dir, platform, method=method, fix=fix,
                                      executor=own, encoder_noise_um=encoder_noise_um,
                                      encoder_noise_deg=encoder_noise_deg,
                                      refine_camera=refine_camera, on_image=on_image, say=say)
    return calibrate_data_dir(data_dir, platform, method=method, fix=tuple(fix),
                              executor=executor, encoder_noise_um=encoder_noise_um,
                              encoder_noise_deg=encoder_noise_deg,
                              refine_camera=refine_camera, on_image=on_image, say=say)


def predict_pose(model: Path, motors: Path) -> list[dict[str, Any]]:
    """``T_cam_target`` predicted by PLATFORM.yaml / MODEL.yaml for each row of motors.csv."""
    from seeprobe.kinds.five_axis.offline import predict_pose as _predict

    return _predict(model, motors)


# -- reports ------------------------------------------------------------------------------
def _run_inputs(source: str, store_path: str | Path | None) -> tuple[dict, Any, Any]:
    """The run's record with provenance, its long table and (with > 1 frame) its frames."""
    from seeprobe.store import frames_table, samples_table

    with open_store(store_path, must_exist=True) as store:
        try:
            record = store.get_run(source)
        except RunNotFound as exc:
            raise InputError(str(exc)) from None
        # the effective protocol: environment, operator, frames for the report
        run = {**record.to_dict(), "provenance": record.provenance,
               "protocol_doc": protocol_doc(record.protocol_yaml) or {}}
        table = samples_table(store, source)
        frames = frames_table(store, source)
    per_sample = frames.groupby(["condition", "trial", "sample"]).size() if len(frames) else None
    if per_sample is None or per_sample.max() < 2:
        frames = None
    return run, table, frames


def _map_sheet(run: dict | None) -> tuple[float, float, float, float] | None:
    """(x0, y0, width, height) of the map sheet from the run's camera map file
    (``sheet_origin_mm``, ``sheet_size_mm``), if it can be read."""
    if not run:
        return None
    prov = run["provenance"]
    camera = (prov.devices or {}).get("camera") or {}
    map_path, protocol_path = camera.get("map"), prov.protocol_path
    if not map_path:
        return None
    path = Path(map_path)
    if not path.is_absolute() and protocol_path:
        path = Path(protocol_path).parent / path
    try:
        import yaml

        doc = yaml.safe_load(path.read_text()) or {}
        w, h = (float(v) for v in doc["sheet_size_mm"])
        x0, y0 = (float(v) for v in doc.get("sheet_origin_mm") or (0.0, 0.0))
    except Exception:  # a missing or odd map file only costs the outline, never the report
        return None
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


def report(source: str, output: Path, *, store_path: str | Path | None = None,
           metrics: Sequence[str] | None = None, outliers: str | None = None,
           alpha: float | None = None, pairs: str | None = None, title: str | None = None,
           progress: Callable[[str], None] | None = None) -> dict:
    """Analyse ``source`` (a table file or raw data folder, else a run id) and write its
    PDF report to ``output``; returns ``ReportInfo.to_dict()``.

    Bad input (an unknown run, an unreadable table, an unwritable output) raises
    :class:`InputError` before anything is written; a disk that fails while writing raises
    :class:`seeprobe.conventions.RuntimeFault`.
    """
    from seeprobe.conventions.files import check_writable

    check_writable(output)
    say = progress or (lambda _m: None)
    say("analysing")
    # first: the clear error of a missing table file; then a run id, which may hold a dot
    # (the protocol file "nxt.v2.yaml" makes runs "nxt.v2-...")
    analysis = analyze(source, store_path, metrics=metrics, outliers=outliers, alpha=alpha,
                       pairs=pairs)
    path = Path(source)
    if path.is_file() or path.is_dir():
        table, run, frames = read_source_table(path), None, None
    else:
        run, table, frames = _run_inputs(analysis["source"]["run_id"], store_path)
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
