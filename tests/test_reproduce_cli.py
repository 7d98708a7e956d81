"""``seeprobe reproduce``: JSON contract, data folder errors (exit 2), PDF."""

from __future__ import annotations

import json

import pytest

from seeprobe.cli.app import main


def _run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_json_contract(capsys, nxt_data_dir):
    code, out, _ = _run(capsys, "reproduce", "see-nxt", "--data", str(nxt_data_dir), "--json")
    assert code == 0
    doc = json.loads(out)
    assert doc["study"] == "see-nxt"
    assert all(set(r) == {"id", "quantity", "published", "recomputed", "difference", "verdict",
                          "note"} for r in doc["rows"])
    assert {r["verdict"] for r in doc["rows"]} <= {"reproduced", "differs", "not recomputable",
                                                    "inconsistent"}


def test_missing_data_folder_exits_2_naming_the_files(capsys, tmp_path, monkeypatch):
    monkeypatch.delenv("SEEPROBE_NXT_DATA", raising=False)
    code, out, _ = _run(capsys, "reproduce", "see-nxt", "--data", str(tmp_path / "nope"),
                        "--json")
    assert code == 2
    doc = json.loads(out)
    assert doc["exit_code"] == 2 and "Results.xlsx" in doc["error"] and "start.txt" in doc["error"]
    code, _, err = _run(capsys, "reproduce", "see-nxt")
    assert code == 2 and "--data" in err and "SEEPROBE_NXT_DATA" in err
    (tmp_path / "start.txt").write_text("garbage\n")
    code, _, err = _run(capsys, "reproduce", "see-nxt", "--data", str(tmp_path))
    assert code == 2 and "missing" in err


def test_env_var_default_and_unknown_study(capsys, nxt_data_dir, monkeypatch):
    monkeypatch.setenv("SEEPROBE_NXT_DATA", str(nxt_data_dir))
    code, out, _ = _run(capsys, "reproduce", "see-nxt", "--json")
    assert code == 0 and json.loads(out)["rows"]
    code, _, err = _run(capsys, "reproduce", "nope")
    assert code == 2 and "unknown study" in err


def test_pdf_report(capsys, nxt_data_dir, tmp_path):
    pdf = tmp_path / "nxt.pdf"
    code, _, _ = _run(capsys, "reproduce", "see-nxt", "--data", str(nxt_data_dir), "-o",
                      str(pdf))
    assert code == 0
    assert pdf.read_bytes()[:4] == b"%PDF"
    pypdf = pytest.importorskip("pypdf")
    text = "".join(p.extract_text() for p in pypdf.PdfReader(pdf).pages)
    assert "table2.forward.mean_x" in text and "inconsistent" in text
    code, _, _ = _run(capsys, "reproduce", "see-nxt", "--data", str(nxt_data_dir), "-o",
                      str(tmp_path / "no" / "dir.pdf"))
    assert code == 2


def test_bad_override_of_the_simulated_run_exits_2(capsys):
    code, out, _ = _run(capsys, "reproduce", "see-youbot", "--set", "repeats=0", "--json")
    assert code == 2 and json.loads(out)["exit_code"] == 2 and "repeats" in json.loads(out)["error"]


def test_pdf_provenance_names_the_data_hashes(nxt_data_dir):
    from seeprobe.reproduce import reproduce

    r = reproduce("see-nxt", nxt_data_dir, figures=False)
    assert any(k.startswith("sha256 ") for k in r.provenance)
