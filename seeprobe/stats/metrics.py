"""Accuracy and precision: the seed report's own definitions (labelled), ISO 9283, ISO 5725, GUM.

- ``seed_accuracy`` = |desired - mean| / |desired| and ``seed_precision`` = 1 / sigma are the
  course report's definitions, reproduced so its tables can be compared. They are not
  standard: the first depends on where the origin is and is undefined at desired = 0, the
  second has the inverse unit of the variable.
- ISO 9283:1998 clause 7.2 (pose accuracy AP) and 7.3 (pose repeatability RP).
- ISO 5725-1/-2/-4 vocabulary in one laboratory: trueness as bias against the accepted
  reference (the nominal), precision as repeatability standard deviation s_r and limit r.
- GUM (JCGM 100:2008): type-A standard uncertainty of the mean (the scatter, which holds the
  instrument's random noise), type-B terms from the declared systematic sources (``us_``
  columns), an itemised budget, Welch-Satterthwaite nu_eff, k = t_{(1+p)/2}(nu_eff), U = k u_c.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
from scipy import stats

from seeprobe.conventions import wrap_deg
from seeprobe.stats.tests import welch_satterthwaite_df

__all__ = ["BudgetRow", "ISO5725Result", "ISO9283Result", "Uncertainty", "gum_uncertainty",
           "iso5725", "iso9283", "seed_accuracy", "seed_precision"]

SEED_LABEL = "seed report definition (not a standard)"


def seed_accuracy(desired: float, mean: float) -> float | None:
    """The seed's accuracy |desired - mean| / |desired|; None where desired = 0 or unknown."""
    if desired is None or mean is None or not (math.isfinite(desired) and math.isfinite(mean)):
        return None
    if desired == 0:
        return None
    return abs(desired - mean) / abs(desired)


def seed_precision(std: float) -> float | None:
    """The seed's precision 1 / sigma (sigma with ddof=1); None where sigma is 0 or unknown."""
    if std is None or not math.isfinite(std) or std <= 0:
        return None
    return 1.0 / std


@dataclass(frozen=True)
class ISO9283Result:
    """ISO 9283 pose accuracy and repeatability of one commanded pose.

    Position: AP_x = xbar - x_c (per axis), AP_P = |barycentre - commanded|,
    l_j = |P_j - barycentre|, RP_l = lbar + 3 S_l. Orientation (per angle a):
    AP_a = abar - a_c, RP_a = +-3 S_a. Distances in the unit of the position columns.
    """

    n: int
    barycentre: dict
    AP: dict  # per axis, may be empty without nominal
    AP_P: float | None
    l_mean: float | None
    S_l: float | None
    RP_l: float | None
    AP_orientation: dict
    RP_orientation: dict
    unit: str

    def to_dict(self) -> dict:
        u = self.unit
        return {
            "n": self.n,
            "barycentre": self.barycentre,
            "AP": self.AP,
            f"AP_P_{u}": self.AP_P,
            f"l_mean_{u}": self.l_mean,
            f"S_l_{u}": self.S_l,
            f"RP_l_{u}": self.RP_l,
            "AP_orientation": self.AP_orientation,
            "RP_orientation": self.RP_orientation,
            "note": None if self.n >= 30 else
            f"n = {self.n}: ISO 9283 (7.1) measures each pose over 30 cycles",
        }


def iso9283(positions, position_variables: tuple[str, ...], nominal_position=None,
            orientations=None, orientation_variables: tuple[str, ...] = (),
            nominal_orientation=None, unit: str = "mm") -> ISO9283Result:
    """ISO 9283 AP/RP of n attained poses (rows) for one commanded pose.

    ``orientations`` are angles in degrees, already unwrapped about their circular mean.
    Missing nominal values give None for the AP terms.
    """
    P = np.atleast_2d(np.asarray(positions, dtype=float))
    n = P.shape[0]
    bary = P.mean(axis=0)
    barycentre = {v: float(c) for v, c in zip(position_variables, bary, strict=True)}
    AP: dict = {}
    AP_P = None
    if nominal_position is not None:
        nom = np.asarray(nominal_position, dtype=float)
        dev = bary - nom
        AP = {v: (float(d) if math.isfinite(d) else None)
              for v, d in zip(position_variables, dev, strict=True)}
        AP_P = float(np.linalg.norm(dev)) if np.all(np.isfinite(dev)) else None
    l = np.linalg.norm(P - bary, axis=1)
    l_mean = float(l.mean()) if n else None
    S_l = float(np.std(l, ddof=1)) if n >= 2 else None
    RP_l = l_mean + 3 * S_l if S_l is not None else None
    AP_o: dict = {}
    RP_o: dict = {}
    if orientations is not None and len(orientation_variables):
        O = np.atleast_2d(np.asarray(orientations, dtype=float))
        means = O.mean(axis=0)
        for i, v in enumerate(orientation_variables):
            RP_o[v] = float(3 * np.std(O[:, i], ddof=1)) if n >= 2 else None
            if nominal_orientation is not None and math.isfinite(nominal_orientation[i]):
                d = means[i] - nominal_orientation[i]
                AP_o[v] = float(wrap_deg(d))
    return ISO9283Result(n, barycentre, AP, AP_P, l_mean, S_l, RP_l, AP_o, RP_o, unit)


@dataclass(frozen=True)
class ISO5725Result:
    """Trueness and precision of one variable (ISO 5725 terms, one laboratory)."""

    n: int
    bias: float | None  # mean - reference
    bias_ci: tuple[float | None, float | None]
    bias_significant: bool | None
    s_r: float | None  # repeatability standard deviation
    r_limit: float | None  # repeatability limit 2.8 s_r (95 %, two results)
    level: float

    def to_dict(self) -> dict:
        return {**asdict(self), "bias_ci": list(self.bias_ci)}


def iso5725(x, reference: float | None, level: float = 0.95) -> ISO5725Result:
    """Bias (trueness) with its t interval and the repeatability s_r and limit r.

    r = z_{(1+level)/2} sqrt(2) s_r (= 2.77 s_r, written 2.8 s_r in ISO 5725-6). The bias
    is significant when the reference lies outside its t interval (ISO 5725-4 6.2.3 uses the
    same comparison).
    """
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    n = x.size
    s_r = float(np.std(x, ddof=1)) if n >= 2 else None
    r_limit = float(stats.norm.ppf(0.5 + level / 2) * math.sqrt(2) * s_r) if s_r is not None \
        else None
    if reference is None or not math.isfinite(reference) or n == 0:
        return ISO5725Result(n, None, (None, None), None, s_r, r_limit, level)
    bias = float(np.mean(x) - reference)
    if n < 2:
        return ISO5725Result(n, bias, (None, None), None, s_r, r_limit, level)
    half = float(stats.t.ppf(0.5 + level / 2, n - 1) * s_r / math.sqrt(n))
    ci = (bias - half, bias + half)
    return ISO5725Result(n, bias, ci, not (ci[0] <= 0.0 <= ci[1]), s_r, r_limit, level)


@dataclass(frozen=True)
class BudgetRow:
    """One component of a GUM budget (DESIGN.md, Uncertainty).

    ``u`` is the standard uncertainty in the measurand's unit after the sensitivity, i.e. the
    contribution is ``|sensitivity| * u_input``; here every input is already expressed in the
    measurand's unit, so ``sensitivity`` is 1 unless stated. ``averages`` says whether the
    component was divided by sqrt(n) over the samples (only the type-A scatter is).
    """

    name: str
    type: str  # "A" | "B"
    u: float
    sensitivity: float = 1.0
    nu: float | None = None  # None: infinite degrees of freedom
    averages: bool = False

    @property
    def contribution(self) -> float:
        return abs(self.sensitivity) * self.u

    def to_dict(self) -> dict:
        return {**asdict(self), "contribution": self.contribution}


@dataclass(frozen=True)
class Uncertainty:
    """GUM uncertainty of the mean of one variable, with its itemised budget."""

    value: float | None
    u_a: float | None
    nu_a: int
    u_b: float | None
    u: float | None
    nu_eff: float | None
    k: float | None
    U: float | None
    level: float
    unit: str
    budget: tuple[BudgetRow, ...] = ()
    not_included: tuple[str, ...] = ()
    instrument_u_rms: float | None = None  # diagnostic: RMS of the per-sample random u

    @property
    def statement(self) -> str | None:
        if self.U is None or self.value is None:
            return None
        nu = "inf" if self.nu_eff is None or math.isinf(self.nu_eff) else f"{self.nu_eff:.1f}"
        digits = _digits(self.U)
        return (f"({self.value:.{digits}f} ± {self.U:.{digits}f}) {self.unit}, "
                f"k = {self.k:.2f}, ν = {nu}, p = {self.level:g}")

    def to_dict(self) -> dict:
        nu_eff = None if self.nu_eff is None or math.isinf(self.nu_eff) else self.nu_eff
        return {"value": self.value, "u_A": self.u_a, "nu_A": self.nu_a, "u_B": self.u_b,
                "u": self.u, "u_c": self.u, "nu_eff": nu_eff, "k": self.k, "U": self.U,
                "level": self.level, "statement": self.statement,
                "budget": [r.to_dict() for r in self.budget],
                "not_included": list(self.not_included),
                "instrument_u_rms": self.instrument_u_rms}


def _digits(U: float) -> int:
    """Decimals that give U two significant digits (GUM 7.2.6)."""
    if U <= 0 or not math.isfinite(U):
        return 3
    return max(0, 1 - int(math.floor(math.log10(U))))


def gum_uncertainty(x, instrument_u=None, level: float = 0.95, unit: str = "",
                    systematic: Sequence[tuple[str, float]] = ()) -> Uncertainty:
    """Expanded uncertainty of the mean of ``x`` with its itemised budget (JCGM 100:2008).

    Type A: u_A = s / sqrt(n), nu_A = n - 1 (the scatter between samples; it already holds
    the instrument's random noise). ``instrument_u`` are the per-sample *random* standard
    uncertainties (the ``u_<col>`` column): they are part of that scatter and are NOT added
    again (DESIGN.md); their RMS is kept as a diagnostic. ``systematic`` are
    ``(name, u)`` type-B components common to all samples (the ``us_<col>`` column, declared
    sources), in the measurand's unit, with nu = inf; they do not average over samples.
    u_c = sqrt(u_A^2 + sum u_B^2), nu_eff by Welch-Satterthwaite, k = t_{(1+level)/2}(nu_eff),
    U = k u_c.

    Examples
    --------
    >>> r = gum_uncertainty([1.0, 2.0, 3.0], unit="mm")
    >>> round(r.u, 4), r.budget[0].type
    (0.5774, 'A')
    """
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    n = x.size
    value = float(np.mean(x)) if n else None
    u_rms = None
    if instrument_u is not None:
        ui = np.asarray(instrument_u, dtype=float)
        ui = ui[np.isfinite(ui)]
        if ui.size:
            u_rms = float(math.sqrt(np.mean(ui**2)))
    rows_b = tuple(BudgetRow(nm, "B", float(u)) for nm, u in systematic
                   if u is not None and math.isfinite(u) and u > 0)
    u_b = math.sqrt(sum(r.u**2 for r in rows_b)) if rows_b else None
    missing = () if rows_b else ("systematic instrument errors (no us_ column, no declared"
                                 " source)",)
    common = {"level": level, "unit": unit, "not_included": missing,
              "instrument_u_rms": u_rms}
    if n < 2:
        return Uncertainty(value, None, max(n - 1, 0), u_b, None, None, None, None,
                           budget=rows_b, **common)
    u_a = float(np.std(x, ddof=1) / math.sqrt(n))
    budget = (BudgetRow("scatter of the samples (s/√n)", "A", u_a, nu=float(n - 1),
                        averages=True), *rows_b)
    terms = [r.contribution**2 for r in budget]
    dofs = [math.inf if r.nu is None else r.nu for r in budget]
    u_c = math.sqrt(sum(terms))
    if not math.isfinite(u_c):  # overflow of the spread: no honest statement possible
        return Uncertainty(value, None, n - 1, u_b, None, None, None, None, budget=budget,
                           **common)
    if u_c == 0:
        return Uncertainty(value, u_a, n - 1, u_b, 0.0, None, None, None, budget=budget,
                           **common)
    nu_eff = welch_satterthwaite_df(terms, dofs)
    if not nu_eff > 0:
        return Uncertainty(value, u_a, n - 1, u_b, u_c, None, None, None, budget=budget,
                           **common)
    k = float(stats.norm.ppf(0.5 + level / 2)) if math.isinf(nu_eff) else \
        float(stats.t.ppf(0.5 + level / 2, nu_eff))
    return Uncertainty(value, u_a, n - 1, u_b, u_c, float(nu_eff), k, k * u_c, budget=budget,
                       **common)
