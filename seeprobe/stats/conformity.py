"""Conformity of measured statistics with declared acceptance limits (ILAC-G8 decision rules).

A protocol's ``acceptance:`` section names limits on statistics that the analysis document
(``analyze --json``) already holds: ISO 9283 figures per group (``RP_l_mm``, ``AP_P_mm``),
a dotted path into a group (``mean.x_mm``), or ISO 230-2 figures per axis (``R_mm``).

Decision rules (ILAC-G8:2019, JCGM 106:2012 §8):

- ``simple``: pass iff the measured value lies inside the tolerance interval.
- ``guarded``: the expanded uncertainty U is the guard band w. Pass iff the value lies at
  least U inside every limit; fail iff it lies more than U outside a limit; otherwise the
  result is ``conditional`` (inside the guard band: conformity is neither shown nor
  refuted at the stated coverage). A statistic without a U falls back to ``simple``, and
  the result says so.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from typing import Any

from seeprobe.conventions import at_path

RESULTS = ("pass", "conditional", "fail", "not evaluated")


@dataclass(frozen=True)
class LimitResult:
    """One declared limit applied to one group (or axis, or pose)."""

    scope: str  # group name, ISO 230-2 axis, or pose
    statistic: str  # as declared, e.g. "RP_l_mm"
    value: float | None
    U: float | None  # noqa: N815 - the GUM's symbol
    min: float | None
    max: float | None
    rule: str  # the rule applied: "simple" | "guarded"
    declared_rule: str
    result: str  # one of RESULTS
    note: str = ""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class Conformity:
    """Every limit's result and the overall verdict (``pass`` only when all pass)."""

    rule: str
    limits: tuple[LimitResult, ...]
    not_found: tuple[str, ...] = field(default=())

    @property
    def verdict(self) -> str:
        results = {r.result for r in self.limits}
        if self.not_found:
            results.add("not evaluated")
        for worst in ("fail", "not evaluated", "conditional"):
            if worst in results:
                return worst
        return "pass" if results else "not evaluated"

    def to_dict(self) -> dict[str, Any]:
        counts = {r: sum(1 for x in self.limits if x.result == r) for r in RESULTS}
        return {"rule": self.rule, "verdict": self.verdict, "counts": counts,
                "limits": [r.to_dict() for r in self.limits],
                "not_found": list(self.not_found)}


def _finite(v: Any) -> float | None:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    return float(v) if math.isfinite(float(v)) else None


def decide(value: float | None, lo: float | None, hi: float | None, U: float | None,  # noqa: N803
           rule: str) -> tuple[str, str]:
    """``(result, rule applied)`` of one value against ``[lo, hi]``.

    Examples
    --------
    >>> decide(0.04, None, 0.05, None, "simple")
    ('pass', 'simple')
    >>> decide(0.04, None, 0.05, 0.02, "guarded")  # 0.04 + 0.02 > 0.05: in the guard band
    ('conditional', 'guarded')
    >>> decide(0.08, None, 0.05, 0.02, "guarded")
    ('fail', 'guarded')
    >>> decide(0.04, None, 0.05, None, "guarded")  # no U: the simple rule
    ('pass', 'simple')
    """
    if value is None:
        return "not evaluated", rule
    applied = rule if rule == "guarded" and U is not None else "simple"
    w = abs(U) if applied == "guarded" else 0.0
    inside_by = min(hi - value if hi is not None else math.inf,
                    value - lo if lo is not None else math.inf)
    if inside_by >= w:
        return "pass", applied
    if inside_by < -w or applied == "simple":
        return "fail", applied
    return "conditional", applied


def resolve(scope_doc: dict, statistic: str) -> tuple[bool, float | None, float | None]:
    """``(found, value, U)`` of ``statistic`` in one group's (axis', pose's) document.

    A plain name is looked up in the group, then among its ISO 9283 figures; a dotted
    path walks the document. ``mean.<col>`` takes U from ``uncertainty.<col>.U``; a node
    ``{"value": ..., "U": ...}`` gives both; a parent holding ``U: {leaf: ...}`` or
    ``U_<leaf>`` gives the U of a leaf.

    Examples
    --------
    >>> resolve({"iso9283": {"RP_l_mm": 0.03}}, "RP_l_mm")
    (True, 0.03, None)
    >>> resolve({"mean": {"x_mm": 1.5}, "uncertainty": {"x_mm": {"U": 0.2}}}, "mean.x_mm")
    (True, 1.5, 0.2)
    """
    path = statistic.split(".")
    candidates = [path] if len(path) > 1 else [path, ["iso9283", *path]]
    for p in candidates:
        parent = at_path(scope_doc, p[:-1])  # the group itself for a plain name
        if not isinstance(parent, dict) or p[-1] not in parent:
            continue
        node = parent[p[-1]]
        if isinstance(node, dict):
            return True, _finite(node.get("value")), _finite(node.get("U"))
        U = None  # noqa: N806
        if p[0] == "mean" and len(p) == 2:
            U = _finite(at_path(scope_doc, ["uncertainty", p[1], "U"]))  # noqa: N806
        if U is None and isinstance(parent.get("U"), dict):
            U = _finite(parent["U"].get(p[-1]))  # noqa: N806
        if U is None:
            U = _finite(parent.get(f"U_{p[-1]}"))  # noqa: N806
        return True, _finite(node), U
    return False, None, None


def scopes(analysis: dict) -> Iterator[tuple[str, dict]]:
    """``(name, document)`` of every group, ISO 230-2 axis and ISO 9283 pose."""
    for name, d in (analysis.get("conditions") or {}).items():
        if isinstance(d, dict):
            yield str(name), d
    iso230 = analysis.get("iso230_2")
    if isinstance(iso230, dict) and iso230:
        if any(k.endswith("_mm") for k in iso230):
            yield "axis", iso230
        else:
            for axis, d in iso230.items():
                if isinstance(d, dict):
                    yield str(axis), d
    poses = analysis.get("iso9283")
    if isinstance(poses, dict) and not analysis.get("conditions"):
        for pose, d in poses.items():
            if isinstance(d, dict):
                yield str(pose), {"iso9283": d}


def _bounds(spec: Any) -> tuple[float | None, float | None, str | None]:
    if isinstance(spec, dict):
        return _finite(spec.get("min")), _finite(spec.get("max")), spec.get("rule")
    return None, _finite(spec), None


def evaluate(analysis: dict, acceptance: dict) -> Conformity:
    """Apply the ``acceptance`` section (``AcceptanceSection.model_dump()``) to an analysis
    document; names that resolve nowhere are listed in ``not_found``."""
    rule = str(acceptance.get("rule") or "simple")
    docs = dict(scopes(analysis))
    out: list[LimitResult] = []
    missing: list[str] = []

    def apply(scope: str, stat: str, spec: Any) -> bool:
        found, value, U = resolve(docs[scope], stat)  # noqa: N806
        if not found:
            return False
        lo, hi, own_rule = _bounds(spec)
        declared = str(own_rule or rule)
        result, applied = decide(value, lo, hi, U, declared)
        note = ""
        if declared == "guarded" and applied == "simple":
            note = "no expanded uncertainty U for this statistic: simple acceptance"
        if value is None:
            note = "the statistic is not defined for this group (too few samples?)"
        out.append(LimitResult(scope, stat, value, U, lo, hi, applied, declared, result, note))
        return True

    specific = {str(g): dict(v or {}) for g, v in (acceptance.get("groups") or {}).items()}
    for stat, spec in (acceptance.get("limits") or {}).items():
        hits = [apply(scope, stat, spec) for scope in docs
                if stat not in specific.get(scope, {})]
        if not any(hits) and not any(stat in v for v in specific.values()):
            missing.append(f"limits.{stat}")
    for scope, limits in specific.items():
        for stat, spec in limits.items():
            if scope not in docs:
                missing.append(f"groups.{scope}.{stat} (no group, axis or pose {scope!r})")
            elif not apply(scope, stat, spec):
                missing.append(f"groups.{scope}.{stat}")
    return Conformity(rule, tuple(out), tuple(missing))
