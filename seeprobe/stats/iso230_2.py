"""ISO 230-2:2014 accuracy and repeatability of positioning of numerically controlled axes.

Notation of the standard (clause 2): P_i target position i, P_ij the measured actual position
at the j-th approach, x_ij = P_ij - P_i the positional deviation; up = positive approach
direction, down = negative. For each target: mean unidirectional deviation xbar_i up/down,
mean bidirectional deviation xbar_i = (xbar_i_up + xbar_i_down)/2, reversal value
B_i = xbar_i_up - xbar_i_down, unidirectional standard uncertainty estimate s_i (ddof=1),
unidirectional repeatability R_i = 4 s_i, bidirectional repeatability
R_i = max(2 s_i_up + 2 s_i_down + |B_i|, R_i_up, R_i_down). For the axis:
B = max |B_i|, Bbar = mean B_i, R_up = max R_i_up, R_down = max R_i_down, R = max R_i,
E_up = max xbar_i_up - min xbar_i_up (E_down alike), E = max(xbar_i_up, xbar_i_down) -
min(xbar_i_up, xbar_i_down), M = max xbar_i - min xbar_i, A_up = max(xbar_i_up + 2 s_i_up) -
min(xbar_i_up - 2 s_i_up) (A_down alike), A = max over both directions of (xbar + 2 s) - min
over both directions of (xbar - 2 s). By construction M <= E, E >= E_up, E_down, R >= R_up,
R_down.

The figures are unit-generic: linear axes in mm (deviations in mm), rotary axes (clause
2.2: angular deviations of a rotary axis) with targets in degrees and deviations in arcsec,
or any other pair; keys carry the unit (``B_mm``, ``B_arcsec``, ``target_deg``).

The standard asks for 5 approaches each way at every target (clause 4.3.2) and at least 5
targets per metre (at least 5 in all); fewer are analysed with a warning.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

__all__ = ["ISO2302Result", "ISO2302Target", "iso230_2", "iso230_2_deviations", "iso230_2_table"]

#: per-target figures that carry the deviation unit (``n_up``, ``n_down`` are counts)
_TARGET_FIGURES = ("mean_up", "mean_down", "mean", "B", "s_up", "s_down", "R_up", "R_down", "R")
#: axis figures, all in the deviation unit
_AXIS_FIGURES = ("B", "B_mean", "R_up", "R_down", "R", "E_up", "E_down", "E", "M", "A_up",
                 "A_down", "A")


@dataclass(frozen=True)
class ISO2302Target:
    """Per-target figures: ``target`` in ``target_unit``, deviations in ``unit``."""

    target: float
    n_up: int
    n_down: int
    mean_up: float
    mean_down: float
    mean: float
    B: float
    s_up: float
    s_down: float
    R_up: float
    R_down: float
    R: float
    target_unit: str = "mm"
    unit: str = "mm"

    def to_dict(self) -> dict:
        d: dict[str, Any] = {f"target_{self.target_unit}": self.target,
                             "n_up": self.n_up, "n_down": self.n_down}
        d.update({f"{k}_{self.unit}": getattr(self, k) for k in _TARGET_FIGURES})
        return d


@dataclass(frozen=True)
class ISO2302Result:
    """Axis figures of ISO 230-2, in ``unit``."""

    B: float
    B_mean: float
    R_up: float
    R_down: float
    R: float
    E_up: float
    E_down: float
    E: float
    M: float
    A_up: float
    A_down: float
    A: float
    targets: tuple[ISO2302Target, ...]
    warnings: tuple[str, ...] = ()
    unit: str = "mm"

    def to_dict(self) -> dict:
        d: dict[str, Any] = {f"{k}_{self.unit}": getattr(self, k) for k in _AXIS_FIGURES}
        d["targets"] = [t.to_dict() for t in self.targets]
        d["warnings"] = list(self.warnings)
        return d


def _std(x: np.ndarray) -> float:
    return float(np.std(x, ddof=1)) if x.size >= 2 else float("nan")


def iso230_2(target_mm, direction, actual_mm) -> ISO2302Result:
    """ISO 230-2 figures of one linear axis from flat arrays (mm).

    Parameters
    ----------
    target_mm : target position of each approach.
    direction : ``"up"`` or ``"down"`` per approach.
    actual_mm : measured actual position of each approach.
    """
    t = np.asarray(target_mm, dtype=float)
    return iso230_2_deviations(t, direction, np.asarray(actual_mm, dtype=float) - t)


def iso230_2_deviations(target, direction, deviation, *, target_unit: str = "mm",
                        unit: str = "mm") -> ISO2302Result:
    """ISO 230-2 figures of one axis from the positional deviation of each approach.

    Parameters
    ----------
    target : target position P_i of each approach, in ``target_unit``.
    direction : ``"up"`` or ``"down"`` per approach.
    deviation : x_ij = P_ij - P_i of each approach, in ``unit`` (a rotary axis: the
        angle's deviation wrapped to (-180, 180] degrees, converted to arcsec).
    target_unit, unit : the units the keys of :meth:`ISO2302Result.to_dict` carry.

    Examples
    --------
    >>> r = iso230_2_deviations([0, 0, 90, 90], ["up", "down"] * 2, [1.0, -1.0, 2.0, 0.0],
    ...                         target_unit="deg", unit="arcsec")
    >>> r.B, r.to_dict()["B_arcsec"], r.targets[1].to_dict()["target_deg"]
    (2.0, 2.0, 90.0)
    """
    t = np.asarray(target, dtype=float)
    x = np.asarray(deviation, dtype=float)
    d = np.asarray(direction).astype(str)
    bad = sorted(set(d) - {"up", "down"})
    if bad:
        raise ValueError(f"direction must be 'up' or 'down', got {bad[0]!r}")
    warnings: list[str] = []
    rows = []
    for target_value in np.unique(t):
        sel = t == target_value
        up, down = x[sel & (d == "up")], x[sel & (d == "down")]
        where = f"target {target_value:g} {target_unit}"
        if up.size == 0 or down.size == 0:
            raise ValueError(f"{where}: needs approaches in both directions")
        if min(up.size, down.size) < 5:
            warnings.append(f"{where}: {up.size} up / {down.size} down approaches,"
                            " ISO 230-2 asks for 5 each way")
        m_up, m_dn = float(up.mean()), float(down.mean())
        s_up, s_dn = _std(up), _std(down)
        B_i = m_up - m_dn
        R_up, R_dn = 4 * s_up, 4 * s_dn
        R_i = max(2 * s_up + 2 * s_dn + abs(B_i), R_up, R_dn)
        rows.append(ISO2302Target(float(target_value), int(up.size), int(down.size), m_up, m_dn,
                                  (m_up + m_dn) / 2, B_i, s_up, s_dn, R_up, R_dn, R_i,
                                  target_unit=target_unit, unit=unit))
    if len(rows) < 5:
        warnings.append(f"{len(rows)} target positions; ISO 230-2 asks for at least 5")
    mu = np.array([r.mean_up for r in rows])
    md = np.array([r.mean_down for r in rows])
    su = np.array([r.s_up for r in rows])
    sd = np.array([r.s_down for r in rows])
    both = np.concatenate([mu, md])
    return ISO2302Result(
        B=float(np.max(np.abs([r.B for r in rows]))),
        B_mean=float(np.mean([r.B for r in rows])),
        R_up=float(np.max([r.R_up for r in rows])),
        R_down=float(np.max([r.R_down for r in rows])),
        R=float(np.max([r.R for r in rows])),
        E_up=float(mu.max() - mu.min()),
        E_down=float(md.max() - md.min()),
        E=float(both.max() - both.min()),
        M=float(np.max([r.mean for r in rows]) - np.min([r.mean for r in rows])),
        A_up=float(np.max(mu + 2 * su) - np.min(mu - 2 * su)),
        A_down=float(np.max(md + 2 * sd) - np.min(md - 2 * sd)),
        A=float(max(np.max(mu + 2 * su), np.max(md + 2 * sd))
                - min(np.min(mu - 2 * su), np.min(md - 2 * sd))),
        targets=tuple(rows),
        warnings=tuple(warnings),
        unit=unit,
    )


def iso230_2_table(table: pd.DataFrame) -> dict[str | None, ISO2302Result]:
    """Figures per axis of a table ``target_mm, direction, cycle, actual_mm[, axis]``.

    The key is the axis name, or None when the table has no ``axis`` column.
    """
    if "axis" not in table.columns:
        return {None: iso230_2(table["target_mm"], table["direction"], table["actual_mm"])}
    return {str(axis): iso230_2(part["target_mm"], part["direction"], part["actual_mm"])
            for axis, part in table.groupby("axis", sort=False)}
