"""The command-line contract of validate / run / runs / export."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from seeprobe.cli import main

REPO = Path(__file__).resolve().parents[1]
NXT = str(REPO / "protocols" / "nxt-arcs.yaml")


def cli(capsys, *args: str) -> tuple[int, str, str]:
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def test_validate_ok_and_bad(capsys, tmp_path):
    code, out, _ = cli(capsys, "validate", NXT)
    assert code == 0 and "ok (diffdrive-runs, 120 samples)" in out
    bad = tmp_path / "bad.yaml"
    bad.write_text("title: t\nkind: diffdrive-runs\nrepeats: 0\nconditions: [{name: a}, {name: a}]\n")
    code, out, err = cli(capsys, "validate", NXT, str(bad))
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert f"{bad}:3: repeats: Input should be greater than or equal to 1 (got 0)" in lines
    assert any(line.startswith(f"{bad}:4: conditions[1].name: duplicate") for line in lines)
    assert "Traceback" not in err


def test_validate_json_and_missing(capsys, tmp_path):
    code, out, _ = cli(capsys, "validate", str(tmp_path / "nope.yaml"), "--json")
    doc = json.loads(out)
    assert code == 2 and doc["exit_code"] == 2 and "no such file" in doc["error"]
    code, out, _ = cli(capsys, "validate", str(tmp_path), "--json")
    assert code == 2 and "is a directory" in json.loads(out)["error"]


def test_run_json_runs_export_round_trip(capsys, tmp_path):
    db = str(tmp_path / "s.sqlite")
    code, out, _ = cli(capsys, "run", NXT, "--set", "measurement=ideal", "--store", db, "--set", "repeats=3", "--seed", "7", "--json")
    assert code == 0
    doc = json.loads(out)
    assert set(doc) >= {"run_id", "status", "samples"} and doc["status"] == "completed"
    assert doc["samples"] == 18
    code, out, _ = cli(capsys, "runs", "--store", db, "--json")
    (listed,) = json.loads(out)
    assert {k: listed[k] for k in ("run_id", "protocol", "status", "samples")} == {
        "run_id": doc["run_id"], "protocol": "nxt-arcs", "status": "completed", "samples": 18}
    assert "started" in listed
    csv = tmp_path / "t.csv"
    code, _, _ = cli(capsys, "export", doc["run_id"], "--store", db, "-o", str(csv))
    assert code == 0
    table = pd.read_csv(csv)
    assert list(table.columns[:4]) == ["condition", "trial", "sample", "status"]
    assert {"x_mm", "y_mm", "theta_deg", "nominal_x_mm", "nominal_theta_deg"} <= set(table.columns)
    assert len(table) == 18 and not any(c.startswith("true_") for c in table.columns)
    # the CSV carries the stored values exactly
    from seeprobe.store import Store, samples_table

    with Store(db) as store:
        stored = samples_table(store, doc["run_id"])
    pd.testing.assert_series_equal(stored["x_mm"], table["x_mm"])
    code, out, _ = cli(capsys, "export", doc["run_id"], "--store", db, "--frames")
    frames = pd.read_csv(__import__("io").StringIO(out))
    assert "frame" in frames.columns and len(frames) == 18


def test_run_summary_table_and_seed(capsys, tmp_path):
    db = str(tmp_path / "s.sqlite")
    code, out, _ = cli(capsys, "run", NXT, "--set", "measurement=ideal", "--store", db, "--set", "repeats=2")
    assert code == 0 and "straight/end" in out and "theta_deg" in out and "completed" in out


@pytest.mark.parametrize(
    "args, message",
    [
        (["run", "missing.yaml"], "no such file"),
        (["run", NXT, "--set", "repeats=0"], "--set repeats: Input should be greater than or equal to 1"),
        (["run", NXT, "--set", "conditions.up.repeats=2"], "no item named 'up'"),
        (["run", NXT, "--seed", "-1"], "--seed"),
        (["run", NXT, "--resume", "no-such-run"], "no run 'no-such-run'"),
        (["export", "no-such-run"], "no run 'no-such-run'"),
        (["run", NXT, "--bogus"], "No such option"),
    ],
)
def test_bad_input_exit_2_one_line(capsys, tmp_path, args, message):
    db = tmp_path / "s.sqlite"
    if args[0] == "export":
        cli(capsys, "run", NXT, "--set", "measurement=ideal", "--store", str(db), "--set", "repeats=1")
    code, out, err = cli(capsys, *args, "--store", str(db), "--json")
    assert code == 2, err
    doc = json.loads(out)
    assert doc["exit_code"] == 2 and message in doc["error"], doc
    assert "Traceback" not in err


def test_resume_with_other_protocol_is_refused(capsys, tmp_path):
    db = str(tmp_path / "s.sqlite")
    _, out, _ = cli(capsys, "run", NXT, "--set", "measurement=ideal", "--store", db, "--set", "repeats=1", "--json")
    rid = json.loads(out)["run_id"]
    code, out, _ = cli(capsys, "run", NXT, "--set", "measurement=ideal", "--store", db, "--set", "repeats=2", "--resume", rid, "--json")
    assert code == 2 and "another effective protocol" in json.loads(out)["error"]
    code, out, _ = cli(capsys, "run", NXT, "--set", "measurement=ideal", "--store", db, "--set", "repeats=1", "--resume", rid, "--json")
    assert code == 2 and "already completed" in json.loads(out)["error"]


def test_store_from_environment(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("SEEPROBE_STORE", str(tmp_path / "env.sqlite"))
    code, _, _ = cli(capsys, "run", NXT, "--set", "measurement=ideal", "--set", "repeats=1", "--json")
    assert code == 0 and (tmp_path / "env.sqlite").exists()


def test_not_a_store(capsys, tmp_path):
    junk = tmp_path / "junk.sqlite"
    junk.write_text("hello")
    code, out, _ = cli(capsys, "runs", "--store", str(junk), "--json")
    assert code == 2 and "not a seeprobe store" in json.loads(out)["error"]
