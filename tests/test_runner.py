"""The runner and store: every sample committed once, resume equals an uninterrupted run."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from seeprobe.api import load_protocol, runner
from seeprobe.devices.base import DeviceFault
from seeprobe.kinds.diffdrive.experiment import DiffDriveExperiment
from seeprobe.store import Store, samples_table

REPO = Path(__file__).resolve().parents[1]
NXT = REPO / "protocols" / "nxt-arcs.yaml"
IDEAL = "measurement=ideal"  # the fast sensor: these tests are about the runner, not the camera
YOUBOT = REPO / "protocols" / "youbot-pick-place.yaml"


def values(table: pd.DataFrame) -> pd.DataFrame:
    return table.drop(columns=["reason"]).reset_index(drop=True)


def test_nxt_run_stores_every_sample_with_truth(store_path):
    loaded = load_protocol(NXT, [IDEAL, "repeats=4"])
    with Store(store_path) as store:
        outcome = runner(loaded, store).start()
        assert outcome.status == "completed" and outcome.samples == 3 * 4 * 2
        table = samples_table(store, outcome.run_id, truth=True)
    assert list(table.columns[:5]) == ["condition", "trial", "sample", "status", "reason"]
    assert {"x_mm", "y_mm", "theta_deg", "nominal_x_mm", "true_x_mm"} <= set(table.columns)
    end = table[table["sample"] == "end"]
    # the ideal sensor's noise is 0.3 mm: measured within a few sigma of the truth
    assert np.abs(end["x_mm"] - end["true_x_mm"]).max() < 1.5
    straight = end[end["condition"] == "straight"]
    assert (straight["theta_deg"] > 0).all(), "the right-wheel bias makes a straight run drift left"
    nominal_left = end[end["condition"] == "left"]["nominal_theta_deg"].iloc[0]
    assert nominal_left == pytest.approx(np.degrees(0.45), abs=1e-9)  # the study's 25.78 deg


def test_same_seed_same_data_other_seed_other_data(tmp_path):
    def run(seed):
        with Store(tmp_path / f"s{seed}-{time.monotonic_ns()}.sqlite") as store:
            rid = runner(load_protocol(NXT, [IDEAL, "repeats=2", f"seed={seed}"]), store).start().run_id
            return values(samples_table(store, rid))

    pd.testing.assert_frame_equal(run(5), run(5))
    assert not run(5).equals(run(6))


def test_youbot_frames_settle_and_mean(store_path):
    loaded = load_protocol(YOUBOT, ["repeats=2", "frames=30"])
    with Store(store_path) as store:
        rid = runner(loaded, store).start().run_id
        from seeprobe.store import frames_table

        frames = frames_table(store, rid)
        table = samples_table(store, rid)
    assert len(table) == 9 * 2 and len(frames) == 9 * 2 * 30
    one = frames[(frames["condition"] == "large-left") & (frames["trial"] == 1)]
    row = table[(table["condition"] == "large-left") & (table["trial"] == 1)].iloc[0]
    assert row["x_mm"] == pytest.approx(one["x_mm"].mean())
    # the release swing decays: early frames scatter further from the rest pose than late ones
    early = np.hypot(one["x_mm"].iloc[:3] - one["x_mm"].iloc[-10:].mean(),
                     one["y_mm"].iloc[:3] - one["y_mm"].iloc[-10:].mean()).mean()
    assert early > 0.3


def test_failed_measurement_is_kept_not_dropped(store_path, monkeypatch):
    from seeprobe.devices.planar import IdealPlanarSensor

    real = IdealPlanarSensor.measure

    def flaky(self, pose, n, rng):
        frames = real(self, pose, n, rng)
        if pose[0] > 600:  # the end of every run is "hidden"
            return [{"status": "failed", "reason": "robot marker hidden"} for _ in frames]
        return frames

    monkeypatch.setattr(IdealPlanarSensor, "measure", flaky)
    with Store(store_path) as store:
        outcome = runner(load_protocol(NXT, [IDEAL, "repeats=2"]), store).start()
        table = samples_table(store, outcome.run_id)
    assert outcome.status == "completed" and outcome.failed == 6 and len(table) == 12
    failed = table[table["status"] == "failed"]
    assert set(failed["reason"]) == {"robot marker hidden"} and failed["x_mm"].isna().all()


def test_device_fault_fails_run_and_resume_completes(store_path, monkeypatch):
    loaded = load_protocol(NXT, [IDEAL, "repeats=3"])
    calls = {"n": 0}
    real = DiffDriveExperiment.measure

    def faulty(self, step, seq):
        calls["n"] += 1
        if calls["n"] == 7:
            raise DeviceFault("serial line /dev/ttyUSB0 gone after G1 X10")
        return real(self, step, seq)

    monkeypatch.setattr(DiffDriveExperiment, "measure", faulty)
    with Store(store_path) as store:
        first = runner(loaded, store).start()
        assert first.status == "failed" and first.samples == 6 and "ttyUSB0" in first.message
        second = runner(loaded, store).resume(first.run_id)
        assert second.status == "completed" and second.samples == 18 and second.recorded_now == 12
        resumed = values(samples_table(store, first.run_id))
        clean = runner(loaded, store).start()
        pd.testing.assert_frame_equal(resumed, values(samples_table(store, clean.run_id)))
        assert [e["kind"] for e in store.events(first.run_id)][-2:] == ["running", "completed"]


def test_resume_needs_the_same_effective_protocol(store_path):
    from seeprobe.run import ResumeMismatch

    with Store(store_path) as store:
        rid = runner(load_protocol(NXT, [IDEAL, "repeats=1"]), store).start().run_id
        with pytest.raises(ResumeMismatch):
            runner(load_protocol(NXT, [IDEAL, "repeats=2"]), store).resume(rid)
        # the connection settings are not part of it
        runner(load_protocol(NXT, [IDEAL, "repeats=1", "device.port=/dev/ttyACM3"]), store).resume(rid)


def _count(db: Path) -> int:
    """Samples stored so far, read by a separate read-only connection (never creates the file)."""
    if not db.exists():
        return 0
    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5)
        try:
            return con.execute("SELECT COUNT(*) FROM samples").fetchone()[0]
        finally:
            con.close()
    except sqlite3.OperationalError:
        return 0


def test_sigkill_mid_run_then_resume_equals_uninterrupted(tmp_path):
    db = tmp_path / "runs.sqlite"
    overrides = ["--set", IDEAL, "--set", "repeats=150", "--set", "frames=20"]
    cmd = [sys.executable, "-m", "seeprobe", "run", str(NXT), "--store", str(db), *overrides]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while _count(db) < 100 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    stored = _count(db)
    planned = 3 * 150 * 2
    assert 0 < stored < planned, "the kill must land mid-run"
    with Store(db) as store:
        (run,) = store.list_runs()
        assert run.status == "running"  # killed: nobody could mark it
    env = {**os.environ}
    subprocess.run([*cmd, "--resume", run.run_id], check=True, env=env,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    with Store(db) as store:
        resumed, clean = store.list_runs()
        assert resumed.status == "completed" and resumed.samples == planned
        a, b = samples_table(store, resumed.run_id), samples_table(store, clean.run_id)
    assert not a.duplicated(["condition", "trial", "sample"]).any()
    pd.testing.assert_frame_equal(values(a), values(b))


def test_ctrl_c_exits_130_and_marks_interrupted(tmp_path):
    db = tmp_path / "runs.sqlite"
    cmd = [sys.executable, "-m", "seeprobe", "run", str(NXT), "--store", str(db),
           "--set", IDEAL, "--set", "repeats=200", "--set", "frames=20"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while _count(db) < 50 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    assert "--resume" in err
    with Store(db) as store:
        (run,) = store.list_runs()
        assert run.status == "interrupted" and 0 < run.samples < 1200


class _SignalAt:
    """An SQLite connection on which Ctrl-C arrives at one precise point of the ``after``-th
    sample's transaction, as Python delivers a signal: at the next bytecode after the C call
    it arrived in -- just after ``BEGIN`` returns, or at the entry of the context's exit,
    before its ``COMMIT`` runs (the sample's rows written, not committed)."""

    def __init__(self, db: sqlite3.Connection, where: str, after: int):
        self._db, self._where, self._left = db, where, after

    def execute(self, sql: str, *params):
        if sql.startswith("INSERT INTO samples"):
            self._left -= 1
        due = self._left == 0
        if due and self._where == "before COMMIT" and sql == "COMMIT":
            self._left = -1
            raise KeyboardInterrupt
        cursor = self._db.execute(sql, *params)
        if due and self._where == "after BEGIN" and sql.startswith("BEGIN"):
            self._left = -1
            raise KeyboardInterrupt
        return cursor

    def __getattr__(self, name: str):
        return getattr(self._db, name)


@pytest.mark.parametrize("where", ["before COMMIT", "after BEGIN"])
def test_ctrl_c_inside_a_store_transaction_exits_130_keeps_samples_resumes(
        tmp_path, capsys, monkeypatch, where):
    from seeprobe.cli import main

    db = tmp_path / "runs.sqlite"
    cmd = ["run", str(NXT), "--store", str(db), "--set", IDEAL, "--set", "repeats=3"]
    real_init = Store.__init__

    def interrupting(self, path):
        real_init(self, path)
        self._db = _SignalAt(self._db, where, after=7)

    monkeypatch.setattr(Store, "__init__", interrupting)
    assert main(cmd) == 130
    assert "--resume" in capsys.readouterr().err
    monkeypatch.undo()
    with Store(db) as store:
        (run,) = store.list_runs()
        # the 7th sample's COMMIT never ran: it is not stored; after BEGIN, 7 are complete
        assert run.status == "interrupted" and run.samples == (6 if where == "before COMMIT" else 7)
        assert store.events(run.run_id)[-1]["kind"] == "interrupted"
    assert main([*cmd, "--resume", run.run_id]) == 0
    assert main(cmd) == 0
    with Store(db) as store:
        resumed, clean = store.list_runs()
        assert resumed.status == "completed" and resumed.samples == 18
        pd.testing.assert_frame_equal(values(samples_table(store, resumed.run_id)),
                                      values(samples_table(store, clean.run_id)))


@pytest.mark.parametrize("where", ["closing the devices", "marking the run"])
def test_a_second_ctrl_c_while_the_run_ends_still_marks_it_interrupted(
        tmp_path, capsys, monkeypatch, where):
    """The operator presses Ctrl-C again while the runner closes the devices (a rig
    decelerating) or marks the run: the run is still marked interrupted, not left running."""
    from seeprobe.cli import main
    from seeprobe.store.db import RunStore

    db = tmp_path / "runs.sqlite"
    measure, close, set_status = DiffDriveExperiment.measure, DiffDriveExperiment.close, RunStore.set_status
    calls = {"measure": 0, "marked": 0}

    def first_ctrl_c(self, step, seq):
        calls["measure"] += 1
        if calls["measure"] == 4:
            raise KeyboardInterrupt
        return measure(self, step, seq)

    def second_in_close(self):
        close(self)
        raise KeyboardInterrupt

    def second_in_marking(self, run_id, status, message=""):
        calls["marked"] += status == "interrupted"
        if calls["marked"] == 1:
            raise KeyboardInterrupt
        set_status(self, run_id, status, message)

    monkeypatch.setattr(DiffDriveExperiment, "measure", first_ctrl_c)
    if where == "closing the devices":
        monkeypatch.setattr(DiffDriveExperiment, "close", second_in_close)
    else:
        monkeypatch.setattr(RunStore, "set_status", second_in_marking)
    assert main(["run", str(NXT), "--store", str(db), "--set", IDEAL, "--set", "repeats=3"]) == 130
    assert "--resume" in capsys.readouterr().err
    monkeypatch.undo()
    with Store(db) as store:
        (run,) = store.list_runs()
        assert run.status == "interrupted" and run.samples == 3
        assert store.events(run.run_id)[-1]["kind"] == "interrupted"
