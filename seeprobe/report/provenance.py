"""Title block and provenance: who measured what, when, with which software and settings."""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any

from seeprobe.report.conditions import run_provenance
from seeprobe.report.document import ReportDocument
from seeprobe.report.formatting import humanize_key

#: Run fields shown first, in this order, with their labels.
_RUN_FIELDS = (
    ("run_id", "Run id"),
    ("protocol", "Protocol"),
    ("title", "Protocol title"),
    ("kind", "Study kind"),
    ("status", "Run status"),
    ("started", "Started (UTC)"),
    ("ended", "Ended (UTC)"),
    ("protocol_hash", "Protocol hash (SHA-256)"),
    ("seed", "Seed"),
    ("planned_samples", "Planned samples"),
    ("samples", "Stored samples"),
    ("failed", "Failed samples"),
)


def flatten(obj: Any, prefix: str = "") -> Iterator[tuple[str, Any]]:
    """Depth-first ``(dotted.key, scalar)`` pairs of nested dicts; short lists kept whole."""
    if isinstance(obj, dict):
        for key, value in obj.items():
            yield from flatten(value, f"{prefix}.{key}" if prefix else str(key))
    elif isinstance(obj, (list, tuple)) and any(isinstance(v, dict) for v in obj):
        for i, value in enumerate(obj):
            yield from flatten(value, f"{prefix}[{i}]")
    else:
        yield prefix, obj


def _text(value: Any, limit: int = 160) -> str:
    if isinstance(value, bool):
        text = "yes" if value else "no"
    elif isinstance(value, float):
        text = f"{value:.6g}"
    elif isinstance(value, (list, tuple)):
        text = "[" + ", ".join(_text(v, limit) for v in value) + "]"
    elif isinstance(value, dict):
        text = json.dumps(value, default=str)
    elif value is None:
        text = "—"
    else:
        text = str(value)
    return text if len(text) <= limit else text[: limit - 1] + "…"


#: Provenance keys and their labels; keys the report shows elsewhere are left out.
_PROVENANCE_LABELS = {"protocol_path": "Protocol file", "overrides": "Overrides (--set)",
                      "host": "Host", "hostname": "Host", "user": "User",
                      "platform": "Operating system", "measurement": "Measurement mode",
                      "seed": "Seed"}
_SHOWN_ELSEWHERE = ("inputs", "analysis", "outlier_policy", "alpha", "outliers")


#: Long provenance key prefixes and how the configuration table writes them.
_ABBREVIATIONS = (
    ("simulation.true_errors.", "true Φ: "),
    ("simulation.unmodelled.", "unmodelled: "),
    ("platform_doc.", "platform: "),
)

#: Provenance sub-trees laid out as a compact configuration table (device and camera).
_CONFIG_ROOTS = ("devices", "device", "camera", "sensor", "resumes")


def provenance_rows(run: dict | None, extra: dict[str, Any] | None = None
                    ) -> tuple[list[list[str]], list[list[str]]]:
    """The provenance as ``(rows, configuration)``.

    ``rows`` are ``[field, value]``: run fields, software versions (one row) and the other
    provenance entries, labelled; ``configuration`` are ``[key, value]`` rows of
    the device and camera configuration read back when the run opened its devices.
    """
    rows: list[list[str]] = []
    config: list[list[str]] = []
    if run:
        rows += [[label, _text(run[key])] for key, label in _RUN_FIELDS
                 if run.get(key) is not None]
        provenance = run_provenance(run)
        if provenance.versions:
            rows.append(["Software versions",
                         ", ".join(f"{k} {v}" for k, v in provenance.versions.items())])
        prov = provenance.to_dict()
        del prov["versions"]
        if "seed" in run:
            del prov["seed"]
        for key, value in flatten(prov):
            root = key.split(".")[0].split("[")[0]
            if root in _CONFIG_ROOTS:
                short = key.split(".", 1)[1] if key.startswith("devices.") else key
                for prefix, abbreviation in _ABBREVIATIONS:
                    if short.startswith(prefix):
                        short = abbreviation + short[len(prefix):]
                config.append([short, _text(value, 2000)])
            elif root in _SHOWN_ELSEWHERE:
                continue  # measurement conditions and analysis settings have their own tables
            elif key == "user" and value is None:
                continue
            else:
                label = _PROVENANCE_LABELS.get(key) or humanize_key(key.replace(".", " "))
                rows.append([label, _text(value, 2000)])
    rows += [[key, _text(value)] for key, value in (extra or {}).items()]
    return rows, config


def add_provenance_appendix(doc: ReportDocument, *, run: dict | None,
                            settings: dict[str, Any], generated: str) -> None:
    """Appendix: the analysis settings, the provenance and the device configuration."""
    doc.heading("Appendix A: analysis settings, provenance and configuration")
    settings_rows = [[k, _text(v)] for k, v in settings.items() if v is not None]
    settings_rows.append(["Report generated (UTC)", generated])
    doc.key_value_table(["Setting", "Value"], settings_rows, "Analysis settings of this report",
                        0.3)
    rows, config = provenance_rows(run)
    if rows:
        doc.key_value_table(["Provenance field", "Value"], rows,
                            "Provenance of the measurements (as recorded by the run store)", 0.3)
    if config:
        doc.table(["Setting", "Value"], config,
                  "Device and camera configuration read back when the run opened its devices",
                  col_widths=[0.4, 0.6])
