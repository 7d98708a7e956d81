"""Analysis names shared by protocols, statistics and the command line (no scipy here):
the metric names, the outlier policies and their one parser."""

from __future__ import annotations

import re
from dataclasses import asdict, dataclass

#: Metric names of ``--metric`` and a protocol's ``analysis.metrics``.
ALL_METRICS = ("seed", "iso9283", "iso5725", "uncertainty", "pca", "hotelling", "iso230-2")
#: The default outlier policy (two-stage Chebyshev, per variable).
DEFAULT_POLICY = "chebyshev:0.1,0.01"
#: The outlier policies ``--outliers`` and a protocol's ``analysis.outliers`` accept.
POLICY_FORMS = ("none", "chebyshev:P1,P2", "chebyshev-unimodal:P1,P2", "mahalanobis:ALPHA")


class PolicyError(ValueError):
    """An outlier policy text that cannot be read: ``outlier policy 'TEXT': REASON``."""

    def __init__(self, text: str, reason: str):
        super().__init__(f"outlier policy {text!r}: {reason}")
        self.reason = reason


@dataclass(frozen=True)
class OutlierPolicy:
    """A parsed outlier policy.

    Attributes
    ----------
    method : ``"none"``, ``"chebyshev"``, ``"chebyshev-unimodal"`` or ``"mahalanobis"``.
    p1, p2 : stage-1 and stage-2 probabilities of the Chebyshev method.
    alpha : per-sample significance level of the Mahalanobis method.
    """

    method: str
    p1: float | None = None
    p2: float | None = None
    alpha: float | None = None

    @property
    def text(self) -> str:
        """The canonical policy text (``chebyshev:0.1,0.01``)."""
        if self.method == "none":
            return "none"
        if self.method == "mahalanobis":
            return f"mahalanobis:{self.alpha:g}"
        return f"{self.method}:{self.p1:g},{self.p2:g}"

    def to_dict(self) -> dict:
        return {**asdict(self), "text": self.text}


_NUM = r"([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)"


def parse_outlier_policy(text: str) -> OutlierPolicy:
    """Read an outlier policy, one of :data:`POLICY_FORMS`.

    Raises
    ------
    PolicyError
        With a one-line message saying what is accepted.
    """
    raw = (text or "").strip().lower()
    usage = f"expected {', '.join(POLICY_FORMS[:-1])} or {POLICY_FORMS[-1]}"
    if raw == "none":
        return OutlierPolicy("none")
    m = re.fullmatch(rf"(chebyshev|chebyshev-unimodal):\s*{_NUM}\s*,\s*{_NUM}", raw)
    if m:
        p1, p2 = float(m.group(2)), float(m.group(3))
        if not (0 < p2 < 1 and 0 < p1 < 1):
            raise PolicyError(text, "P1 and P2 must lie in (0, 1)")
        if p2 > p1:
            raise PolicyError(text, "P2 (final outlier likelihood) must not exceed P1")
        return OutlierPolicy(m.group(1), p1=p1, p2=p2)
    m = re.fullmatch(rf"mahalanobis:\s*{_NUM}", raw)
    if m:
        alpha = float(m.group(1))
        if not 0 < alpha < 1:
            raise PolicyError(text, "ALPHA must lie in (0, 1)")
        return OutlierPolicy("mahalanobis", alpha=alpha)
    raise PolicyError(text, usage)
