"""``seeprobe analyze`` end to end: tables, stored runs, the raw NXT data, ISO 230-2."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from seeprobe.api import analyze as analysis_document
from seeprobe.cli.app import main
from seeprobe.cli.common import UserError
from seeprobe.conventions import Provenance
from seeprobe.reproduce.nxt_data import NxtDataError, load_nxt_runs
from seeprobe.store import SampleRecord, Store

PROTOCOL = """\
title: test
kind: diffdrive-runs
seed: 1
analysis:
  outliers: none
  alpha: 0.01
  metrics: [seed, uncertainty]
"""


def run_json(capsys, *argv) -> tuple[int, dict]:
    code = main(list(argv))
    out = capsys.readouterr().out
    return code, json.loads(out)


def _table(n: int = 8) -> pd.DataFrame:
    rng = np.random.default_rng(3)
    return pd.DataFrame([{"condition": c, "trial": t, "sample": "end",
                          "x_mm": x0 + rng.normal(0, 1), "y_mm": rng.normal(0, 2),
                          "nominal_x_mm": x0}
                         for c, x0 in (("a", 100.0), ("b", 103.0)) for t in range(1, n + 1)])


def test_analyze_csv_json(tmp_path, capsys):
    path = tmp_path / "t.csv"
    _table().to_csv(path, index=False)
    code, doc = run_json(capsys, "analyze", str(path), "--json", "--metric", "seed",
                         "--alpha", "0.1", "--pairs", "all")
    assert code == 0
    assert doc["alpha"] == 0.1 and doc["source"] == {"table": str(path)}
    assert set(doc["conditions"]) == {"a", "b"}
    assert "seed_accuracy" in doc["conditions"]["a"] and "iso9283" not in doc["conditions"]["a"]
    assert doc["family_size"] == 2 and doc["pairs"] == "all"


def test_analyze_csv_with_text_cell_exits_2_naming_column(tmp_path, capsys):
    path = tmp_path / "bad.csv"
    t = _table().astype({"y_mm": object})
    t.loc[3, "y_mm"] = "oops"
    t.to_csv(path, index=False)
    code, doc = run_json(capsys, "analyze", str(path), "--json")
    assert code == 2 and doc["exit_code"] == 2
    assert "column 'y_mm', condition 'a' (line 5): 'oops' is not a number" in doc["error"]


@pytest.mark.parametrize("content, message", [("", "empty"), ("condition,trial\n", "empty"),
                                               ("condition,sample,x_mm\na,end,1\n",
                                                "missing column 'trial'")])
def test_analyze_bad_csv(tmp_path, capsys, content, message):
    path = tmp_path / "bad.csv"
    path.write_text(content)
    code, doc = run_json(capsys, "analyze", str(path), "--json")
    assert code == 2 and message in doc["error"]


def test_missing_table_file_and_unknown_run(tmp_path, capsys):
    for command in ("analyze", "report"):  # the table's error, not the store's
        code, doc = run_json(capsys, command, str(tmp_path / "nope.csv"), "--store",
                             str(tmp_path / "none.sqlite"), "--json")
        assert code == 2 and "nope.csv: no such table file" in doc["error"], command
    store = tmp_path / "runs.sqlite"
    Store(store).close()
    code, doc = run_json(capsys, "analyze", "r-unknown", "--store", str(store), "--json")
    assert code == 2 and "r-unknown" in doc["error"]
    code, doc = run_json(capsys, "analyze", "r1", "--store", str(tmp_path / "none.sqlite"),
                         "--json")
    assert code == 2 and "no such store" in doc["error"]


def test_bad_flags_exit_2(tmp_path, capsys):
    path = tmp_path / "t.csv"
    _table().to_csv(path, index=False)
    code, doc = run_json(capsys, "analyze", str(path), "--outliers", "grubbs", "--json")
    assert code == 2 and "outlier policy" in doc["error"]
    code, doc = run_json(capsys, "analyze", str(path), "--metric", "nope", "--json")
    assert code == 2 and "unknown metric" in doc["error"]


def _stored_run(path: Path, kind: str = "diffdrive-runs") -> str:
    with Store(path) as db:
        db.create_run("r1", protocol_name="test", title="test", kind=kind,
                      protocol_yaml=PROTOCOL.replace("diffdrive-runs", kind), protocol_hash="h",
                      seed=1, planned_samples=20, provenance=Provenance())
        rng = np.random.default_rng(0)
        for ci, cond in enumerate(("a", "b")):
            for trial in range(1, 11):
                failed = cond == "a" and trial == 4
                db.commit_sample("r1", SampleRecord(
                    condition=cond, condition_index=ci, trial=trial, sample="end",
                    sample_index=0, status="failed" if failed else "ok",
                    values={"x_mm": None if failed else 10 * ci + rng.normal(),
                            "theta_deg": None if failed else 179.5 + rng.normal(0, 0.5)},
                    nominal={"x_mm": 10.0 * ci, "theta_deg": 180.0},
                    reason="marker hidden" if failed else None))
        db.set_status("r1", "completed")
    return "r1"


def test_analyze_stored_run_takes_the_protocols_analysis_section(tmp_path, capsys):
    store = tmp_path / "runs.sqlite"
    run_id = _stored_run(store)
    code, doc = run_json(capsys, "analyze", run_id, "--store", str(store), "--json")
    assert code == 0
    assert doc["outlier_policy"] == "none" and doc["alpha"] == 0.01
    assert doc["metrics"] == ["seed", "uncertainty"]
    a = doc["conditions"]["a"]
    assert a["n"] == 10 and a["n_failed"] == 1 and a["failed"][0]["reason"] == "marker hidden"
    assert abs(a["mean"]["theta_deg"]) > 178
    assert doc["source"]["run_id"] == "r1"
    # CLI flags override the protocol
    code, doc = run_json(capsys, "analyze", run_id, "--store", str(store), "--json",
                         "--outliers", "chebyshev:0.1,0.01", "--alpha", "0.05")
    assert doc["outlier_policy"] == "chebyshev:0.1,0.01" and doc["alpha"] == 0.05
    assert "iso9283" not in doc["conditions"]["a"]  # metrics still from the protocol
    with Store(store) as db:
        assert db.get_run(run_id).provenance.analysis["outlier_policy"] == "chebyshev:0.1,0.01"


def test_a_run_is_analysed_by_its_kinds_analysis(tmp_path, monkeypatch):
    store = tmp_path / "runs.sqlite"
    _stored_run(store, kind="five-axis-repeats")
    import seeprobe.kinds.five_axis.analysis as five_axis

    calls = {}

    def fake(store_obj, run, settings):
        calls.update(run_id=run.run_id, settings=settings)
        return {"delegated": True}

    monkeypatch.setattr(five_axis, "analyze_repeats_run", fake)
    doc = analysis_document("r1", store)
    assert doc["delegated"] and doc["protocol_kind"] == "five-axis-repeats"
    s = calls["settings"]
    assert calls["run_id"] == "r1" and (s.outliers, s.alpha, s.metrics) == (
        "none", 0.01, ("seed", "uncertainty"))
    with pytest.raises(UserError, match="alpha"):  # refused for every kind, not ignored
        analysis_document("r1", store, alpha=2.0)


def test_readable_summary_without_json(tmp_path, capsys):
    path = tmp_path / "t.csv"
    _table().to_csv(path, index=False)
    assert main(["analyze", str(path), "--pairs", "all"]) == 0
    out = capsys.readouterr().out
    assert "Welch" in out and "x_mm" in out and "{" not in out


# -- the real data --------------------------------------------------------------------------
def test_raw_nxt_data_end_to_end(nxt_data_dir, tmp_path, capsys):
    table = load_nxt_runs(nxt_data_dir)
    assert set(table.condition) == {"start", "straight", "left", "right"}
    assert (table.groupby("condition").size() >= 20).all()
    # heading with y up: the left arc turns counter-clockwise (positive), right clockwise
    assert table[table.condition == "left"]["theta_deg"].mean() > 30
    assert table[table.condition == "right"]["theta_deg"].mean() < -20
    first = table.iloc[0]  # start.txt line 1: back (101, 349), front (207, 341)
    assert (first.x_px, first.y_px) == (101.0, -349.0)
    assert first.theta_deg == pytest.approx(np.degrees(np.arctan2(8, 106)))
    path = tmp_path / "nxt.csv"
    table.to_csv(path, index=False)
    code, doc = run_json(capsys, "analyze", str(path), "--json")
    assert code == 0
    assert set(doc["conditions"]) == {"start", "straight", "left", "right"}
    assert doc["family_size"] == 9  # 3 end conditions pairwise x 3 variables
    straight = doc["conditions"]["straight"]
    assert straight["n"] == 21 and straight["n_failed"] == 0
    # every pair of end poses differs (left vs right heading by ~60 deg)
    assert all(c["reject"] for c in doc["comparisons"])
    # matches the study's spreadsheet angle with its sign flipped (v down there)
    left = doc["conditions"]["left"]["mean"]["theta_deg"]
    assert left == pytest.approx(38.8, abs=0.2)
    # the folder itself, straight from the command line
    code, direct = run_json(capsys, "analyze", str(nxt_data_dir), "--json")
    assert code == 0 and direct["conditions"] == doc["conditions"]
    assert direct["source"]["nxt_data"] == str(nxt_data_dir)


def test_a_folder_without_nxt_files_is_exit_2(tmp_path, capsys):
    code, doc = run_json(capsys, "analyze", str(tmp_path), "--json")
    assert code == 2 and "is a directory" in doc["error"]


def test_nxt_loader_errors(tmp_path):
    with pytest.raises(NxtDataError, match="none of"):
        load_nxt_runs(tmp_path)
    (tmp_path / "left.txt").write_text("{'back': (1, 2), 'front': (3, 4)}\nnot a dict\n")
    with pytest.raises(NxtDataError, match="left.txt:2"):
        load_nxt_runs(tmp_path)


def test_psi_iso230_file_from_the_cli(shared_dir, capsys):
    path = shared_dir / "data/psi-iso230-2/report.md_ISO230.dat"
    code, doc = run_json(capsys, "analyze", str(path), "--json")
    assert code == 0 and doc["kind"] == "iso230-2"
    iso = doc["iso230_2"]
    for key in ("B_mm", "B_mean_mm", "R_up_mm", "R_down_mm", "R_mm", "E_up_mm", "E_down_mm",
                "E_mm", "M_mm", "A_mm", "targets"):
        assert key in iso
    assert len(iso["targets"]) == 5
    assert iso["M_mm"] <= iso["E_mm"] and iso["R_mm"] >= max(iso["R_up_mm"], iso["R_down_mm"])
