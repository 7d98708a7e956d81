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

The standard asks for 5 approaches each way at every target (clause 4.3.2) and at least 5
targets per metre (at least 5 in all); fewer are analysed with a warning.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

__all__ = ["ISO2302Result", "ISO2302Target", "iso230_2", "iso230_2_table"]


@dataclass(frozen=True)
class ISO2302Target:
    """Per-target figures (all in mm)."""

    target_mm: float
    n_up: int
    n_down: int
    mean_up_mm: float
    mean_down_mm: float
    mean_mm: float
    B_mm: float
    s_up_mm: float
    s_down_mm: float
    R_up_mm: float
    R_down_mm: float
    R_mm: float

    def to_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass(frozen=True)
class ISO2302Result:
    """Axis figures of ISO 230-2 (mm)."""

    B_mm: float
    B_mean_mm: float
    R_up_mm: float
    R_down_mm: float
    R_mm: float
    E_up_mm: float
    E_down_mm: float
    E_mm: float
    M_mm: float
    A_up_mm: float
    A_down_mm: float
    A_mm: float
    targets: tuple[ISO2302Target, ...]
    warnings: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        d = {k: v for k, v in self.__dict__.items() if k not in ("targets", "warnings")}
        d["targets"] = [t.to_dict() for t in self.targets]
        d["warnings"] = list(self.warnings)
        return d


def _std(x: np.ndarray) -> float:
    return float(np.std(x, ddof=1)) if x.size >= 2 else float("nan")


def iso230_2(target_mm, direction, actual_mm) -> ISO2302Result:
    """ISO 230-2 figures of one axis from flat arrays.

    Parameters
    ----------
    target_mm : target position of each approach.
    direction : ``"up"`` or ``"down"`` per approach.
    actual_mm : measured actual position of each approach.
    """
    t = np.asarray(target_mm, dtype=float)
    a = np.asarray(actual_mm, dtype=float)
    d = np.asarray(direction).astype(str)
    bad = sorted(set(d) - {"up", "down"})
    if bad:
        raise ValueError(f"direction must be 'up' or 'down', got {bad[0]!r}")
    x = a - t
    warnings: list[str] = []
    rows = []
    for target in np.unique(t):
        sel = t == target
        up, down = x[sel & (d == "up")], x[sel & (d == "down")]
        if up.size == 0 or down.size == 0:
            raise ValueError(f"target {target:g} mm: needs approaches in both directions")
        if min(up.size, down.size) < 5:
            warnings.append(f"target {target:g} mm: {up.size} up / {down.size} down approaches,"
                            " ISO 230-2 asks for 5 each way")
        m_up, m_dn = float(up.mean()), float(down.mean())
        s_up, s_dn = _std(up), _std(down)
        B_i = m_up - m_dn
        R_up, R_dn = 4 * s_up, 4 * s_dn
        R_i = max(2 * s_up + 2 * s_dn + abs(B_i), R_up, R_dn)
        rows.append(ISO2302Target(float(target), int(up.size), int(down.size), m_up, m_dn,
                                  (m_up + m_dn) / 2, B_i, s_up, s_dn, R_up, R_dn, R_i))
    if len(rows) < 5:
        warnings.append(f"{len(rows)} target positions; ISO 230-2 asks for at least 5")
    mu = np.array([r.mean_up_mm for r in rows])
    md = np.array([r.mean_down_mm for r in rows])
    su = np.array([r.s_up_mm for r in rows])
    sd = np.array([r.s_down_mm for r in rows])
    both = np.concatenate([mu, md])
    return ISO2302Result(
        B_mm=float(np.max(np.abs([r.B_mm for r in rows]))),
        B_mean_mm=float(np.mean([r.B_mm for r in rows])),
        R_up_mm=float(np.max([r.R_up_mm for r in rows])),
        R_down_mm=float(np.max([r.R_down_mm for r in rows])),
        R_mm=float(np.max([r.R_mm for r in rows])),
        E_up_mm=float(mu.max() - mu.min()),
        E_down_mm=float(md.max() - md.min()),
        E_mm=float(both.max() - both.min()),
        M_mm=float(np.max([r.mean_mm for r in rows]) - np.min([r.mean_mm for r in rows])),
        A_up_mm=float(np.max(mu + 2 * su) - np.min(mu - 2 * su)),
        A_down_mm=float(np.max(md + 2 * sd) - np.min(md - 2 * sd)),
        A_mm=float(max(np.max(mu + 2 * su), np.max(md + 2 * sd))
                   - min(np.min(mu - 2 * su), np.min(md - 2 * sd))),
        targets=tuple(rows),
        warnings=tuple(warnings),
    )


def iso230_2_table(table: pd.DataFrame) -> dict[str | None, ISO2302Result]:
    """Figures per axis of a table ``target_mm, direction, cycle, actual_mm[, axis]``.

    The key is the axis name, or None when the table has no ``axis`` column.
    """
    if "axis" not in table.columns:
        return {None: iso230_2(table["target_mm"], table["direction"], table["actual_mm"])}
    out: dict[str | None, ISO2302Result] = {}
    for axis, part in table.groupby("axis", sort=False):
        out[str(axis)] = iso230_2(part["target_mm"], part["direction"], part["actual_mm"])
    return out
