"""The engine: executes a plan, one committed transaction per sample, resumable anywhere."""

from __future__ import annotations

import importlib.metadata
import os
import platform
import secrets
import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import asdict, dataclass, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from seeprobe.conventions import DeviceFault, Devices, InputError, Provenance
from seeprobe.conventions.provenance import TOLERANCE_WORDS, InputFile
from seeprobe.protocol import LoadedProtocol, ProtocolError, Step, step_seed
from seeprobe.protocol.loader import locate_problems
from seeprobe.run.experiment import Experiment
from seeprobe.store import RunNotFound, RunStore, StoreError

_VERSIONED = ("seeprobe", "numpy", "scipy", "pandas", "opencv-contrib-python-headless",
              "statsmodels", "pydantic", "pyserial")


@dataclass(frozen=True)
class RunObserver:
    """Callbacks on every run this context starts, whoever starts it (``reproduce`` runs
    protocols deep inside a study: its command line shows their progress and records them).

    ``started(run_id, loaded, planned)`` once a run is created; ``step(done, total)`` after
    each stored sample.
    """

    started: Callable[[str, LoadedProtocol, int], None] = lambda run_id, loaded, planned: None
    step: Callable[[int, int], None] = lambda done, total: None


_OBSERVER: ContextVar[RunObserver | None] = ContextVar("seeprobe_run_observer", default=None)


@contextmanager
def observe_runs(observer: RunObserver) -> Iterator[RunObserver]:
    """Call ``observer`` for every run started inside the ``with`` block."""
    token = _OBSERVER.set(observer)
    try:
        yield observer
    finally:
        _OBSERVER.reset(token)


#: Protocol fields that name input files, as (dotted field, what the file is).
_INPUT_FIELDS = (("camera.calibration", "camera calibration"), ("camera.map", "ArUco map"),
                 ("platform", "platform description"))
_IDENTITY_KEYS = ("rms_px", "date", "created", "created_by", "camera_id", "serial")


def _declared(doc: dict, prefix: str = "", depth: int = 0) -> dict[str, Any]:
    """Scalars of a YAML file that identify it or declare a tolerance (two levels)."""
    out: dict[str, Any] = {}
    for key, value in doc.items():
        name = f"{prefix}{key}"
        if str(key) in _IDENTITY_KEYS or any(w in str(key) for w in TOLERANCE_WORDS):
            if hasattr(value, "isoformat"):  # YAML dates
                value = value.isoformat()
            if isinstance(value, (str, int, float)) and not isinstance(value, bool):
                out[name] = value
            elif isinstance(value, dict):  # std: {fx: ..., fy: ...}
                out.update({f"{name}.{k}": v for k, v in value.items()
                            if isinstance(v, (int, float)) and not isinstance(v, bool)})
        elif isinstance(value, dict) and depth < 1:
            out.update(_declared(value, f"{name}.", depth + 1))
    return out


def _file_facts(field: str, path: Path) -> InputFile:
    """What a report needs to identify an input file: its SHA-256, size, modification time
    and what it declares of itself (``rms_px``, a date, tolerances, the first comment line:
    who or what wrote it)."""
    import hashlib

    import yaml

    try:
        data = path.read_bytes()
    except OSError as exc:
        return InputFile(field, str(path), error=exc.strerror or str(exc))
    text = data.decode("utf-8", errors="replace")
    comment = next((ln.lstrip("# ").strip() for ln in text.splitlines()
                    if ln.startswith("#") and ln.lstrip("# ").strip()), None)
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError:
        doc = None
    return InputFile(field, str(path), sha256=hashlib.sha256(data).hexdigest(), bytes=len(data),
                     modified=datetime.fromtimestamp(path.stat().st_mtime, UTC).isoformat(
                         timespec="seconds"),
                     header=comment[:200] if comment else None,
                     declared=_declared(doc) if isinstance(doc, dict) else {})


def input_files(model: Any, base_dir: Path) -> dict[str, InputFile]:
    """The protocol's input files (camera calibration, map, platform) as read when the
    run started, keyed by what the file is."""
    out: dict[str, InputFile] = {}
    for field, what in _INPUT_FIELDS:
        node: Any = model
        for part in field.split("."):
            node = getattr(node, part, None)
        if isinstance(node, str) and node:
            out[what] = _file_facts(field, base_dir / node)  # an absolute path stays
    return out


class ResumeMismatch(InputError):
    """``--resume`` with a protocol whose effective content differs from the stored run's."""


def check_same_protocol(run: Any, loaded: LoadedProtocol) -> None:
    """Raise :class:`ResumeMismatch` unless the stored ``run`` was made with ``loaded``'s
    effective protocol (the same file and ``--set`` overrides)."""
    if run.protocol_hash != loaded.hash:
        raise ResumeMismatch(
            f"run {run.run_id} was made with another effective protocol (hash "
            f"{run.protocol_hash[:12]} != {loaded.hash[:12]}): resume with the same "
            "protocol file and --set overrides"
        )


@dataclass(frozen=True)
class RunOutcome:
    """What a run (or a resumed run) ended with."""

    run_id: str
    protocol_kind: str
    status: str  # completed | interrupted | failed
    samples: int  # samples stored in the run, all sessions together
    failed: int  # of which failed measurements
    planned: int
    recorded_now: int  # samples this session added
    message: str

    def to_dict(self) -> dict[str, Any]:
        """The ``run --json`` document (the message goes to stderr)."""
        return {k: v for k, v in asdict(self).items() if k != "message"}


def package_versions() -> dict[str, str]:
    out = {"python": sys.version.split()[0]}
    for name in _VERSIONED:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            continue
    return out


def new_run_id(protocol_name: str) -> str:
    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%S")
    return f"{protocol_name}-{stamp}-{secrets.token_hex(2)}"


class Runner:
    """Runs a loaded protocol against a store.

    Parameters
    ----------
    loaded : the validated effective protocol.
    store : where samples are committed.
    experiment : the experiment class of the protocol's kind
        (``seeprobe.kinds.get_kind(kind).experiment_class()``; ``seeprobe.api.runner``).
    operator : answers prompts of manual trials.
    progress : ``progress(step, done, total)`` called after each stored sample, or ``None``.
    """

    def __init__(self, loaded: LoadedProtocol, store: RunStore, *,
                 experiment: type[Experiment], operator: Any | None = None,
                 progress: Callable[[Step, int, int], Any] | None = None):
        self.loaded = loaded
        self.store = store
        self.progress = progress
        self.experiment: Experiment = experiment(loaded.model, loaded.base_dir, operator=operator)
        try:
            self.steps = self.experiment.plan()  # validation before any motion happens here
        except ProtocolError as exc:
            raise ProtocolError(locate_problems(loaded, exc.problems)) from None

    @property
    def seed(self) -> int:
        return int(self.loaded.model.seed)  # type: ignore[attr-defined]

    def start(self, run_id: str | None = None) -> RunOutcome:
        """A new run: create it, then execute every step."""
        run_id = run_id or new_run_id(self.loaded.name)
        device_info = self._open()  # a bad device setting or a dead port: no run is created
        analysis = self.loaded.model.analysis  # type: ignore[attr-defined]
        provenance = Provenance(
            protocol_path=str(self.loaded.path) if self.loaded.path else None,
            overrides=tuple(self.loaded.overrides),
            seed=self.seed,
            versions=package_versions(),
            host=platform.node(),
            platform=platform.platform(),
            user=os.environ.get("USER") or os.environ.get("USERNAME"),
            measurement=self.loaded.model.measurement,  # type: ignore[attr-defined]
            outlier_policy=analysis.outliers,
            alpha=analysis.alpha,
            inputs=input_files(self.loaded.model, self.loaded.base_dir),
        )
        self.store.create_run(
            run_id,
            protocol_name=self.loaded.name,
            title=self.loaded.model.title,  # type: ignore[attr-defined]
            kind=self.loaded.kind,
            protocol_yaml=self.loaded.text,
            protocol_hash=self.loaded.hash,
            seed=self.seed,
            planned_samples=len(self.steps),
            provenance=provenance,
        )
        observer = _OBSERVER.get()
        if observer is not None:
            observer.started(run_id, self.loaded, len(self.steps))
        return self._execute(run_id, resumed=False, device_info=device_info)

    def resume(self, run_id: str) -> RunOutcome:
        """Continue a stored run at its first missing sample; the protocol must match."""
        check_same_protocol(self.store.get_run(run_id), self.loaded)
        device_info = self._open(self.store.events(run_id))
        return self._execute(run_id, resumed=True, device_info=device_info)

    def _open(self, prior_events: Sequence[Mapping[str, str]] = ()) -> Devices:
        """Connect the devices before anything is recorded.

        A device setting the experiment rejects (``ValueError``) is bad input: a
        :class:`ProtocolError` naming the field. A device that does not answer raises
        :class:`DeviceFault`. Either way the devices are released and the store is untouched.
        """
        try:
            return self.experiment.open(self.steps, prior_events)
        except ValueError as exc:
            self._close_quietly()
            raise ProtocolError(locate_problems(self.loaded, [str(exc)])) from None
        except BaseException:
            self._close_quietly()
            raise

    def _close_quietly(self) -> None:
        try:
            self.experiment.close()
        except Exception:  # noqa: BLE001 - the original error is what the user must see
            pass

    def _execute(self, run_id: str, *, resumed: bool, device_info: Devices) -> RunOutcome:
        done = self.store.stored_keys(run_id)
        todo = [s for s in self.steps if s.key not in done]
        total = len(self.steps)
        recorded = 0
        status, message = "completed", ""
        observer = _OBSERVER.get()
        try:
            if resumed:
                self.store.update_provenance(run_id, lambda p: p.resumed(_now(), device_info))
            else:
                self.store.update_provenance(run_id, lambda p: replace(p, devices=device_info))
            self.store.set_status(run_id, "running", "resumed" if resumed else "started")
            self._log_device_events(run_id)
            for step in todo:
                record = self.experiment.measure(step, step_seed(self.seed, step))
                self.store.commit_sample(run_id, record)
                recorded += 1
                self._log_device_events(run_id)
                stored = total - len(todo) + recorded
                if self.progress:
                    self.progress(step, stored, total)
                if observer is not None:
                    observer.step(stored, total)
        except KeyboardInterrupt:
            status, message = "interrupted", "interrupted by the operator (Ctrl-C)"
        except (DeviceFault, StoreError) as exc:
            status, message = "failed", str(exc)
        except Exception as exc:
            # A bug, not a device: still leave the run failed (resumable), then let it surface.
            self._finish(run_id, "failed", f"internal error: {type(exc).__name__}: {exc}")
            raise
        finally:
            message = self._close(run_id, message)
        run = self._finish(run_id, status, message)
        return RunOutcome(run_id, self.loaded.kind, status,
                          samples=run.samples if run else len(done) + recorded,
                          failed=run.failed if run else 0, planned=total, recorded_now=recorded,
                          message=message)

    def _log_device_events(self, run_id: str) -> None:
        """What the devices reported (where an abort stopped, an alarm) into the event log."""
        try:
            for kind, message in self.experiment.take_events():
                self.store.log_event(run_id, kind, message)
        except StoreError:
            pass  # the run's end is reported by _finish; a lost note must not hide it

    def _close(self, run_id: str, message: str) -> str:
        """Release the devices and log what they reported; the run's message (a failed close
        when it has none). A Ctrl-C here (pressed again while the rig stops) ends the
        closing, not the run: :meth:`_finish` still marks it."""
        try:
            try:
                self.experiment.close()
            except Exception as exc:  # noqa: BLE001 - closing must not hide the run's end
                message = message or f"closing the devices failed: {exc}"
            self._log_device_events(run_id)
        except KeyboardInterrupt:
            message = message or "closing the devices was interrupted (Ctrl-C)"
        return message

    def _finish(self, run_id: str, status: str, message: str, retry: bool = True):
        try:
            self.store.set_status(run_id, status, message)
            return self.store.get_run(run_id)
        except (StoreError, RunNotFound):
            return None
        except KeyboardInterrupt:  # pressed again while the run is marked: once more (the
            if not retry:  # store rolled the interrupted write back); a third press gives up
                raise
            return self._finish(run_id, status, message, retry=False)


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")
