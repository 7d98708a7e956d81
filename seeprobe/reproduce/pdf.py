"""The PDF of a reproduction: its rows grouped into sections by id prefix."""

from __future__ import annotations

from pathlib import Path

from seeprobe.reproduce.result import ReproductionResult

#: id prefix -> section heading of the PDF
SECTION_HEADINGS = {
    "runs": "The protocol: runs per trajectory",
    "table2": "Table 2: observed parameters",
    "explain": "What the data shows",
    "sign": "Sign conventions",
    "icc": "Section 2.4.1: the true pose from the ICC",
    "fig16": "Fig. 16: right arc, true against achieved",
    "fig17": "Fig. 17: left arc, true against achieved",
    "fig18": "Fig. 18: straight, true against achieved",
    "chi2": "Section 2.4: chi-squared values",
    "welch": "Figs. 37-39: Welch tables (statcheck) and decisions",
    "precision": "Tables 6-8: precision = 1/sigma",
    "accuracy": "Tables 3-5: accuracy",
    "table9": "Table 9: one frame against the mean of 50",
    "sim": "Simulated arm: Table 9 done right",
    "position": "Position error on the validation circle (simulated platform)",
    "orientation": "Orientation error on the validation circle (simulated platform)",
    "reduction": "Reductions of the mean errors",
    "conclusion": "The paper's conclusions",
    "single_axis": "Single-axis distance checks (simulated platform)",
}


def _cell(v):
    return f"{v:.6g}" if isinstance(v, float) else v


def pdf_sections(result: ReproductionResult) -> list[tuple[str, list[dict]]]:
    """The rows grouped by their id prefix, in order, as (heading, rows) for the PDF."""
    groups: dict[str, list[dict]] = {}
    for r in result.rows:
        groups.setdefault(r.id.split(".", 1)[0], []).append({
            "quantity (id)": f"{r.quantity} [{r.id}]", "published": _cell(r.published),
            "recomputed": _cell(r.recomputed), "verdict": r.verdict, "note": r.note or ""})
    return [(SECTION_HEADINGS.get(k, k), rows) for k, rows in groups.items()]


def data_origin(study: str, data: Path | None) -> str:
    """Page 1 of a reproduction: real published data, or a simulated rig."""
    if study == "see-nxt":
        return ("real measurements: the NXT study's published marker files"
                + (f" ({data})" if data else ""))
    return ("the study's printed numbers, audited against each other, and runs of its "
            "protocol on a simulated rig / synthetic camera (the study published no raw data)")


def write_reproduction_pdf(result: ReproductionResult, path: Path, data: Path | None) -> None:
    """The reproduction's PDF report at ``path`` (``OSError`` when it cannot be written)."""
    from seeprobe.report.build import build_reproduction_report

    counts = result.counts()
    summary = (f"{len(result.rows)} published values audited: "
               + ", ".join(f"{v} {k}" for k, v in counts.items())
               + ". 'reproduced': within the tolerance declared in analysis/"
               f"{result.study}.yaml; 'differs': outside it (the note says why); 'not"
               " recomputable': the data or method was not published; 'inconsistent': the"
               " document contradicts itself. The JSON (--json) also gives each difference.")
    provenance = {"study": result.study, "analysis": f"analysis/{result.study}.yaml",
                  **{k: str(v) for k, v in result.provenance.items()}}
    build_reproduction_report(path, study=result.study, rows=[], sections=pdf_sections(result),
                              figures=list(result.figures), provenance=provenance,
                              title=result.title or None, summary=summary,
                              notes=list(result.findings),
                              data_origin=data_origin(result.study, data))
