"""What a signed report needs: page 1 says simulated or real, a Conclusion with the
declared limits, measurement conditions, the GUM budget, every column, no mid-token
breaks, the umask's file mode and consistent PDF dates."""

from __future__ import annotations

import os
import re
import stat
from pathlib import Path

import pandas as pd
import pytest
from pypdf import PdfReader

from seeprobe.cli import main
from seeprobe.conventions import Devices, Provenance
from seeprobe.report import build_report, build_reproduction_report
from seeprobe.report.conditions import data_origin
from seeprobe.report.document import FONT, fit_cell, register_fonts
from seeprobe.report.pose import budget_rows
from seeprobe.store import Store

REPO = Path(__file__).resolve().parents[1]


def pdf_pages(path: Path) -> list[str]:
    return [p.extract_text().replace("\xa0", " ") for p in PdfReader(str(path)).pages]


@pytest.fixture(scope="module")
def declared_run(tmp_path_factory):
    """A simulated NXT run whose protocol declares environment, operator and limits."""
    folder = tmp_path_factory.mktemp("declared")
    text = (REPO / "protocols" / "nxt-arcs.yaml").read_text().replace(
        "maps/nxt-a0.yaml", str(REPO / "protocols" / "maps" / "nxt-a0.yaml"))
    proto = folder / "p.yaml"
    proto.write_text(text + "\nenvironment: {temperature_C: 21.5, humidity_pct: 41, "
                     "notes: door closed}\noperator: A. Tester\nacceptance:\n  rule: guarded\n"
                     "  limits: {RP_l_mm: 1000}\n  groups:\n    straight/end: {RP_l_mm: 0.5}\n")
    db = folder / "runs.sqlite"
    assert main(["run", str(proto), "--store", str(db), "--set", "repeats=4",
                 "--set", "measurement=ideal"]) == 0
    with Store(db) as store:
        run_id = store.list_runs()[-1].run_id
    out = folder / "r.pdf"
    old = os.umask(0o022)
    try:
        assert main(["report", run_id, "--store", str(db), "-o", str(out)]) == 0
    finally:
        os.umask(old)
    return {"pdf": out, "pages": pdf_pages(out), "db": db, "run_id": run_id}


def test_page_1_says_simulated_and_concludes_with_the_limits(declared_run):
    page1 = declared_run["pages"][0]
    assert "simulated rig / synthetic camera" in page1
    assert "Conclusion" in page1 and "Verdict: FAIL" in page1
    # straight/end fails its own 0.5 mm limit, every other group passes 1000 mm
    assert re.search(r"straight/end RP_l_mm [\d.]+ — ≤ 0.5 mm simple \(declared guarded: no U\)"
                     r" FAIL", page1)
    assert "left/end RP_l_mm" in page1 and "PASS" in page1


def test_measurement_conditions_and_budget_are_in_the_report(declared_run):
    text = "\n".join(declared_run["pages"])
    assert "Measurement conditions" in text
    assert "temperature 21.5 °C; relative humidity 41.0 %; door closed" in text
    assert "A. Tester (declared)" in text
    assert "ArUco map: SHA-256" in text
    import hashlib

    digest = hashlib.sha256((REPO / "protocols" / "maps" / "nxt-a0.yaml").read_bytes()).hexdigest()
    assert digest in text
    assert "Uncertainty budget of group straight/end" in text
    assert "scatter of the samples (s/√n)" in text and "combined u_c" in text
    # results before the configuration: the appendix comes after the statistics
    assert text.index("Statistics per group") < text.index("Appendix A")


def test_file_mode_follows_the_umask_and_dates_are_ordered(declared_run):
    mode = stat.S_IMODE(declared_run["pdf"].stat().st_mode)
    assert mode == 0o644
    meta = PdfReader(str(declared_run["pdf"])).metadata
    assert meta["/ModDate"] >= meta["/CreationDate"]
    out = declared_run["pdf"].with_name("strict.pdf")
    old = os.umask(0o077)
    try:
        build_report(out, analysis={"warnings": ["x"]}, table=None)
    finally:
        os.umask(old)
    assert stat.S_IMODE(out.stat().st_mode) == 0o600


def test_fit_cell_never_breaks_inside_a_token():
    register_fonts()
    for text in ("device.right_wheel_bias_pct", "maps/nxt-a0.yaml", "T_cam_map"):
        for width in (30.0, 45.0, 70.0):
            markup, size = fit_cell(text, width, FONT, 7.6)
            assert size >= 6.0
            pieces = markup.split("<br/>")
            assert "".join(pieces) == text  # only wrapped after a separator, never altered
            assert all(p == pieces[-1] or p[-1] in "/._-,:=" for p in pieces)


def test_appendix_lists_every_value_column_in_parts(tmp_path):
    cols = ["t_x_mm", "t_y_mm", "t_z_mm", "rx_deg", "ry_deg", "rz_deg",
            "u_t_x_mm", "u_t_y_mm", "u_t_z_mm", "u_rx_deg", "u_ry_deg", "u_rz_deg"]
    table = pd.DataFrame([{"condition": "P1", "trial": t, "sample": "pose", "status": "ok",
                           **{c: 0.001 * (i + 1) * t for i, c in enumerate(cols)},
                           "nominal_t_x_mm": 0.0} for t in range(1, 4)])
    out = tmp_path / "a.pdf"
    info = build_report(out, analysis={}, table=table)
    text = "\n".join(pdf_pages(out))
    parts = [t for t in info.tables if "Measured samples" in t]
    assert len(parts) == 2 and "part 2 of 2" in parts[1]
    for c in ("t_z (mm)", "r_z (°)", "u_t_z (mm)", "u_rz (°)"):
        assert c.replace(" ", "") in text.replace(" ", ""), c
    assert "Not listed: nominal_t_x_mm" in text
    page1 = pdf_pages(out)[0]
    assert "origin not recorded" in page1  # a bare table: neither simulated nor real is known
    assert "simulated camera" not in text  # nor is its camera


def test_data_origin_of_real_hardware_and_of_the_nxt_data():
    camera = {"driver": "opencv", "source": 0}
    devices = Devices(device={"driver": "grbl", "port": "/dev/ttyUSB0", "firmware": "Grbl 1.1h"},
                      camera=camera)
    run = {"provenance": Provenance(measurement="camera", devices=devices)}
    text, simulated = data_origin(run, {})
    assert simulated is False and "real device: grbl" in text and "Grbl 1.1h" in text
    assert "camera opencv (source 0)" in text
    assert data_origin(None, {"source": {"nxt_data": "/d"}})[1] is False
    # a real controller measured by the synthetic camera: the measurements are simulated
    camera["driver"] = "synthetic"
    text, simulated = data_origin(run, {})
    assert simulated is True and "real device: grbl" in text and "synthetic camera" in text


def test_budget_rows_use_the_gum_budget_when_the_analysis_has_one():
    d = {"uncertainty": {"x_mm": {
        "value": 1.0, "U": 0.5, "k": 2.1, "nu_eff": 12.0, "u_c": 0.24,
        "budget": [{"name": "repeatability", "type": "A", "u": 0.2, "sensitivity": 1.0,
                    "nu": 9, "averages": True, "contribution": 0.2},
                   {"name": "camera intrinsics", "type": "B", "u": 0.13, "sensitivity": 1.0,
                    "nu": None, "averages": False, "contribution": 0.13}],
        "not_included": ["thermal expansion of the sheet"]}}}
    rows, notes = budget_rows(d, ["x_mm"])
    assert [r[1] for r in rows] == ["repeatability", "camera intrinsics",
                                    "combined u_c; ν_eff; k; expanded U"]
    assert rows[1][6] == "∞" and rows[1][7] == "no" and rows[2][3] == "0.24"
    assert notes == ["Not included (x (mm)): thermal expansion of the sheet"]


def test_reproduction_report_says_what_its_data_is_and_numbers_do_not_collide(tmp_path):
    out = tmp_path / "rep.pdf"
    info = build_reproduction_report(
        out, study="see-nxt", rows=[{"quantity": "a", "published": 1.0, "derived": 1.0}],
        sections=[("Table 2: accuracy of the paper", [{"quantity": "b", "derived": 2.0}])],
        data_origin="real measurements: the authors' published marker files")
    page1 = pdf_pages(out)[0]
    assert "real measurements" in page1
    assert not any(re.match(r"Table \d+: Table \d", t) for t in info.tables)
    assert any("the study's Table 2" in t for t in info.tables)


def test_plugin_document_api_keeps_markup_optional_subtitle_and_flowable_cells(tmp_path):
    """docs/writing-a-kind.md offers ReportDocument to outside kinds: its documented calls work."""
    from reportlab.platypus import Paragraph

    from seeprobe.report.document import ReportDocument

    doc = ReportDocument("Plugin kind")
    doc.title_block("Plugin kind")  # no subtitle
    doc.paragraph("<b>bold</b> & plain", markup=True)
    doc.paragraph("a < b & c")  # escaped, not markup
    doc.table(["what", "cell"], [["flowable", Paragraph("<i>own</i>", doc.styles["cell"])],
                                 ["text", "1.0"]], "Mixed cells")
    doc.save(tmp_path / "plugin.pdf")
    text = "".join(p.extract_text() for p in PdfReader(tmp_path / "plugin.pdf").pages)
    assert "bold & plain" in text and "<b>" not in text
    assert "a < b & c" in text and "own" in text
