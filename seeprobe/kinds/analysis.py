"""The analysis every kind shares: settings resolved once, and the measurement-table
analysis of a run (outliers, normality, Welch, ISO 9283 / 5725, GUM)."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import yaml

from seeprobe.conventions import InputError
from seeprobe.conventions.analysis import DEFAULT_POLICY


@dataclass(frozen=True)
class AnalysisSettings:
    """What to compute; the command line's flags over the protocol's ``analysis`` section
    over the defaults (:func:`resolve_settings`)."""

    metrics: tuple[str, ...] | None = None
    outliers: str = DEFAULT_POLICY
    alpha: float = 0.05
    pairs: str = "same-nominal"


def protocol_doc(protocol_yaml: str | None) -> dict | None:
    """A run's stored effective protocol as a mapping; ``None`` when it cannot be read."""
    try:
        doc = yaml.safe_load(protocol_yaml or "") or {}
    except yaml.YAMLError:
        return None
    return doc if isinstance(doc, dict) else {}


def protocol_section(protocol_yaml: str | None, name: str) -> dict:
    """The mapping ``name`` of a run's stored protocol ({} when absent or unreadable)."""
    section = (protocol_doc(protocol_yaml) or {}).get(name)
    return section if isinstance(section, dict) else {}


def acceptance_of(protocol: dict) -> dict | None:
    """The protocol's ``acceptance`` section, validated and with defaults, or ``None``."""
    from pydantic import ValidationError

    from seeprobe.protocol.sections import AcceptanceSection

    section = protocol.get("acceptance")
    if section is None:
        return None
    try:
        return AcceptanceSection.model_validate(section).model_dump()
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"])
        raise InputError(f"acceptance{'.' + where if where else ''}: {first['msg']}") from None


def add_conformity(doc: dict, acceptance: dict | None) -> None:
    """``doc["conformity"]``: every declared limit's result (pass / conditional / fail)."""
    if not acceptance:
        return
    from seeprobe.stats.conformity import evaluate

    result = evaluate(doc, acceptance)
    doc["conformity"] = result.to_dict()
    for name in result.not_found:
        doc.setdefault("warnings", []).append(
            f"acceptance.{name}: no such statistic in the analysis; limit not evaluated")


def resolve_settings(section: dict, metrics=None, outliers: str | None = None,
                     alpha: float | None = None, pairs: str | None = None) -> AnalysisSettings:
    """Flags (``None``: not given) override the protocol's ``analysis`` section, which
    overrides the defaults.

    Examples
    --------
    >>> resolve_settings({"alpha": 0.01}, outliers="none")
    AnalysisSettings(metrics=None, outliers='none', alpha=0.01, pairs='same-nominal')
    """
    chosen = list(metrics) if metrics else (list(section.get("metrics") or []) or None)
    return AnalysisSettings(
        metrics=tuple(chosen) if chosen else None,
        outliers=outliers if outliers is not None else str(section.get("outliers")
                                                           or DEFAULT_POLICY),
        alpha=alpha if alpha is not None else float(section.get("alpha", 0.05)),
        pairs=pairs or str(section.get("pairs") or "same-nominal"),
    )


def run_source(run) -> dict[str, Any]:
    """The ``source`` block of a run's analysis document."""
    return {"run_id": run.run_id, "kind": run.kind, "status": run.status,
            "protocol_hash": run.protocol_hash}


def run_header(store, run, outliers: str) -> tuple[dict[str, Any], list]:
    """The common head of a run's analysis document (source, sample counts, the failed
    samples, the outlier statement, warnings) and the run's ok sample records."""
    records = list(store.iter_samples(run.run_id))
    failed = [r for r in records if r.status != "ok"]
    doc: dict[str, Any] = {
        "source": run_source(run),
        "n_samples": len(records),
        "n_failed": len(failed),
        "failed": [{"condition": r.condition, "trial": r.trial, "sample": r.sample,
                    "reason": r.reason} for r in failed],
        "outliers": outliers,
        "warnings": [],
    }
    if run.status != "completed":
        doc["warnings"].append(f"run {run.run_id} is {run.status}: analysed what is stored")
    return doc, [r for r in records if r.status == "ok"]


def analyze_table(table, settings: AnalysisSettings, source: str,
                  kind: str | None = None) -> dict:
    """``analyze_table(...).to_dict()``; a bad setting or table raises :class:`InputError`."""
    from seeprobe.stats.analysis import analyze_table as stats_analyze_table

    return stats_analyze_table(table, outliers=settings.outliers, alpha=settings.alpha,
                               metrics=list(settings.metrics) if settings.metrics else None,
                               pairs=settings.pairs, source=source, kind=kind).to_dict()


def analyze_table_run(store, run, settings: AnalysisSettings) -> dict:
    """The measurement-table analysis of a stored run (the planar kinds' analysis)."""
    from seeprobe.store import samples_table

    doc = analyze_table(samples_table(store, run.run_id), settings, f"run {run.run_id}",
                        kind=run.kind)
    doc["source"] = run_source(run)
    if run.status != "completed":
        doc["warnings"].append(f"run {run.run_id} is {run.status}: analysed what is stored")
    try:  # the outlier policy and the excluded samples join the run's provenance
        recorded = {k: doc[k] for k in ("outlier_policy", "alpha", "excluded", "metrics")}
        store.update_provenance(run.run_id, lambda p: replace(p, analysis=recorded))
    except Exception as exc:  # a read-only store still gets its analysis
        doc["warnings"].append(f"run {run.run_id}: analysis not recorded in the store ({exc})")
    return doc
