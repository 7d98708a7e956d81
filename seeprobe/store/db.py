"""Schema and queries of the run store: one interface, an SQLite and a PostgreSQL backend."""

from __future__ import annotations

import json
import math
import os
import sqlite3
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass, field
from datetime import UTC, datetime
from operator import itemgetter
from pathlib import Path
from typing import Any

import yaml

from seeprobe.conventions import Provenance, jsonable
from seeprobe.conventions.errors import InputError

#: Version 1: the tables below. Version 2: events indexed by run (a lab server's ``runs``
#: listing reads every run's last event for the stale check).
SCHEMA_VERSION = 2

#: The version-1 tables; ``{event_key}`` is the backend's event-order column, if any.
SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    run_id          TEXT PRIMARY KEY,
    protocol_name   TEXT NOT NULL,
    title           TEXT NOT NULL,
    kind            TEXT NOT NULL,
    status          TEXT NOT NULL CHECK (status IN ('running', 'completed', 'interrupted', 'failed')),
    protocol_yaml   TEXT NOT NULL,
    protocol_hash   TEXT NOT NULL,
    seed            BIGINT NOT NULL,
    planned_samples INTEGER NOT NULL,
    provenance      TEXT NOT NULL,
    started         TEXT NOT NULL,
    ended           TEXT
);
CREATE TABLE IF NOT EXISTS samples (
    run_id          TEXT NOT NULL REFERENCES runs(run_id),
    condition       TEXT NOT NULL,
    condition_index INTEGER NOT NULL,
    trial           INTEGER NOT NULL,
    sample          TEXT NOT NULL,
    sample_index    INTEGER NOT NULL,
    status          TEXT NOT NULL CHECK (status IN ('ok', 'failed')),
    reason          TEXT,
    values_json     TEXT NOT NULL,
    nominal_json    TEXT NOT NULL,
    truth_json      TEXT,
    extra_json      TEXT,
    recorded        TEXT NOT NULL,
    PRIMARY KEY (run_id, condition, trial, sample)
);
CREATE TABLE IF NOT EXISTS frames (
    run_id      TEXT NOT NULL,
    condition   TEXT NOT NULL,
    trial       INTEGER NOT NULL,
    sample      TEXT NOT NULL,
    frame       INTEGER NOT NULL,
    status      TEXT NOT NULL,
    reason      TEXT,
    values_json TEXT NOT NULL,
    PRIMARY KEY (run_id, condition, trial, sample, frame)
);
CREATE TABLE IF NOT EXISTS events (
    {event_key}run_id  TEXT NOT NULL,
    time    TEXT NOT NULL,
    kind    TEXT NOT NULL,
    message TEXT NOT NULL
);
CREATE INDEX IF NOT EXISTS samples_order ON samples (run_id, condition_index, trial, sample_index);
"""

#: Statements that take a store from version N-1 to N, keyed by N (applied in order, in the
#: transaction that opens the store; every new store goes through them too).
MIGRATIONS: dict[int, tuple[str, ...]] = {
    2: ("CREATE INDEX IF NOT EXISTS events_run ON events (run_id)",),
}

#: The version-1 tables as SQLite creates them (events in rowid order). The seed column is
#: BIGINT for PostgreSQL's sake (SQLite's INTEGER is 64-bit anyway).
SQLITE_SCHEMA = SCHEMA.replace("{event_key}", "")


class StoreError(InputError):
    """The store cannot be opened or is not a seeprobe store (bad input: exit 2)."""


class StoreUnavailable(StoreError):
    """The store's server cannot be reached, or went away (a runtime fault: exit 1)."""

    exit_code = 1


class RunNotFound(StoreError):
    """No run with that id in the store."""


class DuplicateSample(StoreError):
    """A sample that is already stored was committed again (append-only)."""


def default_store() -> str:
    """``$SEEPROBE_STORE``, else ``seeprobe-runs.sqlite`` in the current folder: a file path
    or a ``postgresql://`` URL."""
    return os.environ.get("SEEPROBE_STORE") or "seeprobe-runs.sqlite"


def now_iso() -> str:
    """The current UTC time as ISO 8601 with seconds."""
    return datetime.now(UTC).isoformat(timespec="milliseconds")


def _dumps(obj: Any) -> str:
    """JSON with NaN/inf stored as null (a failed value is missing, not a number)."""
    return json.dumps(jsonable(obj), allow_nan=False, separators=(",", ":"))


def _dumps_or_none(obj: Any) -> str | None:
    return None if obj is None else _dumps(obj)


def _loads(text: str | None) -> Any:
    return None if text is None else json.loads(text)


#: A running run counts as stale after at least this long without a sample.
STALE_FLOOR_S = 60.0
#: ... and at least this long when an operator performs the trials (driver: manual).
STALE_FLOOR_MANUAL_S = 900.0


def allowed_gap_s(protocol_yaml: str, mean_step_s: float | None) -> float:
    """Seconds a running run may go without a sample: ten of its mean step times, at least
    two device timeouts (a step may wait that long on a controller) plus the commanded
    motion time, and at least a minute (a quarter of an hour for an operator's trials).

    Examples
    --------
    >>> allowed_gap_s("device: {timeout_s: 10.0, duration_s: 3.0}", 0.5)
    60.0
    >>> allowed_gap_s("device: {driver: simulated, timeout_s: 40}", 0.5)
    80.0
    >>> allowed_gap_s("device: {timeout_s: 10}", 20.0)
    200.0
    """
    try:
        device = (yaml.safe_load(protocol_yaml or "") or {}).get("device") or {}
    except (yaml.YAMLError, AttributeError):
        device = {}
    if not isinstance(device, dict):
        device = {}
    floor = STALE_FLOOR_MANUAL_S if device.get("driver") == "manual" else STALE_FLOOR_S
    step_s = 2 * _number(device.get("timeout_s"), 10.0) + _number(device.get("duration_s"), 0.0)
    return max(floor, step_s, 10 * mean_step_s if mean_step_s else 0.0)


def _number(value: Any, default: float) -> float:
    return float(value) if isinstance(value, (int, float)) and math.isfinite(value) else default


def _seconds_between(earlier_iso: str, later_iso: str) -> float:
    return (datetime.fromisoformat(later_iso) - datetime.fromisoformat(earlier_iso)).total_seconds()


@dataclass(frozen=True)
class SampleRecord:
    """One measured sample: the key, its status, its (frame-mean) values and its frames."""

    condition: str
    condition_index: int
    trial: int
    sample: str
    sample_index: int
    status: str  # "ok" | "failed"
    values: dict[str, float | None]
    nominal: dict[str, float] = field(default_factory=dict)
    reason: str | None = None
    truth: dict[str, float] | None = None
    extra: dict[str, Any] | None = None
    frames: Sequence[dict[str, Any]] = ()  # each {"status", "reason", **values}
    recorded: str | None = None

    @property
    def key(self) -> tuple[str, int, str]:
        return (self.condition, self.trial, self.sample)


@dataclass(frozen=True)
class RunRecord:
    """A run as stored: identity, status, the effective protocol and its provenance."""

    run_id: str
    protocol_name: str
    title: str
    kind: str
    status: str
    protocol_yaml: str
    protocol_hash: str
    seed: int
    planned_samples: int
    provenance: Provenance
    started: str
    ended: str | None
    samples: int = 0
    failed: int = 0
    first_sample: str | None = None  # time the first stored sample was recorded
    last_activity: str | None = None  # last sample or event (ISO 8601, UTC)

    def stale_after_s(self) -> float:
        """How long this run may go without a sample before a ``running`` status is stale:
        see :func:`allowed_gap_s`."""
        mean_step_s = None
        if self.samples >= 2 and self.first_sample and self.last_activity:
            span = _seconds_between(self.first_sample, self.last_activity)
            mean_step_s = span / (self.samples - 1)
        return allowed_gap_s(self.protocol_yaml, mean_step_s)

    def is_stale(self, now: datetime | None = None) -> bool:
        """``running``, but nothing recorded for longer than the protocol's steps allow: the
        process that ran it died (kill -9, power, a store server that went away)."""
        if self.status != "running" or not self.last_activity:
            return False
        now_text = (now or datetime.now(UTC)).isoformat(timespec="milliseconds")
        return _seconds_between(self.last_activity, now_text) > self.stale_after_s()

    def to_dict(self) -> dict[str, Any]:
        return {"run_id": self.run_id, "protocol": self.protocol_name, "title": self.title,
                "kind": self.kind, "status": self.status, "samples": self.samples,
                "failed": self.failed, "planned_samples": self.planned_samples, "seed": self.seed,
                "protocol_hash": self.protocol_hash, "started": self.started, "ended": self.ended}


class RunStore(ABC):
    """The store interface both backends share: runs, samples, frames and events.

    The queries are written once (``?`` placeholders, SQL that SQLite and PostgreSQL both
    read); a backend supplies the connection, its transactions and its error types through
    the ``_rows``/``_exec``/``_exec_many``/``_transaction`` hooks.

    Attributes
    ----------
    location : what messages name: a file path, or a server URL without its password.
    """

    location: str
    #: the column events are appended in (SQLite's rowid; a sequence on PostgreSQL)
    _EVENT_ORDER = "rowid"
    _INTEGRITY_ERRORS: tuple[type[Exception], ...] = (sqlite3.IntegrityError,)

    # -- backend hooks --------------------------------------------------------------------
    @abstractmethod
    def _rows(self, sql: str, params: Sequence[Any] = ()) -> Iterable[Mapping[str, Any]]:
        """The rows a query returns, as mappings by column name."""

    @abstractmethod
    def _exec(self, sql: str, params: Sequence[Any] = ()) -> int:
        """Run one statement; the number of rows it changed."""

    @abstractmethod
    def _exec_many(self, sql: str, rows: Sequence[Sequence[Any]]) -> None:
        """Run one statement once per row."""

    @abstractmethod
    def _transaction(self) -> AbstractContextManager[None]:
        """A context in which every statement commits together or not at all."""

    @abstractmethod
    def close(self) -> None:
        """Release the connection."""

    def __enter__(self) -> RunStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- schema ---------------------------------------------------------------------------
    def _create_and_migrate(self, schema: str) -> None:
        """Create the version-1 tables where missing, then apply the migrations up to
        :data:`SCHEMA_VERSION` (inside the caller's transaction)."""
        for statement in _statements(schema):
            self._exec(statement)
        self._exec("INSERT INTO meta (key, value) VALUES ('schema_version', '1')"
                   " ON CONFLICT (key) DO NOTHING")
        version = self.schema_version()
        for target in range(version + 1, SCHEMA_VERSION + 1):
            for statement in MIGRATIONS[target]:
                self._exec(statement)
            self._exec("UPDATE meta SET value = ? WHERE key = 'schema_version'", (str(target),))

    def schema_version(self) -> int:
        """The schema version recorded in the store's ``meta`` table; a version newer than
        this seeprobe knows is refused (:class:`StoreError`), before anything is written."""
        (row,) = self._rows("SELECT value FROM meta WHERE key = 'schema_version'")
        version = int(row["value"])
        if version > SCHEMA_VERSION:
            raise StoreError(f"{self.location}: store schema version {version} is newer than this"
                             f" seeprobe reads ({SCHEMA_VERSION}): upgrade seeprobe")
        return version

    # -- runs -----------------------------------------------------------------------------
    def create_run(self, run_id: str, *, protocol_name: str, title: str, kind: str,
                   protocol_yaml: str, protocol_hash: str, seed: int, planned_samples: int,
                   provenance: Provenance) -> None:
        with self._transaction():
            self._exec(
                "INSERT INTO runs (run_id, protocol_name, title, kind, status, protocol_yaml,"
                " protocol_hash, seed, planned_samples, provenance, started)"
                " VALUES (?, ?, ?, ?, 'running', ?, ?, ?, ?, ?, ?)",
                (run_id, protocol_name, title, kind, protocol_yaml, protocol_hash, seed,
                 planned_samples, _dumps(provenance.to_dict()), now_iso()),
            )
            self._event(run_id, "created", f"planned {planned_samples} samples")

    def set_status(self, run_id: str, status: str, message: str = "") -> None:
        ended = None if status == "running" else now_iso()
        with self._transaction():
            changed = self._exec(
                "UPDATE runs SET status = ?, ended = ? WHERE run_id = ?", (status, ended, run_id)
            )
            if changed == 0:
                raise RunNotFound(f"no run {run_id!r} in {self.location}")
            self._event(run_id, status, message)

    def update_provenance(self, run_id: str, change: Callable[[Provenance], Provenance]
                          ) -> Provenance:
        """Replace the run's provenance by ``change(provenance)`` (the devices a session
        opened, a resume, the last analysis); return the new one."""
        new = change(self.get_run(run_id).provenance)
        with self._transaction():
            self._exec("UPDATE runs SET provenance = ? WHERE run_id = ?",
                       (_dumps(new.to_dict()), run_id))
        return new

    def log_event(self, run_id: str, kind: str, message: str) -> None:
        with self._transaction():
            self._event(run_id, kind, message)

    def events(self, run_id: str) -> list[dict[str, str]]:
        rows = self._rows(
            f"SELECT time, kind, message FROM events WHERE run_id = ? ORDER BY {self._EVENT_ORDER}",
            (run_id,),
        )
        return [dict(r) for r in rows]

    def get_run(self, run_id: str) -> RunRecord:
        rows = list(self._rows(f"SELECT {_RUN_COLUMNS} FROM runs r WHERE r.run_id = ?", (run_id,)))
        if not rows:
            raise RunNotFound(f"no run {run_id!r} in store {self.location}")
        return _run_record(rows[0])

    def list_runs(self) -> list[RunRecord]:
        rows = self._rows(f"SELECT {_RUN_COLUMNS} FROM runs r ORDER BY r.started, r.run_id")
        return [_run_record(r) for r in rows]

    def resolve_run_id(self, ref: str) -> str:
        """The run id ``ref`` names: itself, ``latest`` (the last run started, but for a
        failed run that holds no sample: ``runs`` hides those), or the one run id it is a
        prefix of. Raises :class:`RunNotFound` (also when ambiguous)."""
        if ref == "latest":
            rows = list(self._rows(
                "SELECT run_id FROM runs r WHERE r.status != 'failed' OR EXISTS (SELECT 1 FROM"
                " samples s WHERE s.run_id = r.run_id) ORDER BY started DESC, run_id DESC"
                " LIMIT 1"))
            if not rows:
                raise RunNotFound(f"no runs in store {self.location} (latest)")
            return rows[0]["run_id"]
        if list(self._rows("SELECT run_id FROM runs WHERE run_id = ?", (ref,))):
            return ref
        matches = sorted(r["run_id"] for r in self._rows(
            "SELECT run_id FROM runs WHERE substr(run_id, 1, ?) = ? LIMIT 6", (len(ref), ref)))
        if len(matches) == 1 and ref:
            return matches[0]
        if not matches:
            raise RunNotFound(f"no run {ref!r} in store {self.location}")
        shown = ", ".join(matches[:5]) + (", ..." if len(matches) > 5 else "")
        raise RunNotFound(f"run id prefix {ref!r} is ambiguous in store {self.location}: {shown}")

    # -- samples --------------------------------------------------------------------------
    def commit_sample(self, run_id: str, record: SampleRecord) -> None:
        """Store one sample and its frames in a single transaction (all or nothing)."""
        sample_row = (run_id, record.condition, record.condition_index, record.trial, record.sample,
                      record.sample_index, record.status, record.reason, _dumps(record.values),
                      _dumps(record.nominal), _dumps_or_none(record.truth),
                      _dumps_or_none(record.extra), record.recorded or now_iso())
        frame_rows = [
            (run_id, record.condition, record.trial, record.sample, i + 1, f.get("status", "ok"),
             f.get("reason"), _dumps({k: v for k, v in f.items() if k not in ("status", "reason")}))
            for i, f in enumerate(record.frames)
        ]
        try:
            self._insert_sample(sample_row, frame_rows)
        except self._INTEGRITY_ERRORS as exc:
            raise DuplicateSample(
                f"sample {record.key} of run {run_id} is already stored ({_first_line(exc)})"
            ) from None

    def _insert_sample(self, sample_row: Sequence[Any], frame_rows: Sequence[Sequence[Any]]) -> None:
        """The rows of one sample, atomically (a backend may do it in one statement)."""
        with self._transaction():
            self._exec(INSERT_SAMPLE, sample_row)
            self._exec_many(INSERT_FRAME, frame_rows)

    def stored_keys(self, run_id: str) -> set[tuple[str, int, str]]:
        rows = self._rows("SELECT condition, trial, sample FROM samples WHERE run_id = ?", (run_id,))
        return {(r["condition"], r["trial"], r["sample"]) for r in rows}

    def iter_samples(self, run_id: str) -> Iterator[SampleRecord]:
        """Samples in plan order (condition, trial, sample), without their frames."""
        rows = self._rows(
            "SELECT * FROM samples WHERE run_id = ? ORDER BY condition_index, trial, sample_index",
            (run_id,),
        )
        for r in rows:
            yield SampleRecord(
                **{c: r[c] for c in ("condition", "condition_index", "trial", "sample",
                                     "sample_index", "status", "reason", "recorded")},
                values=json.loads(r["values_json"]), nominal=json.loads(r["nominal_json"]),
                truth=_loads(r["truth_json"]), extra=_loads(r["extra_json"]))

    def iter_frames(self, run_id: str) -> Iterator[dict[str, Any]]:
        """Frames in plan order as flat dicts (key, frame number, status, values)."""
        rows = self._rows(
            "SELECT f.*, s.condition_index, s.sample_index FROM frames f JOIN samples s"
            " USING (run_id, condition, trial, sample) WHERE f.run_id = ?"
            " ORDER BY s.condition_index, f.trial, s.sample_index, f.frame",
            (run_id,),
        )
        for r in rows:
            # the stored columns but run_id and values_json, then the values themselves
            yield {**{c: r[c] for c in FRAME_COLUMNS[1:-1]}, **json.loads(r["values_json"])}

    # -- whole runs (store copy) ----------------------------------------------------------
    def dump_run(self, run_id: str) -> RunDump:
        """Every stored row of a run as it is stored (JSON columns as their text)."""
        runs = list(self._rows(f"SELECT {', '.join(RUN_COLUMNS)} FROM runs WHERE run_id = ?",
                               (run_id,)))
        if not runs:
            raise RunNotFound(f"no run {run_id!r} in store {self.location}")

        def table(name: str, columns: Sequence[str], order: str) -> tuple[dict[str, Any], ...]:
            rows = self._rows(f"SELECT {', '.join(columns)} FROM {name} WHERE run_id = ?"
                              f" ORDER BY {order}", (run_id,))
            return tuple(dict(r) for r in rows)

        # samples and frames sorted here: a server's text collation may order keys differently
        key = _sample_key
        return RunDump(
            run=dict(runs[0]),
            samples=tuple(sorted(table("samples", SAMPLE_COLUMNS, "condition_index"), key=key)),
            frames=tuple(sorted(table("frames", FRAME_COLUMNS, "frame"),
                                key=lambda f: (*key(f), f["frame"]))),
            events=table("events", EVENT_COLUMNS, self._EVENT_ORDER),
        )

    def load_run(self, dump: RunDump, *, held: RunDump | None = None) -> None:
        """Insert a run exported by :meth:`dump_run` with all its rows, in one transaction;
        with ``held`` (an earlier state of the same run this store holds, see
        :meth:`RunDump.continues`) only the rows it lacks, and the run's status, end and
        provenance as ``dump`` has them."""

        def insert(name: str, columns: Sequence[str], rows: Sequence[dict[str, Any]]) -> None:
            if rows:
                self._exec_many(f"INSERT INTO {name} ({', '.join(columns)})"
                                f" VALUES ({', '.join('?' * len(columns))})",
                                [[r[c] for c in columns] for r in rows])

        new = dump.rows_after(held) if held is not None else dump
        try:
            with self._transaction():
                if held is None:
                    insert("runs", RUN_COLUMNS, [dump.run])
                else:
                    self._exec("UPDATE runs SET status = ?, ended = ?, provenance = ?"
                               " WHERE run_id = ?", (dump.run["status"], dump.run["ended"],
                                                     dump.run["provenance"], dump.run["run_id"]))
                insert("samples", SAMPLE_COLUMNS, new.samples)
                insert("frames", FRAME_COLUMNS, new.frames)
                insert("events", EVENT_COLUMNS, new.events)
        except self._INTEGRITY_ERRORS as exc:
            raise DuplicateSample(f"run {dump.run['run_id']} is already in {self.location}"
                                  f" ({_first_line(exc)})") from None

    # -- helpers --------------------------------------------------------------------------
    def _event(self, run_id: str, kind: str, message: str) -> None:
        self._exec("INSERT INTO events (run_id, time, kind, message) VALUES (?, ?, ?, ?)",
                   (run_id, now_iso(), kind, message))


RUN_COLUMNS = ("run_id", "protocol_name", "title", "kind", "status", "protocol_yaml",
               "protocol_hash", "seed", "planned_samples", "provenance", "started", "ended")
SAMPLE_COLUMNS = ("run_id", "condition", "condition_index", "trial", "sample", "sample_index",
                  "status", "reason", "values_json", "nominal_json", "truth_json", "extra_json",
                  "recorded")
FRAME_COLUMNS = ("run_id", "condition", "trial", "sample", "frame", "status", "reason",
                 "values_json")
EVENT_COLUMNS = ("run_id", "time", "kind", "message")
INSERT_SAMPLE = (f"INSERT INTO samples ({', '.join(SAMPLE_COLUMNS)})"
                 f" VALUES ({', '.join('?' * len(SAMPLE_COLUMNS))})")
INSERT_FRAME = (f"INSERT INTO frames ({', '.join(FRAME_COLUMNS)})"
                f" VALUES ({', '.join('?' * len(FRAME_COLUMNS))})")

_RUN_COLUMNS = (
    "r.*, (SELECT COUNT(*) FROM samples s WHERE s.run_id = r.run_id) AS n_samples,"
    " (SELECT COUNT(*) FROM samples s WHERE s.run_id = r.run_id AND s.status = 'failed')"
    " AS n_failed,"
    " (SELECT MIN(recorded) FROM samples s WHERE s.run_id = r.run_id) AS first_sample,"
    " (SELECT MAX(recorded) FROM samples s WHERE s.run_id = r.run_id) AS last_sample,"
    " (SELECT MAX(time) FROM events e WHERE e.run_id = r.run_id) AS last_event"
)


def _run_record(row: Mapping[str, Any]) -> RunRecord:
    activity = [t for t in (row["last_sample"], row["last_event"]) if t]
    return RunRecord(**{c: row[c] for c in RUN_COLUMNS if c != "provenance"},
                     provenance=Provenance.from_dict(json.loads(row["provenance"])),
                     samples=row["n_samples"], failed=row["n_failed"],
                     first_sample=row["first_sample"],
                     last_activity=max(activity) if activity else row["started"])


@dataclass(frozen=True)
class RunDump:
    """A run's rows as stored (``runs``, ``samples``, ``frames``, ``events``): what
    ``store copy`` moves, and compares to tell a copy already made from a different run."""

    run: dict[str, Any]
    samples: tuple[dict[str, Any], ...]
    frames: tuple[dict[str, Any], ...]
    events: tuple[dict[str, Any], ...]

    def continues(self, earlier: RunDump) -> bool:
        """Whether this run is ``earlier`` carried on (resumed, completed): the same run,
        every sample and frame of ``earlier`` here unchanged, its events the first of ours.
        Only status, end time and provenance (resumes are noted there) may differ."""
        if any(earlier.run[c] != self.run[c] for c in RUN_COLUMNS
               if c not in ("status", "ended", "provenance")):
            return False
        if self.events[:len(earlier.events)] != earlier.events:
            return False
        ours = {_sample_key(r): r for r in self.samples}
        our_frames = {(*_sample_key(r), r["frame"]): r for r in self.frames}
        return (all(ours.get(_sample_key(r)) == r for r in earlier.samples)
                and all(our_frames.get((*_sample_key(r), r["frame"])) == r
                        for r in earlier.frames))

    def rows_after(self, earlier: RunDump) -> RunDump:
        """The samples, frames and events this run has beyond ``earlier``."""
        have = {_sample_key(r) for r in earlier.samples}
        return RunDump(run=self.run,
                       samples=tuple(r for r in self.samples if _sample_key(r) not in have),
                       frames=tuple(r for r in self.frames if _sample_key(r) not in have),
                       events=self.events[len(earlier.events):])


_sample_key = itemgetter("condition", "trial", "sample")


def _statements(script: str) -> list[str]:
    """The statements of a schema script (none of them holds a ``;`` in a literal).

    Examples
    --------
    >>> _statements("CREATE TABLE a (x INT); CREATE INDEX i ON a (x);")
    ['CREATE TABLE a (x INT)', 'CREATE INDEX i ON a (x)']
    """
    return [s.strip() for s in script.split(";") if s.strip()]


def _first_line(exc: BaseException) -> str:
    """An exception's message on one line (drivers' messages span several).

    Examples
    --------
    >>> _first_line(ValueError("refused\\n\\tIs the server running?"))
    'refused'
    """
    text = str(exc).strip()
    return text.splitlines()[0].strip() if text else type(exc).__name__


class Store(RunStore):
    """A seeprobe run store in one SQLite file (the embedded default).

    Parameters
    ----------
    path : path of the SQLite file; created with its schema when missing.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.location = str(self.path)
        if self.path.is_dir():
            raise StoreError(f"{self.path}: is a directory, expected a store file")
        if self.path.exists():
            with self.path.open("rb") as fh:
                head = fh.read(16)
            if head and not head.startswith(b"SQLite format 3"):
                raise StoreError(f"{self.path}: is not a seeprobe store (not an SQLite file)")
        elif not self.path.parent.is_dir() and str(self.path.parent):
            raise StoreError(f"{self.path}: folder {self.path.parent} does not exist")
        try:
            self._db = sqlite3.connect(self.path, timeout=30, isolation_level=None)
            self._db.row_factory = sqlite3.Row
            self._check_foreign()  # before WAL mode, which would persist in another's file
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")  # WAL: durable at checkpoint, never corrupt
            self._db.execute("PRAGMA foreign_keys=ON")
            with self._transaction():
                self._create_and_migrate(SQLITE_SCHEMA)
        except sqlite3.DatabaseError as exc:
            raise StoreError(f"{self.path}: cannot be used as a store ({exc})") from None

    def _check_foreign(self) -> None:
        """Refuse another program's SQLite file rather than add tables to it (or fail on
        its own ``runs`` table)."""
        tables = {r[0] for r in self._db.execute(
            "SELECT name FROM sqlite_master WHERE type = 'table'")}
        if not tables:
            return  # a new (or empty) file: the schema is created
        if "meta" not in tables:  # the schema's first table (a store being created has it)
            self._db.close()
            raise StoreError(f"{self.path}: is not a seeprobe store (an SQLite file with other "
                             f"tables: {', '.join(sorted(tables)[:5])})")

    def close(self) -> None:
        self._db.close()

    def _rows(self, sql: str, params: Sequence[Any] = ()) -> Iterable[sqlite3.Row]:
        return self._db.execute(sql, params)

    def _exec(self, sql: str, params: Sequence[Any] = ()) -> int:
        return self._db.execute(sql, params).rowcount

    def _exec_many(self, sql: str, rows: Sequence[Sequence[Any]]) -> None:
        self._db.executemany(sql, rows)

    def _transaction(self) -> _Transaction:
        return _Transaction(self._db)


class _Transaction:
    """``BEGIN IMMEDIATE`` ... ``COMMIT``, rolled back on any exception, ``KeyboardInterrupt``
    included: a Ctrl-C (or the SIGTERM that ends a run like one) must leave the connection
    usable, so that the runner can mark the run interrupted. The sample whose COMMIT did not
    run is not stored (all or nothing); resume measures it again.

    Python raises a signal's exception at the next bytecode after the C call it arrived in,
    so it can land just after ``BEGIN`` returns or just before ``COMMIT`` or ``ROLLBACK``
    runs: a transaction the last context abandoned that way is rolled back when the next one
    begins (no store method nests transactions; SQLite refuses nesting anyway).
    """

    def __init__(self, db: sqlite3.Connection):
        self.db = db

    def __enter__(self) -> None:
        self._rollback_if_open()  # one abandoned by an interrupt: nothing in it was committed
        try:
            self.db.execute("BEGIN IMMEDIATE")
        except BaseException:
            self._rollback_if_open()
            raise

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        try:
            if exc_type is None:
                try:
                    self.db.execute("COMMIT")
                except sqlite3.OperationalError as err:  # e.g. disk full
                    raise StoreError(f"cannot commit to the store: {err}") from None
        finally:  # an exception in the body, a failed COMMIT, or a Ctrl-C during either
            self._rollback_if_open()

    def _rollback_if_open(self) -> None:
        if self.db.in_transaction:
            self.db.execute("ROLLBACK")
