"""Rows of a reproduction: a published number, the recomputed one, their difference, a verdict.

A verdict is one of

``reproduced``
    the recomputed value agrees with the published one within the declared tolerance;
``differs``
    it does not (the note says by how much and, where known, why);
``not recomputable``
    the data or the method needed to recompute it was not published (the note says what);
``inconsistent``
    the published document contradicts itself (a printed p that no df allows for its t, a
    difference column that is not the difference of its own columns, opposite signs).

Every verdict but ``reproduced`` carries its reason in ``note``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

from seeprobe.conventions import jsonable

VERDICTS = ("reproduced", "differs", "not recomputable", "inconsistent")

Value = float | int | str | None


@dataclass(frozen=True)
class Tolerance:
    """How close a recomputed value must be to the published one.

    Exactly one rule applies, in this order of precedence:

    abs : |recomputed - published| <= abs
    rel : |recomputed - published| <= rel * |published|
    factor : published / factor <= recomputed <= published * factor
    at_most : recomputed <= published (a published upper bound, "below 5 um")
    at_least : recomputed >= published (a published lower bound, "reduced by 79.46 %")
    equal : recomputed == published (strings: decisions)
    """

    abs: float | None = None
    rel: float | None = None
    factor: float | None = None
    at_most: bool = False
    at_least: bool = False
    equal: bool = False

    @classmethod
    def from_dict(cls, spec: dict[str, Any] | None) -> Tolerance:
        """Build from the YAML mapping ``{abs: 0.01}`` / ``{rel: 0.05}`` / ``{at_most: true}``."""
        if not spec:
            return cls(equal=True)
        unknown = set(spec) - {"abs", "rel", "factor", "at_most", "at_least", "equal"}
        if unknown:
            raise ValueError(f"unknown tolerance key(s) {sorted(unknown)}")
        return cls(**{k: (float(v) if k in ("abs", "rel", "factor") else bool(v))
                      for k, v in spec.items()})

    def text(self) -> str:
        """A short human reading of the rule."""
        if self.abs is not None:
            return f"|difference| <= {self.abs:g}"
        if self.rel is not None:
            return f"|difference| <= {100 * self.rel:g} % of the published value"
        if self.factor is not None:
            return f"within a factor of {self.factor:g}"
        if self.at_most:
            return "recomputed <= published"
        if self.at_least:
            return "recomputed >= published"
        return "equal"

    def holds(self, published: Value, recomputed: Value) -> bool:
        """Whether ``recomputed`` meets the rule against ``published``."""
        if isinstance(published, str) or isinstance(recomputed, str) or self.equal:
            return published == recomputed
        p, r = float(published), float(recomputed)
        eps = 1e-9 * max(1.0, abs(p))  # printed decimals: 0.01 must admit a 0.01 difference
        if self.abs is not None:
            return abs(r - p) <= self.abs + eps
        if self.rel is not None:
            return abs(r - p) <= self.rel * abs(p) + eps
        if self.factor is not None:
            return p / self.factor - eps <= r <= p * self.factor + eps
        if self.at_most:
            return r <= p + eps
        if self.at_least:
            return r >= p - eps
        return r == p


@dataclass(frozen=True)
class Row:
    """One audited number.

    Attributes
    ----------
    id : stable identifier, ``<published id>`` or ``<published id>.<computation>``.
    quantity : what the number is, with its table/figure and unit.
    published : the value as printed in the seed (a number, or a decision string).
    recomputed : the value recomputed here (None when not recomputable).
    difference : recomputed - published for numbers, else None.
    verdict : one of :data:`VERDICTS`.
    note : the reason for every verdict but ``reproduced``; optional otherwise.
    """

    id: str
    quantity: str
    published: Value
    recomputed: Value
    difference: float | None
    verdict: str
    note: str | None = None

    def __post_init__(self) -> None:
        if self.verdict not in VERDICTS:
            raise ValueError(f"row {self.id}: verdict {self.verdict!r} not in {VERDICTS}")
        if self.verdict != "reproduced" and not self.note:
            raise ValueError(f"row {self.id}: verdict {self.verdict!r} needs a note")

    def to_dict(self) -> dict[str, Any]:
        return jsonable(asdict(self))


def difference(published: Value, recomputed: Value) -> float | None:
    """``recomputed - published`` for two numbers, else None."""
    if isinstance(published, (int, float)) and isinstance(recomputed, (int, float)):
        if not isinstance(published, bool) and not isinstance(recomputed, bool):
            return float(recomputed) - float(published)
    return None


def compare(id: str, quantity: str, published: Value, recomputed: Value, tolerance: Tolerance, *,
            note: str | None = None, why_differs: str | None = None) -> Row:
    """A row whose verdict follows from ``tolerance``: ``reproduced`` or ``differs``.

    ``note`` is kept for every verdict; ``why_differs`` is added only when it differs (the
    tolerance rule is always named then).
    """
    if recomputed is None or (isinstance(recomputed, float) and not math.isfinite(recomputed)):
        return Row(id, quantity, published, None, None, "not recomputable",
                   note or "the recomputation gave no value")
    d = difference(published, recomputed)
    if tolerance.holds(published, recomputed):
        return Row(id, quantity, published, recomputed, d, "reproduced", note)
    parts = [p for p in (why_differs, note) if p]
    parts.append(f"tolerance: {tolerance.text()}")
    return Row(id, quantity, published, recomputed, d, "differs", "; ".join(parts))


@dataclass(frozen=True)
class ReproductionResult:
    """The audit of one study: its rows, plus figures and free-text findings for the PDF.

    ``figures`` holds ``(matplotlib Figure, caption)`` pairs (not serialised); ``findings`` short
    paragraphs a reviewer would write (also not part of the JSON contract, but printed
    in the PDF and on stderr).
    """

    study: str
    rows: tuple[Row, ...]
    findings: tuple[str, ...] = ()
    figures: tuple[Any, ...] = field(default=(), compare=False, repr=False)
    title: str = ""
    provenance: dict[str, Any] = field(default_factory=dict, compare=False)

    def to_dict(self) -> dict[str, Any]:
        return {"study": self.study, "title": self.title, "counts": self.counts(),
                "findings": list(self.findings), "provenance": dict(self.provenance),
                "rows": [r.to_dict() for r in self.rows]}

    def counts(self) -> dict[str, int]:
        """How many rows carry each verdict."""
        out = dict.fromkeys(VERDICTS, 0)
        for r in self.rows:
            out[r.verdict] += 1
        return out

    def row(self, id: str) -> Row:
        """The row with this id (KeyError if absent)."""
        for r in self.rows:
            if r.id == id:
                return r
        raise KeyError(id)
