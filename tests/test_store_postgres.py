"""The PostgreSQL backend against a real server started for this module (initdb + pg_ctl).

Same seeds give the same exports as SQLite, runs write at once, kill -9 and a server that
goes away mid-run both resume to exactly the planned samples, and ``store copy`` moves runs
between the backends. Skipped, with the reason, only where no server binaries exist.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import signal
import subprocess
import sys
import time
from datetime import datetime, timedelta
from pathlib import Path

import pytest
from pg_server import PgCluster, free_port, why_unavailable

from seeprobe.api import load_protocol, runner
from seeprobe.cli import main
from seeprobe.conventions import Provenance
from seeprobe.store import SCHEMA_VERSION, Store, StoreError, open_store
from seeprobe.store.db import SQLITE_SCHEMA, _statements

REPO = Path(__file__).resolve().parents[1]
NXT = str(REPO / "protocols" / "nxt-arcs.yaml")
#: long enough that a kill or a server stop lands mid-run (1200 samples, ~1.5 s of sampling)
LONG = ["measurement=ideal", "repeats=200", "frames=5"]
_names = itertools.count()


@pytest.fixture(scope="module")
def cluster():
    reason = why_unavailable()
    if reason:
        pytest.skip(reason)
    server = PgCluster()
    try:
        server.start()
        yield server
    finally:
        server.remove()


@pytest.fixture
def pg_url(cluster) -> str:
    """A fresh, empty database on the module's server."""
    return cluster.create_database(f"t{next(_names)}")


@pytest.fixture(params=["sqlite", "postgresql"])
def any_store(request, tmp_path):
    """A fresh store on each backend."""
    if request.param == "sqlite":
        target = str(tmp_path / "runs.sqlite")
    else:
        target = request.getfixturevalue("pg_url")
    with open_store(target) as store:
        yield store


def cli(capsys, *args: str) -> tuple[int, str, str]:
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def seeprobe(*args: str) -> list[str]:
    return [sys.executable, "-m", "seeprobe", *args]


def run_cmd(store: str, overrides: list[str], *extra: str) -> list[str]:
    sets = [x for o in overrides for x in ("--set", o)]
    return seeprobe("run", NXT, "--store", store, *sets, *extra)


def count_samples(url: str) -> int:
    import psycopg

    try:
        with psycopg.connect(url, connect_timeout=2) as conn:
            return conn.execute("SELECT COUNT(*) FROM samples").fetchone()[0]
    except psycopg.Error:
        return 0  # schema not created yet, or the server is down


def wait_for_samples(url: str, proc: subprocess.Popen, n: int) -> None:
    deadline = time.monotonic() + 90
    while count_samples(url) < n and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.01)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The LONG protocol run without interruption into SQLite: (store path, run id)."""
    path = tmp_path_factory.mktemp("ref") / "ref.sqlite"
    with Store(path) as store:
        run_id = runner(load_protocol(NXT, LONG), store).start().run_id
    return str(path), run_id


def export(capsys, store: str, run_id: str, *flags: str) -> str:
    code, out, err = cli(capsys, "export", run_id, "--store", store, *flags)
    assert code == 0, err
    return out


def test_two_runs_at_once_export_like_sqlite_with_the_same_seeds(capsys, pg_url, tmp_path):
    settings = ["measurement=ideal", "repeats=10", "frames=5"]
    procs = {seed: subprocess.Popen(run_cmd(pg_url, settings, "--seed", str(seed), "--json"),
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for seed in (11, 12)}  # two writers at once on a fresh database (schema too)
    ids = {}
    for seed in (11, 12):  # meanwhile, the same seeds into SQLite files
        sqlite = str(tmp_path / f"s{seed}.sqlite")
        with Store(sqlite) as store:
            ids[seed, sqlite] = runner(load_protocol(NXT, [*settings, f"seed={seed}"]),
                                       store).start().run_id
    for seed, proc in procs.items():
        out, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, err
        ids[seed, pg_url] = json.loads(out)["run_id"]
    exports = {key: export(capsys, key[1], rid) for key, rid in ids.items()}
    frames = {key: export(capsys, key[1], rid, "--frames") for key, rid in ids.items()}
    for seed in (11, 12):
        sqlite = str(tmp_path / f"s{seed}.sqlite")
        assert exports[seed, pg_url] == exports[seed, sqlite]
        assert frames[seed, pg_url] == frames[seed, sqlite]
        assert len(exports[seed, pg_url].splitlines()) == 1 + 3 * 10 * 2
    assert exports[11, pg_url] != exports[12, pg_url]  # the comparison can fail
    code, out, _ = cli(capsys, "runs", "--store", pg_url, "--json")
    runs = json.loads(out)
    assert code == 0 and sorted(r["run_id"] for r in runs) == sorted([ids[11, pg_url], ids[12, pg_url]])
    assert all(r["status"] == "completed" and r["samples"] == 60 and not r["stale"] for r in runs)


def _assert_resumed_equals_reference(capsys, url: str, reference, planned: int = 1200) -> None:
    with open_store(url) as store:
        (run,) = store.list_runs()
        assert run.status == "completed" and run.samples == planned
        keys = [(s.condition, s.trial, s.sample) for s in store.iter_samples(run.run_id)]
    assert len(keys) == len(set(keys)) == planned, "no sample doubled"
    ref_store, ref_id = reference
    assert export(capsys, url, run.run_id) == export(capsys, ref_store, ref_id)


def test_sigkill_mid_run_then_resume_gives_exactly_the_plan(capsys, pg_url, reference):
    proc = subprocess.Popen(run_cmd(pg_url, LONG), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    wait_for_samples(pg_url, proc, 50)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    stored = count_samples(pg_url)
    assert 0 < stored < 1200, "the kill must land mid-run"
    with open_store(pg_url) as store:
        (run,) = store.list_runs()
    assert run.status == "running" and run.samples == stored  # killed: nobody could mark it
    subprocess.run(run_cmd(pg_url, LONG, "--resume", run.run_id), check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=120)
    _assert_resumed_equals_reference(capsys, pg_url, reference)


def test_server_stopped_mid_run_exits_1_keeps_samples_then_resumes(capsys, cluster, pg_url,
                                                                   reference):
    proc = subprocess.Popen(run_cmd(pg_url, LONG), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    wait_for_samples(pg_url, proc, 50)
    seen = count_samples(pg_url)
    cluster.stop("fast")  # connected clients are cut off
    try:
        _, err = proc.communicate(timeout=60)
    finally:
        cluster.start()
    assert proc.returncode == 1, err
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert last.startswith("seeprobe: error: run ") and "127.0.0.1" in last and "--resume" in last
    with open_store(pg_url) as store:
        (run,) = store.list_runs()
    # 'failed' could not be written to a server that was gone: the run stays running
    assert run.status == "running" and seen <= run.samples < 1200
    last_seen = datetime.fromisoformat(run.last_activity)
    assert not run.is_stale(last_seen + timedelta(seconds=5))
    assert run.is_stale(last_seen + timedelta(seconds=run.stale_after_s() + 1))
    code, out, _ = cli(capsys, "runs", "--store", pg_url, "--json")
    assert code == 0 and json.loads(out)[0]["status"] == "running"
    subprocess.run(run_cmd(pg_url, LONG, "--resume", run.run_id), check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=120)
    _assert_resumed_equals_reference(capsys, pg_url, reference)


def test_password_is_never_printed_nor_stored(capsys, cluster, monkeypatch):
    url = cluster.create_database("creds").replace("postgres@", "postgres:s3cretpw@")
    monkeypatch.setenv("PGPASSWORD", "s3cretpw")  # trust auth: accepted, unused
    code, out, err = cli(capsys, "run", NXT, "--store", url, "--set", "measurement=ideal",
                         "--set", "repeats=1", "--json")
    assert code == 0, err
    monkeypatch.setenv("SEEPROBE_STORE", url)  # the environment names the server as well
    code2, out2, err2 = cli(capsys, "runs")
    assert code2 == 0 and "127.0.0.1" in out2
    with open_store(url) as store:
        (run,) = store.list_runs()
        stored = json.dumps(dataclasses.asdict(store.dump_run(run.run_id)))
        assert "s3cretpw" not in store.location
    assert "s3cretpw" not in stored + out + err + out2 + err2


def test_store_copy_sqlite_to_server_and_back(capsys, pg_url, tmp_path):
    rig = str(tmp_path / "rig.sqlite")
    with Store(rig) as store:
        ids = [runner(load_protocol(NXT, ["measurement=ideal", "repeats=2", f"seed={s}",
                                          "frames=3"]), store).start().run_id for s in (1, 2)]
    code, out, err = cli(capsys, "store", "copy", rig, pg_url, "--json")
    assert code == 0, err
    assert json.loads(out) == {"copied": ids, "extended": [], "unchanged": [],
                              "samples_copied": 24}
    for rid in ids:
        assert export(capsys, pg_url, rid, "--frames") == export(capsys, rig, rid, "--frames")
    assert export(capsys, pg_url, "latest") == export(capsys, rig, ids[1])
    code, out, _ = cli(capsys, "store", "copy", rig, pg_url, "--json")  # a day later, again
    assert code == 0 and json.loads(out)["copied"] == [] and json.loads(out)["unchanged"] == ids
    back = str(tmp_path / "back.sqlite")
    code, _, err = cli(capsys, "store", "copy", pg_url, back, ids[1][:-2])  # a unique prefix
    assert code == 0, err
    with Store(rig) as a, Store(back) as b:
        assert [r.run_id for r in b.list_runs()] == [ids[1]]
        assert a.dump_run(ids[1]) == b.dump_run(ids[1])  # every row, events and provenance too
    other = str(tmp_path / "other-rig.sqlite")  # another rig made a different run, same id
    with Store(other) as store:
        runner(load_protocol(NXT, ["measurement=ideal", "repeats=2", "seed=9", "frames=3"]),
               store).start(run_id=ids[0])
    code, _, err = cli(capsys, "store", "copy", other, pg_url)
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert ids[0] in err and "different" in err and "nothing copied" in err
    with open_store(pg_url) as store:
        assert store.get_run(ids[0]).seed == 1


def test_store_copy_carries_on_a_run_pushed_while_it_ran(capsys, pg_url, tmp_path):
    from seeprobe.store import RunDump

    rig = str(tmp_path / "rig.sqlite")
    with Store(rig) as store:
        run_id = runner(load_protocol(NXT, ["measurement=ideal", "repeats=3", "frames=2"]),
                        store).start().run_id
        full = store.dump_run(run_id)
    first = {(r["condition"], r["trial"], r["sample"]) for r in full.samples[:5]}

    def earlier(samples) -> RunDump:  # what the server got when the rig pushed mid-run
        return RunDump(run={**full.run, "status": "running", "ended": None}, samples=samples,
                       frames=tuple(f for f in full.frames
                                    if (f["condition"], f["trial"], f["sample"]) in first),
                       events=full.events[:2])

    with open_store(pg_url) as store:
        store.load_run(earlier(full.samples[:5]))
    code, out, err = cli(capsys, "store", "copy", rig, pg_url, "--json")
    assert code == 0, err
    assert json.loads(out) == {"copied": [], "extended": [run_id], "unchanged": [],
                               "samples_copied": 18 - 5}
    with open_store(pg_url) as store:
        assert store.dump_run(run_id) == full
    # an earlier state whose sample differs is not this run carried on: refused
    altered = str(tmp_path / "altered.sqlite")
    with Store(altered) as store:
        store.load_run(earlier((*full.samples[:4], {**full.samples[4], "values_json": "{}"})))
    code, _, err = cli(capsys, "store", "copy", rig, altered)
    assert code == 2 and "different" in err
    with Store(altered) as store:
        assert store.get_run(run_id).samples == 5


def test_migration_from_version_1_and_newer_versions_refused(cluster, tmp_path):
    from seeprobe.store.postgres import PG_SCHEMA

    for target, schema in ((str(tmp_path / "v1.sqlite"), SQLITE_SCHEMA),
                           (cluster.create_database("v1"), PG_SCHEMA)):
        _write_version_1(target, schema)
        with open_store(target) as store:
            assert store.schema_version() == SCHEMA_VERSION == 2
            assert [r.run_id for r in store.list_runs()] == ["old-run"]
            assert _has_events_index(store)
            store._exec("UPDATE meta SET value = '99' WHERE key = 'schema_version'")
        with pytest.raises(StoreError, match="schema version 99 is newer"):
            open_store(target)


def _write_version_1(target: str, schema: str) -> None:
    """A store as seeprobe wrote it before version 2, holding one run."""
    import sqlite3

    import psycopg

    ddl = [*_statements(schema), "INSERT INTO meta VALUES ('schema_version', '1')",
           "INSERT INTO runs VALUES ('old-run', 'p', 't', 'k', 'completed', '', 'h', 1, 0, '{}',"
           " '2026-01-01T00:00:00.000+00:00', NULL)"]
    conn = psycopg.connect(target, autocommit=True) if "://" in target else sqlite3.connect(target)
    for statement in ddl:
        conn.execute(statement)
    if not isinstance(conn, psycopg.Connection):
        conn.commit()
    conn.close()


def _has_events_index(store) -> bool:
    if isinstance(store, Store):
        rows = store._rows("SELECT name FROM sqlite_master WHERE type = 'index'")
        return "events_run" in {r["name"] for r in rows}
    rows = store._rows("SELECT indexname FROM pg_indexes WHERE tablename = 'events'")
    return "events_run" in {r["indexname"] for r in rows}


def test_run_id_resolution_on_both_backends(any_store):
    for run_id, started in (("nxt-a-1", "2026-01-01"), ("nxt-a-2", "2026-01-02"),
                            ("youbot-1", "2026-01-03")):
        any_store.create_run(run_id, protocol_name="p", title="t", kind="k", protocol_yaml="",
                             protocol_hash="h", seed=2**62, planned_samples=1, provenance=Provenance())
        any_store._exec("UPDATE runs SET started = ? WHERE run_id = ?", (started, run_id))
    assert any_store.resolve_run_id("latest") == "youbot-1"
    assert any_store.resolve_run_id("nxt-a-1") == "nxt-a-1"
    assert any_store.resolve_run_id("you") == "youbot-1"
    assert any_store.get_run("nxt-a-1").seed == 2**62  # 64-bit seeds on both
    with pytest.raises(StoreError, match="ambiguous.*nxt-a-1, nxt-a-2"):
        any_store.resolve_run_id("nxt-a")
    with pytest.raises(StoreError, match="no run 'zz'"):
        any_store.resolve_run_id("zz")


def test_unreachable_server_is_one_line_exit_1(capsys, tmp_path):
    url = f"postgresql://rig:s3cretpw@127.0.0.1:{free_port()}/lab"  # nobody listens there
    for args in (("runs", "--store", url), ("run", NXT, "--store", url, "--set", "measurement=ideal")):
        code, out, err = cli(capsys, *args)
        assert code == 1 and err.count("\n") == 1, err
        assert "127.0.0.1" in err and "cannot be reached" in err and "s3cretpw" not in err
    code, _, err = cli(capsys, "export", "x", "--store", "postgresql://rig:s3cretpw@db:port/lab")
    assert code == 2 and "malformed" in err and "s3cretpw" not in err


def test_a_sample_is_stored_once_with_its_frames_on_both_backends(any_store):
    from seeprobe.store import DuplicateSample, SampleRecord

    any_store.create_run("r", protocol_name="p", title="t", kind="k", protocol_yaml="",
                         protocol_hash="h", seed=1, planned_samples=2, provenance=Provenance())
    first = SampleRecord(condition="c", condition_index=0, trial=1, sample="end", sample_index=0,
                         status="ok", values={"x_mm": 1.0},
                         frames=[{"x_mm": 1.0}, {"status": "failed", "reason": "no marker",
                                                 "x_mm": float("nan")}])
    any_store.commit_sample("r", first)
    again = SampleRecord(**{**first.__dict__, "values": {"x_mm": 9.0},
                            "frames": [{"x_mm": 9.0}] * 3})
    with pytest.raises(DuplicateSample):
        any_store.commit_sample("r", again)
    # all or nothing: the refused sample left no frame behind, and the store goes on
    assert [(f["status"], f["reason"], f["x_mm"]) for f in any_store.iter_frames("r")] == [
        ("ok", None, 1.0), ("failed", "no marker", None)]
    any_store.commit_sample("r", SampleRecord(**{**first.__dict__, "trial": 2}))
    assert any_store.stored_keys("r") == {("c", 1, "end"), ("c", 2, "end")}
    assert [s.values["x_mm"] for s in any_store.iter_samples("r")] == [1.0, 1.0]


def test_ctrl_c_inside_a_transaction_rolls_it_back_on_both_backends(any_store, monkeypatch):
    """A KeyboardInterrupt escaping a store transaction rolls it back (the half-written step
    is not stored), keeps what was committed, and leaves the connection usable: the runner's
    final status update must go through."""
    from seeprobe.store import SampleRecord

    any_store.create_run("r", protocol_name="p", title="t", kind="k", protocol_yaml="",
                         protocol_hash="h", seed=1, planned_samples=2, provenance=Provenance())
    first = SampleRecord(condition="c", condition_index=0, trial=1, sample="end", sample_index=0,
                         status="ok", values={"x_mm": 1.0}, frames=[{"x_mm": 1.0}])
    any_store.commit_sample("r", first)

    def ctrl_c(*args):
        raise KeyboardInterrupt

    # the sample row is written, then Ctrl-C before the rest (no frames: the same path on both)
    monkeypatch.setattr(any_store, "_exec_many", ctrl_c)
    with pytest.raises(KeyboardInterrupt):
        any_store.commit_sample("r", SampleRecord(**{**first.__dict__, "trial": 2, "frames": []}))
    # the status is updated, then Ctrl-C before its event
    monkeypatch.setattr(any_store, "_event", ctrl_c)
    with pytest.raises(KeyboardInterrupt):
        any_store.set_status("r", "completed")
    monkeypatch.undo()
    assert any_store.stored_keys("r") == {("c", 1, "end")}
    assert any_store.get_run("r").status == "running"
    any_store.set_status("r", "interrupted", "interrupted by the operator (Ctrl-C)")
    assert any_store.get_run("r").status == "interrupted"
    assert [e["kind"] for e in any_store.events("r")] == ["created", "interrupted"]

def test_a_running_run_nobody_writes_to_is_listed_stale(capsys, any_store):
    for run_id in ("dead", "alive"):
        any_store.create_run(run_id, protocol_name="p", title="t", kind="k",
                             protocol_yaml="device: {timeout_s: 10}", protocol_hash="h", seed=1,
                             planned_samples=5, provenance=Provenance())
    long_ago = (datetime.now().astimezone() - timedelta(hours=2)).isoformat(timespec="milliseconds")
    any_store._exec("UPDATE events SET time = ? WHERE run_id = 'dead'", (long_ago,))
    any_store._exec("UPDATE runs SET started = ? WHERE run_id = 'dead'", (long_ago,))
    code, out, _ = cli(capsys, "runs", "--store", any_store.location, "--json")
    assert code == 0
    assert {r["run_id"]: r["stale"] for r in json.loads(out)} == {"dead": True, "alive": False}
    code, out, _ = cli(capsys, "runs", "--store", any_store.location)
    assert code == 0 and out.count("stale") == 1


def test_a_role_that_may_only_read_and_write_rows_uses_a_store_made_by_another(cluster):
    import psycopg

    url = cluster.create_database("shared")
    with open_store(url) as store:  # the first rig creates the tables
        store.create_run("r1", protocol_name="p", title="t", kind="k", protocol_yaml="",
                         protocol_hash="h", seed=1, planned_samples=1, provenance=Provenance())
    with psycopg.connect(url, autocommit=True) as conn:
        conn.execute("CREATE ROLE rig2 LOGIN")
        conn.execute("GRANT SELECT, INSERT, UPDATE ON ALL TABLES IN SCHEMA public TO rig2")
        conn.execute("GRANT USAGE ON ALL SEQUENCES IN SCHEMA public TO rig2")
    with open_store(url.replace("postgres@", "rig2@")) as store:  # no CREATE right needed
        store.set_status("r1", "completed")
        assert [(r.run_id, r.status) for r in store.list_runs()] == [("r1", "completed")]
        assert store.location.startswith("postgresql://rig2@")
