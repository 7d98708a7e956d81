"""The PDF report: opened with pypdf, its text must hold the numbers of ``analyze --json``,
the numbered figures and tables, and the provenance; failures leave no file behind."""

from __future__ import annotations

import json
import re
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
from pypdf import PdfReader

from seeprobe.api import analyze as analysis_document
from seeprobe.api import write_report
from seeprobe.cli import main
from seeprobe.conventions import Devices, Provenance
from seeprobe.kinds.five_axis.analysis import paper_validation
from seeprobe.report import (
    build_report,
    build_reproduction_report,
    format_measurement,
    format_number,
    format_pvalue,
    format_uncertainty,
)
from seeprobe.report.formatting import format_fixed
from seeprobe.store import Store

REPO = Path(__file__).resolve().parents[1]
NXT = str(REPO / "protocols" / "nxt-arcs.yaml")


def pdf_text(path: Path) -> tuple[str, PdfReader]:
    reader = PdfReader(str(path))
    text = "\n".join(page.extract_text() for page in reader.pages)
    return text.replace("\xa0", " "), reader  # a no-break space extracts as either


def fmt_p(p) -> str:
    return format_pvalue(p).replace("\xa0", " ")


@pytest.fixture(scope="module")
def nxt(tmp_path_factory):
    """One simulated NXT run (6 trials per path), its report and its analysis document."""
    folder = tmp_path_factory.mktemp("nxt")
    db = folder / "runs.sqlite"
    assert main(["run", NXT, "--store", str(db), "--set", "repeats=6", "--set", "measurement=ideal", "--yes"]) == 0
    with Store(db) as store:
        run = store.list_runs()[-1]
    out = folder / "nxt.pdf"
    assert main(["report", run.run_id, "--store", str(db), "-o", str(out), "--json"]) == 0
    analysis = analysis_document(run.run_id, db)
    text, reader = pdf_text(out)
    return {"db": db, "run": run, "pdf": out, "analysis": analysis, "text": text,
            "reader": reader}


def test_report_holds_the_numbers_of_analyze_json(nxt):
    text, analysis = nxt["text"], nxt["analysis"]
    groups = analysis["conditions"]
    assert list(groups) == ["straight/start", "straight/end", "left/start", "left/end",
                            "right/start", "right/end"]
    for name, g in groups.items():
        assert f"Group {name}: n = {g['n']}, used {g['n_used']}, failed {g['n_failed']}" in text
        for var, mean in g["mean"].items():
            U = g["uncertainty"][var]["U"]
            assert format_measurement(mean, U) in text, (name, var)
            assert format_uncertainty(g["std"][var]) in text
            assert format_number(g["uncertainty"][var]["k"], 3) in text
        sw = g["normality"]["x_mm"]["shapiro"]
        assert f"W = {format_number(sw['statistic'], 3)}, p = {fmt_p(sw['pvalue'])}" in text
        assert format_number(g["iso9283"]["RP_l_mm"], 4) in text
    for c in analysis["comparisons"]:
        assert format_number(c["t"], 4) in text
        assert fmt_p(c["pvalue_holm"]) in text
    assert f"family of {analysis['family_size']}" in text
    assert "reject" in text and "retain" in text and "H0 at α" in text
    assert "Summary of results" in text


def test_report_figures_tables_and_pages(nxt):
    text, reader = nxt["text"], nxt["reader"]
    captions = re.findall(r"Figure (\d+): ", text)
    # map, per-group poses, 6 distribution figures (one per group), PCA
    assert [int(c) for c in captions] == list(range(1, 10))
    tables = [int(t) for t in re.findall(r"Table (\d+): ", text)]
    assert tables == list(range(1, max(tables) + 1)) and max(tables) >= 12
    pages = len(reader.pages)
    assert pages >= 8
    for k in range(1, pages + 1):
        assert f"Page {k} of {pages}" in text
    for title in ("Poses on the map", "Statistics per group", "Pairwise comparisons",
                  "ISO 9283", "Hotelling", "Appendix B: measured samples", "Conclusion",
                  "Measurement conditions", "Uncertainty budget", "simulated rig"):
        assert title in text
    # figures are merged as vector graphics, not pasted bitmaps; their text is searchable
    assert all(len(page.images) == 0 for page in reader.pages)
    assert "95 % prediction ellipse" in text and "normal Q-Q" in text
    assert "The map sheet (grey outline)" in text  # from the run's camera map (A0 sheet)
    outline = [o.title for o in reader.outline if not isinstance(o, list)]
    assert "Statistics per group" in outline and "Appendix B: measured samples" in outline


def test_report_provenance(nxt):
    text, run = nxt["text"], nxt["run"]
    for value in (run.run_id, run.protocol_hash, run.title, "nxt-arcs", "2019",
                  "chebyshev:0.1,0.01", "seeprobe 0.1.0", "simulated", run.started):
        assert value in text, value
    assert nxt["reader"].metadata.title == run.title


def test_unknown_run_and_unwritable_output_exit_2_without_a_file(nxt, tmp_path, capsys):
    out = tmp_path / "r.pdf"
    assert main(["report", "no-such-run", "--store", str(nxt["db"]), "-o", str(out)]) == 2
    assert not out.exists()
    err = capsys.readouterr().err
    assert "no-such-run" in err and "Traceback" not in err
    missing = tmp_path / "no" / "folder" / "r.pdf"
    assert main(["report", nxt["run"].run_id, "--store", str(nxt["db"]), "-o",
                 str(missing), "--json"]) == 2
    doc = json.loads(capsys.readouterr().out)
    assert doc["exit_code"] == 2 and "cannot be written" in doc["error"]
    assert main(["report", nxt["run"].run_id, "--store", str(nxt["db"]), "-o",
                 str(tmp_path)]) == 2
    assert list(tmp_path.iterdir()) == []


def test_a_failing_write_leaves_no_half_written_pdf(tmp_path, monkeypatch, capsys):
    csv = tmp_path / "z.csv"
    pd.DataFrame({"condition": "a", "trial": range(1, 7), "sample": "s",
                  "z_mm": [1.0, 1.2, 0.9, 1.1, 1.0, 1.05]}).to_csv(csv, index=False)
    out = tmp_path / "r.pdf"
    out.write_bytes(b"previous report")

    def broken_write(self, stream):
        stream.write(b"%PDF-1.4 half")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("seeprobe.report.document.PdfWriter.write", broken_write)
    code = main(["report", str(csv), "-o", str(out)])
    assert code == 1
    assert "No space left on device" in capsys.readouterr().err
    assert out.read_bytes() == b"previous report"  # untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.pdf", "z.csv"]  # no temporary


def _hand_table() -> pd.DataFrame:
    """A long table written by hand: two conditions, one failed sample, one far outlier."""
    rng = np.random.default_rng(5)
    rows = []
    for cond, (nx, ny, nt) in {"near": (100.0, 50.0, 10.0), "far": (400.0, 80.0, 179.0)}.items():
        for trial in range(1, 13):
            x, y = nx + rng.normal(0, 0.5), ny + rng.normal(0, 0.8)
            t = (nt + rng.normal(0, 0.6) + 180) % 360 - 180  # "far" wraps across ±180°
            status = "ok"
            if cond == "near" and trial == 4:
                x = y = t = None
                status = "failed"
            if cond == "far" and trial == 9:
                x = nx + 25.0  # an outlier
            rows.append({"condition": cond, "trial": trial, "sample": "end", "status": status,
                         "reason": "marker hidden" if status == "failed" else "",
                         "x_mm": x, "y_mm": y, "theta_deg": t, "nominal_x_mm": nx,
                         "nominal_y_mm": ny, "nominal_theta_deg": nt})
    return pd.DataFrame(rows)


def test_report_of_a_hand_written_csv(tmp_path, capsys):
    csv = tmp_path / "poses.csv"
    _hand_table().to_csv(csv, index=False)
    out = tmp_path / "poses.pdf"
    assert main(["report", str(csv), "-o", str(out), "--json"]) == 0
    captured = capsys.readouterr()
    info = json.loads(captured.out)  # stdout: exactly the JSON document
    assert "report: figure 5:" in captured.err and "writing 6 pages" not in captured.out
    text, reader = pdf_text(out)
    assert info["pages"] == len(reader.pages) and info["protocol_kind"] is None  # a table
    assert len(info["figures"]) == 5  # map, panels, 2 distributions, PCA
    analysis = analysis_document(str(csv), None)
    near, far = analysis["conditions"]["near"], analysis["conditions"]["far"]
    assert near["n_failed"] == 1 and "marker hidden" in text
    assert far["outliers"] and "Samples excluded as outliers" in text
    assert "ok (outlier: x_mm, not used)" in text  # marked in the appendix
    assert far["mean"]["theta_deg"] > 170 or far["mean"]["theta_deg"] < -170
    for g in (near, far):
        for var in ("x_mm", "y_mm", "theta_deg"):
            assert format_measurement(g["mean"][var], g["uncertainty"][var]["U"]) in text
    assert str(csv) in text  # the source table is named in the title block


def test_single_frame_against_frame_mean_table(tmp_path):
    """The seed's Table 9 from a frames table, checked against a direct computation."""
    rng = np.random.default_rng(9)
    rows, frames = [], []
    for trial in range(1, 9):
        centre = rng.normal(300.0, 1.0)
        fx = centre + rng.normal(0, 0.4, size=5)
        fy = 20 + rng.normal(0, 0.3, size=5)
        for k in range(5):
            frames.append({"condition": "large-left", "trial": trial, "sample": "place",
                           "frame": k + 1, "status": "ok", "reason": "", "x_mm": fx[k],
                           "y_mm": fy[k]})
        rows.append({"condition": "large-left", "trial": trial, "sample": "place",
                     "status": "ok", "reason": "", "x_mm": fx.mean(), "y_mm": fy.mean()})
    table, frames = pd.DataFrame(rows), pd.DataFrame(frames)
    analysis = {"conditions": {"large-left": {
        "n": 8, "n_used": 8, "n_failed": 0, "outliers": [],
        "mean": {"x_mm": float(table.x_mm.mean()), "y_mm": float(table.y_mm.mean())},
        "std": {"x_mm": float(table.x_mm.std()), "y_mm": float(table.y_mm.std())}}},
        "alpha": 0.05, "outlier_policy": "none", "warnings": []}
    out = tmp_path / "frames.pdf"
    build_report(out, analysis=analysis, table=table, frames=frames)
    text, _ = pdf_text(out)
    assert "Single frame against the mean of frames" in text
    first = frames[frames.frame == 1]
    within = frames.groupby("trial").x_mm.var(ddof=1).mean() ** 0.5
    for expected in (table.x_mm.std(ddof=1), first.x_mm.std(ddof=1), within):
        assert format_uncertainty(expected) in text
    assert "s of 5-frame means (8 samples)" in text


def test_five_axis_calibration_and_distance_check_sections(tmp_path):
    rng = np.random.default_rng(1)
    before = list(100 + 10 * rng.random(200))
    after = list(20 + 5 * rng.random(200))
    calibration = {
        "parameters": [
            {"name": "E_B0A_deg", "nominal": 0.0, "identified": 0.01234, "std": 0.00051,
             "true": 0.0121, "status": "identified"},
            {"name": "E_X0C_mm", "nominal": 0.0, "identified": -0.0412, "std": 0.0023,
             "true": -0.040, "status": "identified"},
            {"name": "E_C0C_deg", "nominal": 0.0, "identified": 0.0, "std": 0.0, "true": 0.02,
             "status": "merged"},
        ],
        "rank": 17, "condition_number": 48.3, "observability_o1": 0.0123,
        "validation": {
            "position_error_um": {"before": {"mean": float(np.mean(before)), "max": max(before),
                                             "values": before},
                                  "after": {"mean": float(np.mean(after)), "max": max(after),
                                            "values": after}},
            "orientation_error_deg": {"before": {"mean": 0.25, "max": 0.33},
                                      "after": {"mean": 0.021, "max": 0.05}},
            "reduction_pct": {"position": 78.1, "orientation": 91.6},
            "paper": paper_validation()},
    }
    d_e = {"X": {"d_e_um": [0.4, -0.3, 0.8, 0.1, -0.5, 0.2, 0.6, -0.2, 0.3, -0.1],
                 "mean_abs_um": 0.35, "max_abs_um": 0.8},
           "Z": {"d_e_um": [0.5, 1.0, 1.6, 2.3, 3.1, 3.9, 4.6, 5.5, 6.1, 7.0],
                 "mean_abs_um": 3.56, "max_abs_um": 7.0}}
    out = tmp_path / "five.pdf"
    run = {"run_id": "fa-1", "kind": "five-axis-calibration", "title": "Five-axis test",
           "protocol_hash": "abc123", "seed": 3, "provenance": Provenance(
               devices=Devices(camera={"calibration_rms_px": 0.0831}))}
    info = write_report(out, analysis={"calibration": calibration, "distance_check": d_e},
                        table=None, run=run)
    text, _ = pdf_text(out)
    assert "0.01234 ± 0.00051" in text and f"{chr(0x2212)}0.0412 ± 0.0023" in text
    assert "merged" in text and "Nominal (°)" in text and "Nominal (mm)" in text
    assert "108.7" in text and "22.33" in text and "0.0357" in text and "79.46" in text
    assert format_number(calibration["validation"]["position_error_um"]["before"]["mean"], 4) \
        in text
    assert "Camera calibration RMS" in text and "0.0831" in text
    assert any("Fig. 12" in c for c in info.figures)
    assert not any("Fig. 13" in c for c in info.figures)  # no per-pose orientation errors
    assert any("Fig. 6" in c for c in info.figures)
    assert "3.56" in text and "7.00" in text


def test_iso230_2_report_from_the_psi_file(shared_dir, tmp_path):
    data = shared_dir / "data" / "psi-iso230-2" / "report.md_ISO230.dat"
    out = tmp_path / "iso.pdf"
    assert main(["report", str(data), "-o", str(out)]) == 0
    text, _ = pdf_text(out)
    iso = analysis_document(str(data), None)["iso230_2"]
    for key in ("B_mm", "R_mm", "E_mm", "M_mm", "A_mm"):
        assert format_number(iso[key] * 1e3, 4) in text, key
    assert "ISO 230-2 positioning deviations" in text
    t0 = iso["targets"][0]
    assert format_fixed(t0["target_mm"], 4) in text


def test_sections_without_data_are_left_out(tmp_path):
    out = tmp_path / "empty.pdf"
    info = build_report(out, analysis={"warnings": ["nothing to analyse"]}, table=None)
    text, reader = pdf_text(out)
    assert info.pages == len(reader.pages) == 1 and info.figures == ()
    assert "nothing to analyse" in text
    # a table without planar columns: statistics tables, no pose figures
    table = pd.DataFrame({"condition": ["a"] * 4, "trial": [1, 2, 3, 4], "sample": ["s"] * 4,
                          "status": ["ok"] * 4, "force_n": [1.0, 1.1, 0.9, 1.0]})
    analysis = {"conditions": {"a": {"n": 4, "n_used": 4, "n_failed": 0, "outliers": [],
                                     "mean": {"force_n": 1.0}, "std": {"force_n": 0.08}}}}
    info = build_report(out, analysis=analysis, table=table)
    assert not any("map" in c for c in info.figures)


def test_reproduction_report(tmp_path):
    fig, ax = plt.subplots()
    ax.plot([1, 2, 3], [2, 1, 3])
    out = tmp_path / "repro.pdf"
    info = build_reproduction_report(
        out, study="see-nxt",
        rows=[{"quantity": "mean x straight", "published_mm": 765.83, "derived_mm": 765.12,
               "ok": True}],
        figures=[(fig, "re-derived end poses")],
        provenance={"data": "see-nxt/forward.txt", "sha256": "deadbeef"},
        notes=["The seed's chi-squared used pdf values; here CDF differences."])
    text, _ = pdf_text(out)
    assert "published (mm)" in text and "765.83" in text and "765.12" in text
    assert "Figure 1: re-derived end poses" in text and "deadbeef" in text
    assert info.figures == ("Figure 1: re-derived end poses",)


FIVE_AXIS = str(REPO / "protocols" / "five-axis-calibration.yaml")


def test_five_axis_calibration_run_report_plots_the_circle(tmp_path, capsys):
    """A small simulated calibration (projected corners): parameters with their std, the
    circle before/after (Figs. 12-13) and the summary against the paper's numbers."""
    db = tmp_path / "fa.sqlite"
    assert main(["run", FIVE_AXIS, "--store", str(db), "--set", "measurement=corners",
                 "--set", "identification.poses=25", "--set", "validation.poses=40",
                 "--set", "device.unmodelled_errors=false", "--yes", "--json"]) == 0
    run_id = json.loads(capsys.readouterr().out)["run_id"]
    out = tmp_path / "fa.pdf"
    assert main(["report", run_id, "--store", str(db), "-o", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    text, _ = pdf_text(out)
    cal = analysis_document(run_id, db)["calibration"]
    identified = [p for p in cal["parameters"] if p["status"] == "identified"]
    assert identified
    for p in identified:
        assert format_measurement(p["identified"], p["std"]) in text, p["name"]
    v = cal["validation"]
    for q in ("position_error_um", "orientation_error_deg"):
        for when in ("before", "after"):
            assert format_number(v[q][when]["mean"], 4) in text
    assert format_number(v["reduction_pct"]["position"], 4) in text
    assert format_number(cal["condition_number"], 4) in text
    assert "108.7" in text and "22.33" in text  # the paper beside this run
    captions = " ".join(info["figures"])
    assert "Fig. 12" in captions and "Fig. 13" in captions
    assert "at the 40 validation poses" in captions


def _strip(doc, keys: set[str]):
    """A copy of an analysis document with ``keys`` removed at every depth."""
    if isinstance(doc, dict):
        return {k: _strip(v, keys) for k, v in doc.items() if k not in keys}
    if isinstance(doc, list):
        return [_strip(v, keys) for v in doc]
    return doc


def _nulled(doc):
    """A copy with every number replaced by None (statistics that could not be computed)."""
    if isinstance(doc, dict):
        return {k: _nulled(v) for k, v in doc.items()}
    if isinstance(doc, list):
        return [_nulled(v) for v in doc]
    if isinstance(doc, float):
        return None
    return doc


def test_partial_analysis_documents_degrade_gracefully(tmp_path):
    """Sections whose data is missing or null are left out or shown as '—', never a crash."""
    csv = tmp_path / "t.csv"
    table = _hand_table()
    table.to_csv(csv, index=False)
    full = analysis_document(str(csv), None, outliers="none")
    variants = [
        _strip(full, {"uncertainty", "normality", "iso9283", "iso5725", "hotelling", "mean",
                      "hedges_g_ci", "pvalue_holm", "outliers"}),
        _nulled(full),
        {**full, "comparisons": [{"a": "near", "b": "far"}], "conditions": {
            "near": {"outliers": [{"trial": 99, "sample": "x"}]}, "ghost": {"n": 3}}},
    ]
    for i, analysis in enumerate(variants):
        out = tmp_path / f"v{i}.pdf"
        info = build_report(out, analysis=analysis, table=table)
        assert out.exists() and info.pages >= 1
    text, _ = pdf_text(tmp_path / "v1.pdf")
    assert "Group near" in text and "—" in text
