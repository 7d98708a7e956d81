"""Auditing the youBot study (Task 4) without its raw data, and showing the analysis done right.

- Figs. 37-39: statcheck-style. From each printed t and n = 20 per group the two-sided p is
  recomputed for every df Welch allows (19 .. 38); a printed p is ``reproduced`` when its
  rounding interval meets that range, else ``inconsistent``. The decisions are restated with
  the correct rule (reject iff p <= alpha) at the seed's alpha = 0.03 and at 0.05, and with
  Holm's correction (``seeprobe.stats.tests.holm``), against the seed's own rule (it rejects
  when p is *no smaller* than 0.03).
- Tables 6-8 (precision = 1/sigma) against Table 9 where both describe the same case; the rest,
  and Tables 3-5 (accuracy needs the desired poses), are ``not recomputable``.
- ``protocols/youbot-pick-place.yaml`` is run on the simulated arm (in-process, through the
  runner) and analysed with ``seeprobe.stats.analyze_table``: Welch tests with Welch's df and
  Holm per figure's family, and Table 9's single frame against the 50-frame mean.
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats as sps

from seeprobe.conventions.studies import project_dir
from seeprobe.reproduce.result import ReproductionResult, Row, compare
from seeprobe.reproduce.spec import StudySpec, load_spec, simulated_run
from seeprobe.stats.analysis import analyze_table
from seeprobe.stats.tests import holm

__all__ = ["PValueCheck", "check_printed_p", "decide", "printed_interval", "reproduce_see_youbot",
           "run_simulated_arm", "seed_decision", "welch_p_range"]

MOTIONS = ("straight", "right", "left")
PAIRS = ("small_medium", "small_large", "medium_large")
VARIABLES = {"x": "x_mm", "y": "y_mm", "theta": "theta_deg"}
#: the order of Tables 3-8: block sizes, then motions
_TABLES = (("large", "medium", "small"), ("left", "right", "straight"))
#: the seed prints x, y in m; the simulation's table is in mm
TO_SEED_UNIT = {"x": 1e-3, "y": 1e-3, "theta": 1.0}


# ------------------------------------------------------------------------------ statcheck
def printed_interval(printed: str) -> tuple[float, float]:
    """The interval of p-values that print as ``printed`` (half a unit of the last digit).

    ``"9.98E-01"`` -> [0.9975, 0.9985]; ``"0.00E+00"`` -> [0, 0.005); ``"0.01992778"`` ->
    +- 5e-9; ``"0"`` -> [0, 0.5).
    """
    text = printed.strip()
    m = re.fullmatch(r"([+-]?\d+)(?:\.(\d*))?(?:[eE]([+-]?\d+))?", text)
    if not m:
        raise ValueError(f"not a printed number: {printed!r}")
    decimals = len(m.group(2) or "")
    exponent = int(m.group(3) or 0)
    value = float(text)
    half = 0.5 * 10.0 ** (exponent - decimals)
    return max(0.0, value - half), min(1.0, value + half)


def welch_p_range(t: float, n_a: int, n_b: int) -> tuple[float, float, float, float]:
    """Two-sided p of ``t`` over the df Welch's test can have with these group sizes.

    Welch-Satterthwaite df lies between min(n_a, n_b) - 1 (one group's variance dominates) and
    n_a + n_b - 2 (equal variances and sizes: Student's df). p falls as df grows, so the range
    is (p at the largest df, p at the smallest df). Returns (p_min, p_max, df_min, df_max).
    """
    df_min, df_max = float(min(n_a, n_b) - 1), float(n_a + n_b - 2)
    p_min = float(2.0 * sps.t.sf(abs(t), df_max))
    p_max = float(2.0 * sps.t.sf(abs(t), df_min))
    return p_min, p_max, df_min, df_max


@dataclass(frozen=True)
class PValueCheck:
    """One printed p against the p-values its t allows."""

    t: float
    printed: str
    printed_low: float
    printed_high: float
    p_min: float
    p_max: float
    df_min: float
    df_max: float

    @property
    def consistent(self) -> bool:
        return self.printed_low <= self.p_max and self.p_min <= self.printed_high


def check_printed_p(t: float, printed: str, n_a: int = 20, n_b: int = 20) -> PValueCheck:
    """statcheck for one test: does any admissible df give the printed p?"""
    lo, hi = printed_interval(printed)
    p_min, p_max, df_min, df_max = welch_p_range(t, n_a, n_b)
    return PValueCheck(float(t), printed, lo, hi, p_min, p_max, df_min, df_max)


def seed_decision(printed_p: float, alpha: float) -> str:
    """The seed's rule as written (section 4.5.1): reject when p is no smaller than alpha."""
    return "reject H0" if printed_p >= alpha else "retain H0"


def decide(p_min: float, p_max: float, alpha: float) -> str:
    """The correct rule, reject iff p <= alpha, for a p known only to lie in [p_min, p_max]."""
    if p_max <= alpha:
        return "reject H0"
    if p_min > alpha:
        return "retain H0"
    return "depends on df"


def _fmt_p(p: float) -> str:
    return f"{p:.3g}" if p >= 1e-3 else f"{p:.2e}"


# ---------------------------------------------------------------------------- the simulation
def run_simulated_arm(protocol: Path, overrides: list[str] | tuple[str, ...] = (),
                      ) -> tuple[pd.DataFrame, pd.DataFrame, str, dict]:
    """Run a youBot protocol in-process (:func:`~seeprobe.reproduce.spec.simulated_run`,
    which names what it raises).

    Returns (samples table, frames table, run id, the protocol's analysis settings).
    """
    from seeprobe.store import frames_table, samples_table

    with simulated_run(protocol, overrides, "youbot") as (loaded, store, run_id):
        analysis = loaded.model.analysis  # type: ignore[attr-defined]
        settings = {"outliers": str(analysis.outliers), "alpha": float(analysis.alpha),
                    "seed": int(loaded.model.seed)}  # type: ignore[attr-defined]
        return samples_table(store, run_id), frames_table(store, run_id), run_id, settings


def _table9(frames: pd.DataFrame, condition: str, seed: int) -> dict:
    """Std of the 50-frame means against std of one random frame per sample (Table 9)."""
    part = frames[(frames["condition"] == condition) & (frames["status"] == "ok")]
    rng = np.random.default_rng(seed)
    out = {}
    for var, col in VARIABLES.items():
        groups = [g[col].to_numpy(float) for _, g in part.groupby("trial", sort=True)]
        means = np.array([g.mean() for g in groups])
        within = math.sqrt(float(np.mean([np.var(g, ddof=1) for g in groups])))
        picks = np.array([[g[rng.integers(g.size)] for g in groups] for _ in range(500)])
        single = np.std(picks, axis=1, ddof=1)
        out[var] = {"mean50": float(np.std(means, ddof=1)), "single_first": float(single[0]),
                    "single_median": float(np.median(single)),
                    "single_lo": float(np.quantile(single, 0.025)),
                    "single_hi": float(np.quantile(single, 0.975)),
                    "frame_std": within, "n": len(groups), "frames": int(np.median(
                        [g.size for g in groups]))}
    return out


# ---------------------------------------------------------------------------------- the audit
def reproduce_see_youbot(*, simulate: bool = True,
                         overrides: list[str] | tuple[str, ...] | None = None,
                         figures: bool = True) -> ReproductionResult:
    """Audit Figs. 37-39 and Tables 3-9; run and analyse the simulated arm when ``simulate``.

    Parameters
    ----------
    simulate : run ``protocols/youbot-pick-place.yaml`` on the simulated arm.
    overrides : ``--set`` style overrides for that run (e.g. ``["repeats=6"]`` in tests);
        None takes the YAML's ``parameters.simulation.overrides``.
    figures : build the matplotlib figures for the PDF.
    """
    spec = load_spec("see-youbot")
    params = spec.raw.get("parameters") or {}
    n = int(params.get("n_per_group", 20))
    rows, checks, welch_finding = _welch_rows(spec, n)
    decision_rows, decision_finding = _decision_rows(spec, checks, params, n)
    accuracy_rows, accuracy_finding = _accuracy_rows(spec)
    rows += decision_rows + _precision_rows(spec) + accuracy_rows + _table9_rows(spec)
    findings = [welch_finding, decision_finding, accuracy_finding]
    provenance: dict = {"raw data": "none published"}
    figs = [_statcheck_figure(checks)] if figures else []
    if simulate:
        sim_rows, sim_findings, sim_figs, sim_provenance = _simulated_arm(spec, params,
                                                                          overrides, figures)
        rows += sim_rows
        findings += sim_findings
        figs += sim_figs
        provenance.update(sim_provenance)
    return ReproductionResult("see-youbot", tuple(rows), tuple(findings), tuple(figs),
                              spec.title, provenance)


def _welch_rows(spec: StudySpec, n: int) -> tuple[list[Row], dict[str, PValueCheck], str]:
    """Figs. 37-39: every printed p against the p its own t gives for some Welch df."""
    rows: list[Row] = []
    checks: dict[str, PValueCheck] = {}
    for motion in MOTIONS:
        for pair in PAIRS:
            for var in VARIABLES:
                id = f"welch.{motion}.{pair}.{var}"
                pub = spec[id]
                c = check_printed_p(float(pub.extra["t"]), pub.printed, n, n)
                checks[id] = c
                student = float(2.0 * sps.t.sf(abs(c.t), c.df_max))
                where = (f"t = {c.t:.4f}, n = {n} + {n}: two-sided p = {_fmt_p(c.p_min)}"
                         f" (df {c.df_max:g}, Student) .. {_fmt_p(c.p_max)} (df {c.df_min:g});"
                         f" printed '{pub.printed}' means [{_fmt_p(c.printed_low)},"
                         f" {_fmt_p(c.printed_high)}]")
                verdict, note = (("reproduced", where) if c.consistent else
                                 ("inconsistent", "no df in the range gives the printed p; " + where))
                rows.append(Row(id, f"{pub.quantity} ({pub.source})", pub.value, student,
                                student - float(pub.value), verdict, note))
    bad = [k for k, c in checks.items() if not c.consistent]
    finding = (
        f"Figs. 37-39: {len(checks) - len(bad)} of {len(checks)} printed p-values are"
        f" consistent with their own t for some Welch df in [{n - 1}, {2 * n - 2}];"
        f" {len(bad)} are not (e.g. t = 52.49 printed with p = 0.9999: a t that large has"
        " p < 1e-30). The seed also calls the test Welch's while it notes that its scipy call"
        " assumes equal variances (Student's).")
    return rows, checks, finding


def _decision_rows(spec: StudySpec, checks: dict[str, PValueCheck], params: dict,
                   n: int) -> tuple[list[Row], str]:
    """The seed's decision rule on its printed p, against the correct rule (and Holm)."""
    seed_alpha = float(params.get("seed_alpha", 0.03))
    alphas = [float(a) for a in params.get("alphas", [0.03, 0.05])]
    rows: list[Row] = []
    ids = list(checks)
    p_cons = [checks[i].p_max for i in ids]  # conservative: the smallest df
    holm_by_alpha = {a: holm(p_cons, a) for a in alphas}
    seed_dec = {i: seed_decision(float(spec.value(i)), seed_alpha) for i in ids}
    for i in ids:
        c = checks[i]
        for a in alphas:
            correct = decide(c.p_min, c.p_max, a)
            printed_rule = seed_decision(float(spec.value(i)), a) == "retain H0"
            rows.append(_decision_row(
                f"{i}.decision_alpha_{a:g}", f"decision at alpha = {a:g}, {spec[i].quantity}",
                seed_dec[i], correct,
                note=(f"seed: reject iff printed p >= {seed_alpha:g}; correct: reject iff"
                      f" p <= {a:g}, p in [{_fmt_p(c.p_min)}, {_fmt_p(c.p_max)}]; the correct"
                      f" rule on the printed p would "
                      f"{'reject' if printed_rule else 'retain'}")))
        k = ids.index(i)
        for a in alphas:
            adjusted, reject = holm_by_alpha[a]
            rows.append(_decision_row(
                f"{i}.decision_holm_{a:g}", f"decision with Holm over the {len(ids)} tests at"
                f" alpha = {a:g}, {spec[i].quantity}", seed_dec[i],
                "reject H0" if reject[k] else "retain H0",
                note=f"Holm-adjusted p = {_fmt_p(float(adjusted[k]))} (from p at df {n - 1})"))
    for a in alphas:
        n_seed = sum(d == "reject H0" for d in seed_dec.values())
        n_right = sum(decide(checks[i].p_min, checks[i].p_max, a) == "reject H0" for i in ids)
        n_holm = int(np.sum(holm_by_alpha[a][1]))
        rows.append(Row(
            f"welch.rejections_alpha_{a:g}", f"null hypotheses rejected of {len(ids)}"
            f" (section 4.5.1: 'a majority'), alpha = {a:g}", n_seed, n_right,
            float(n_right - n_seed), "differs" if n_right != n_seed else "reproduced",
            note=(f"the seed's rule (p >= {seed_alpha:g}) on the printed p rejects {n_seed};"
                  f" reject iff p <= {a:g} on the recomputed p rejects {n_right}; with Holm"
                  f" {n_holm}") if n_right != n_seed else None))
    finding = (
        "Section 4.5.1 rejects H0 when 'the p-value is no smaller than 0.03' -- the rule"
        " backwards. Restated from the recomputed p-values (reject iff p <= alpha, Holm over"
        " the 27 tests), the decisions follow the t-values, not the printed p-values.")
    return rows, finding


def _precision_rows(spec: StudySpec) -> list[Row]:
    """Tables 6-8 (1/sigma), against Table 9 where they overlap."""
    rows: list[Row] = []
    for size, motion, var in itertools.product(*_TABLES, VARIABLES):
        id = f"precision.{size}.{motion}.{var}"
        pub = spec[id]
        sigma = 1.0 / float(pub.value)
        unit = "deg" if var == "theta" else "mm"
        sig_txt = f"{sigma:.4g} deg" if var == "theta" else f"{1000 * sigma:.3g} mm"
        if size == "large" and motion == "left":
            t9 = float(spec.value(f"table9.mean50.{var}"))
            rows.append(compare(
                f"{id}.table9", f"{pub.quantity} ({pub.source}) from Table 9's mean-of-50"
                " sigma", pub.value, 1.0 / t9, pub.tolerance,
                note=f"1 / {t9:g} (Table 9, mean of 50 frames); the printed value is cut,"
                     " not rounded"))
        rows.append(Row(id, f"{pub.quantity} ({pub.source})", pub.value, None, None,
                        "not recomputable",
                        note=(f"no raw data; implies sigma = {sig_txt}. 1/sigma is no"
                              " precision measure of ISO 5725 or ISO 9283 (those state"
                              " sigma or RP = mean + 3 S) and 1/m cannot be compared"
                              f" with 1/deg as the seed's conclusions do ({unit})")))
    return rows


def _accuracy_rows(spec: StudySpec) -> tuple[list[Row], str]:
    """Tables 3-5: relative accuracies that need the desired poses."""
    rows: list[Row] = []
    for size, motion, var in itertools.product(*_TABLES, VARIABLES):
        id = f"accuracy.{size}.{motion}.{var}"
        pub = spec[id]
        rows.append(Row(id, f"{pub.quantity} ({pub.source})", pub.value, None, None,
                        "not recomputable",
                        note=("needs the desired poses (the SEE manual's section 2.4,"
                              " not in the seed) and the data; the formula is relative,"
                              f" so {float(pub.value):.2f} means the mean missed by"
                              f" {100 * float(pub.value):.0f} % of the desired"
                              " coordinate, and it is undefined where that coordinate"
                              " is 0 (ISO 9283 states AP as a distance instead)")))
    acc = [float(spec.value(i)) for i in spec.ids("accuracy.")]
    sig_mm = [1000.0 / float(spec.value(i)) for i in spec.ids("precision.")
              if not i.endswith(".theta")]
    finding = (
        f"Tables 3-5 print accuracies of {min(acc):.2f}-{max(acc):.2f} for |desired - mean| /"
        " desired, 'lower is better': read literally, every mean missed its target by"
        f" {100 * min(acc):.0f}-{100 * max(acc):.0f} % of the target's coordinate, while Tables"
        f" 6-8 imply sigma = {min(sig_mm):.0f}-{max(sig_mm):.0f} mm. Without the desired poses the"
        " tables cannot be recomputed; ISO 9283 states AP as a distance from the commanded pose"
        " and RP from sigma, not 1/sigma in 1/m set against 1/deg.")
    return rows, finding


def _table9_rows(spec: StudySpec) -> list[Row]:
    """Table 9: no raw data published."""
    rows: list[Row] = []
    for kind in ("mean50", "single"):
        for var in VARIABLES:
            id = f"table9.{kind}.{var}"
            pub = spec[id]
            rows.append(Row(id, f"{pub.quantity} ({pub.source})", pub.value, None, None,
                            "not recomputable", note="no raw data published; see the"
                            " simulated arm below for the comparison done right"))
    return rows


def _simulated_arm(spec: StudySpec, params: dict, overrides, figures: bool,
                   ) -> tuple[list[Row], list[str], list, dict]:
    """Run and analyse the study's protocol on the simulated arm."""
    sim = params.get("simulation") or {}
    protocol = project_dir("protocols").parent / str(sim.get("protocol",
                                                             "protocols/youbot-pick-place.yaml"))
    ov = list(sim.get("overrides") or []) if overrides is None else list(overrides)
    samples, frames, run_id, settings = run_simulated_arm(protocol, ov)
    rows, findings, figs = _simulated(samples, frames, run_id, spec, sim, figures, settings)
    provenance = {"simulated run": run_id, "protocol": str(sim.get("protocol")),
                  "overrides": ", ".join(ov) or "none", "protocol seed": settings["seed"],
                  "outlier policy": settings["outliers"], "alpha": settings["alpha"]}
    return rows, findings, figs, provenance


def _decision_row(id: str, quantity: str, published: str, recomputed: str, note: str) -> Row:
    verdict = "reproduced" if published == recomputed else "differs"
    return Row(id, quantity, published, recomputed, None, verdict, note)


def _simulated(samples: pd.DataFrame, frames: pd.DataFrame, run_id: str, spec: StudySpec,
               sim: dict, figures: bool, settings: dict):
    """Welch tests per figure's family and Table 9 on the simulated arm."""
    rows: list[Row] = []
    findings: list[str] = []
    results = {}
    for motion in MOTIONS:
        part = samples[samples["condition"].str.endswith("-" + motion)]
        results[motion] = analyze_table(part, outliers=settings["outliers"],
                                        alpha=settings["alpha"], metrics=("iso9283",),
                                        source=f"simulated {motion}")
    n_rej = sum(1 for r in results.values() for c in r.comparisons if c.reject)
    n_all = sum(len(r.comparisons) for r in results.values())
    dfs = [c.df for r in results.values() for c in r.comparisons if c.df is not None]
    findings.append(
        f"Simulated arm (run {run_id}, {len(samples)} samples): Welch tests per figure family"
        f" with Welch-Satterthwaite df ({min(dfs):.1f}-{max(dfs):.1f}) and Holm within each"
        f" family of 9 reject H0 in {n_rej} of {n_all} comparisons at alpha ="
        f" {settings['alpha']:g} (outliers: {settings['outliers']});"
        " every decision is reject iff the Holm-adjusted p <= alpha.")
    cond = str(sim.get("table9_condition", "large-left"))
    t9 = _table9(frames, cond, int(sim.get("table9_seed", 9)))
    for var, d in t9.items():
        s = TO_SEED_UNIT[var]
        unit = "deg" if var == "theta" else "m"
        for kind, value in (("mean50", d["mean50"]), ("single", d["single_first"])):
            pub = spec[f"table9.{kind}.{var}"]
            note = (f"simulated arm, {cond}, {d['n']} samples x {d['frames']} frames:"
                    f" {value * s:.4g} {unit}"
                    + (f" (over 500 random picks: median {d['single_median'] * s:.4g}, 95 %"
                       f" {d['single_lo'] * s:.4g}-{d['single_hi'] * s:.4g})"
                       if kind == "single" else
                       f"; within-sample frame std {d['frame_std'] * s:.4g}, so the 50-frame"
                       f" mean carries {d['frame_std'] * s / math.sqrt(d['frames']):.2g} of"
                       " frame noise") + "; a simulation, not the authors' arm")
            rows.append(Row(f"sim.table9.{kind}.{var}", f"{pub.quantity} [simulated arm]",
                            pub.value, None, None, "not recomputable", note))
    findings.append(
        "Table 9 done right on the simulated arm: the std of one random frame per sample is a"
        " random quantity (its 95 % range over picks is given), and it exceeds the std of the"
        " 50-frame means by the frame noise: sigma_single^2 = sigma_place^2 + sigma_frame^2"
        " against sigma_place^2 + sigma_frame^2/50. "
        + "; ".join(f"{v}: mean-of-50 {t9[v]['mean50']:.3g}, one frame {t9[v]['single_median']:.3g}"
                    f" (median), frame std {t9[v]['frame_std']:.3g}"
                    f" {'deg' if v == 'theta' else 'mm'}" for v in t9))
    figs = [_sim_figure(results, t9, cond)] if figures else []
    return rows, findings, figs


def _statcheck_figure(checks: dict[str, PValueCheck]):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 4.0))
    ax = fig.add_subplot(1, 1, 1)
    floor = 1e-300
    for k, c in enumerate(checks.values()):
        colour = "tab:green" if c.consistent else "tab:red"
        ax.plot([k, k], [max(c.p_min, floor), max(c.p_max, floor)], color=colour, lw=4)
        ax.plot(k, max(float(np.mean([c.printed_low, c.printed_high])), 1e-300), "k_", ms=10)
    ax.set_yscale("log")
    ax.set_ylim(1e-35, 2)
    ax.set_xticks(range(len(checks)))
    ax.set_xticklabels([i.replace("welch.", "").replace("small", "S").replace("medium", "M")
                        .replace("large", "L") for i in checks], rotation=90, fontsize=5)
    ax.set_ylabel("two-sided p")
    ax.set_title("Figs. 37-39: printed p (black) against p for df 19..38 (bars;"
                 " red = no df gives it)", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return (fig, "statcheck of Figs. 37-39: the printed p (black) against the two-sided p its t"
                 " allows for Welch df 19..38 (bar; green = consistent, red = no df gives it)")


def _sim_figure(results: dict, t9: dict, cond: str):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 3.6))
    ax = fig.add_subplot(1, 2, 1)
    labels, ts, colours = [], [], []
    for motion, r in results.items():
        for c in r.comparisons:
            labels.append(f"{motion[:2]} {c.a.split('-')[0][0]}{c.b.split('-')[0][0]}"
                          f" {c.variable.split('_')[0]}")
            ts.append(c.t or 0.0)
            colours.append("tab:red" if c.reject else "tab:grey")
    ax.barh(range(len(ts)), ts, color=colours)
    ax.set_yticks(range(len(ts)))
    ax.set_yticklabels(labels, fontsize=4)
    ax.set_xlabel("Welch t (red: Holm-rejected at 0.05)", fontsize=7)
    ax.set_title("simulated arm: Welch tests", fontsize=8)
    ax2 = fig.add_subplot(1, 2, 2)
    vars_ = list(t9)
    x = np.arange(len(vars_))
    m50 = [t9[v]["mean50"] / t9[v]["mean50"] for v in vars_]
    single = [t9[v]["single_median"] / t9[v]["mean50"] for v in vars_]
    lo = [t9[v]["single_lo"] / t9[v]["mean50"] for v in vars_]
    hi = [t9[v]["single_hi"] / t9[v]["mean50"] for v in vars_]
    ax2.bar(x - 0.2, m50, 0.4, label="mean of 50 frames")
    ax2.bar(x + 0.2, single, 0.4, label="one random frame (median)",
            yerr=[np.subtract(single, lo), np.subtract(hi, single)], capsize=3)
    ax2.set_xticks(x)
    ax2.set_xticklabels(vars_)
    ax2.set_ylabel("std / std of the 50-frame means", fontsize=7)
    ax2.set_title(f"Table 9 on the simulated arm ({cond})", fontsize=8)
    ax2.legend(fontsize=6)
    fig.tight_layout()
    return (fig, f"Simulated arm: Welch t of every mass pair per pose and variable (red ="
                 f" rejected with Holm at 0.05), and Table 9 done right for {cond}: the std of one"
                 " random frame per sample (median and 95 % range over 500 picks) against the"
                 " std of the 50-frame means")
