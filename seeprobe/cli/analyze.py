"""``seeprobe analyze (RUN_ID | TABLE.csv)``: the statistics of a run or a table."""

from __future__ import annotations

from typing import Annotated

import typer
from rich.console import Console

from seeprobe import api
from seeprobe.cli.app import app
from seeprobe.cli.common import UserError, emit_json, fmt, stderr_console, table, warn
from seeprobe.cli.options import AlphaOpt, JsonOpt, MetricOpt, OutliersOpt, PairsOpt, SourceArg, StoreOpt


def print_summary(doc: dict, console: Console | None = None) -> None:
    """A readable summary of an analysis document on stdout."""
    if console is None:
        console = Console()
        if not console.is_terminal:  # piped: do not squeeze the tables into 80 columns
            console = Console(width=140)
    if doc.get("calibration") or doc.get("distance_check") or doc.get("iso9283"):
        from seeprobe.cli.platform import print_platform_summary  # five-axis kinds

        print_platform_summary(doc, console)
    if doc.get("iso230_2") is not None:
        figures = doc["iso230_2"]
        per_axis = figures if "B_mm" not in figures else {"axis": figures}
        for axis, f in per_axis.items():
            t = table(f"ISO 230-2 ({axis})", "figure", "value (mm)", "value (µm)",
                      right=("value (mm)", "value (µm)"))
            for key in ("B_mm", "B_mean_mm", "R_up_mm", "R_down_mm", "R_mm", "E_up_mm",
                        "E_down_mm", "E_mm", "M_mm", "A_up_mm", "A_down_mm", "A_mm"):
                v = f.get(key)
                t.add_row(key.removesuffix("_mm"), fmt(v, 6),
                          fmt(None if v is None else 1000 * v, 4))
            console.print(t)
    groups = doc.get("conditions", {})
    if groups:
        cols = ("group", "n", "used", "failed", "outl.", "variable", "mean", "std", "Shapiro p",
                "U (95 %)", "k")
        t = table(f"groups (outliers: {doc['outlier_policy']}, alpha = {doc['alpha']})", *cols,
                  right=cols[1:5] + cols[6:])
        for name, g in groups.items():
            n_out = len({(o["trial"], o["sample"]) for o in g["outliers"]})
            head = [name, str(g["n"]), str(g["n_used"]), str(g["n_failed"]), str(n_out)]
            for i, var in enumerate(g["mean"]):
                unc = (g.get("uncertainty") or {}).get(var) or {}
                t.add_row(*(head if i == 0 else [""] * 5), var, fmt(g["mean"][var]),
                          fmt(g["std"][var]), fmt(g["normality"][var]["shapiro"]["pvalue"], 2),
                          fmt(unc.get("U"), 2), fmt(unc.get("k"), 3))
        console.print(t)
    print_budgets(groups, console)
    iso = {n: g["iso9283"] for n, g in groups.items() if g.get("iso9283")}
    if iso:
        cols = ("group", "n", "AP_P", "RP_l", "AP orientation", "RP orientation (±)")
        t = table("ISO 9283 pose accuracy AP and repeatability RP", *cols, right=cols[1:])
        def turns(figures: dict) -> str:
            return ", ".join(f"{k} {fmt(v, 3)}" for k, v in figures.items()) or "—"

        for name, r in iso.items():
            ap = next((v for k, v in r.items() if k.startswith("AP_P_")), None)
            rp_key = next((k for k in r if k.startswith("RP_l_")), "RP_l_")
            unit = rp_key.removeprefix("RP_l_")
            t.add_row(name, str(r["n"]), fmt(ap, 3) + f" {unit}", fmt(r.get(rp_key), 3) + f" {unit}",
                      turns(r["AP_orientation"]), turns(r["RP_orientation"]))
        console.print(t)
    comps = doc.get("comparisons", [])
    print_conformity(doc.get("conformity"), console)
    if comps:
        level = next((c.get("effect_size_level") for c in comps), None)
        d_head = f"Bonett d [{fmt(level, 3)} CI]" if level else "Bonett d"
        t = table(f"Welch t tests, Holm over {doc['family_size']} (reject iff p_Holm ≤"
                  f" {doc['alpha']})", "a", "b", "variable", "t", "df", "p", "p Holm", d_head,
                  "reject")
        for c in comps:
            ci = c.get("effect_size_ci") or [None, None]
            d_text = fmt(c.get("effect_size"), 3) + (
                f" [{fmt(ci[0], 3)}, {fmt(ci[1], 3)}]" if ci[0] is not None else "")
            t.add_row(c["a"], c["b"], c["variable"], fmt(c["t"]), fmt(c["df"], 3),
                      fmt(c["pvalue"], 3), fmt(c["pvalue_holm"], 3), d_text,
                      "yes" if c["reject"] else ("no" if c["reject"] is False else "—"))
        console.print(t)


def print_budgets(groups: dict, console: Console) -> None:
    """One GUM budget table: every component of every group's and variable's statement."""
    cols = ("group", "variable", "component", "type", "u", "ν", "u_c", "ν_eff", "k", "U")
    t = table("GUM budgets (u in the variable's unit; A averages over samples, B does not)",
              *cols, right=cols[3:])
    missing: dict[str, set] = {}
    for name, g in groups.items():
        for var, unc in (g.get("uncertainty") or {}).items():
            rows = (unc or {}).get("budget") or []
            for i, r in enumerate(rows):
                last = i == len(rows) - 1
                t.add_row(name if i == 0 else "", var if i == 0 else "", r["name"], r["type"],
                          fmt(r["contribution"], 3), "∞" if r["nu"] is None else fmt(r["nu"]),
                          *([fmt(unc.get("u_c"), 3), fmt(unc.get("nu_eff"), 3),
                             fmt(unc.get("k"), 3), fmt(unc.get("U"), 3)] if last
                            else [""] * 4))
            for m in (unc or {}).get("not_included") or []:
                missing.setdefault(m, set()).add(var)
    if t.row_count:
        console.print(t)
        for m, vs in missing.items():
            console.print(f"not included ({', '.join(sorted(vs))}): {m}", highlight=False,
                          markup=False)


def print_conformity(conformity: dict | None, console: Console) -> None:
    """The conformity table: one line per limit, then the verdict."""
    if not conformity:
        return
    t = table(f"Acceptance limits (rule: {conformity['rule']}; verdict:"
              f" {conformity['verdict']})", "group", "statistic", "value", "U", "limit", "rule",
              "result", right=("value", "U", "limit"))
    for r in conformity["limits"]:
        limit = (f"≤ {fmt(r['max'])}" if r["min"] is None else
                 f"≥ {fmt(r['min'])}" if r["max"] is None else
                 f"{fmt(r['min'])} .. {fmt(r['max'])}")
        t.add_row(r["scope"], r["statistic"], fmt(r["value"]), fmt(r["U"], 2), limit,
                  r["rule"], r["result"])
    console.print(t)
    for name in conformity.get("not_found") or []:
        console.print(f"not evaluated: acceptance.{name} (no such statistic)", highlight=False)


def check_exit_code(doc: dict) -> int:
    """``analyze --check``: 0 when every declared limit passes, 3 when any does not
    (fail, conditional in a guard band, or not evaluated)."""
    conformity = doc.get("conformity")
    if not conformity:
        raise UserError("--check: the protocol declares no acceptance limits "
                        "(an acceptance: section with limits)")
    if conformity.get("not_found"):
        raise UserError(f"--check: acceptance.{conformity['not_found'][0]}: no such statistic"
                        " in the analysis")
    return 0 if conformity["verdict"] == "pass" else 3


@app.command("analyze")
def analyze_cmd(
    source: SourceArg,
    store: StoreOpt = None,
    metric: MetricOpt = None,
    outliers: OutliersOpt = None,
    alpha: AlphaOpt = None,
    pairs: PairsOpt = None,
    check: Annotated[bool, typer.Option(
        "--check", help="exit 3 unless every acceptance limit of the protocol passes"
        " (fail, conditional inside the guard band, or not evaluated); 0 when all pass")]
    = False,
    json_: JsonOpt = False,
) -> None:
    """Outliers, normality, Welch tests, ISO 9283 / 5725 / 230-2, GUM uncertainty."""
    doc = api.analyze(source, store, metrics=metric, outliers=outliers, alpha=alpha,
                            pairs=pairs)
    code = check_exit_code(doc) if check else 0
    for w in doc.get("warnings", []):
        warn(w)
    if json_:
        emit_json(doc)
    else:
        print_summary(doc)
        stderr_console.print(f"{len(doc.get('warnings', []))} warning(s)", highlight=False)
    if check:
        verdict = doc["conformity"]["verdict"]
        stderr_console.print(f"acceptance: {verdict}", highlight=False)
        raise typer.Exit(code)
