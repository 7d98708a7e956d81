"""Reading and validating the long measurement table (DESIGN.md) and ISO 230-2 data sets.

A measurement table has ``condition, trial, sample`` and at least one unit-suffixed value
column (``x_mm``, ``theta_deg``); ``status``, ``reason``, ``frame``, ``nominal_<col>``,
``true_<col>``, ``u_<col>`` (the instrument's *random* standard uncertainty of that sample)
and ``us_<col>`` (the *systematic* standard uncertainty common to the run, DESIGN.md) are not
variables. An ISO 230-2 data set has ``target_mm, direction (up|down), cycle, actual_mm`` and
optionally ``axis``. Errors name the file, the column, the condition and the line.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from seeprobe.conventions import unit_of
from seeprobe.conventions.errors import InputError

__all__ = ["ISO230_COLUMNS", "TableError", "TableSpec", "aggregate_frames", "parse_psi_iso230",
           "read_table", "unit_of", "validate_table"]

KEY_COLUMNS = ("condition", "trial", "sample")
NON_VARIABLE = ("condition", "trial", "sample", "status", "reason", "frame")
PREFIXES = ("nominal_", "true_", "u_", "us_")
ISO230_COLUMNS = ("target_mm", "direction", "cycle", "actual_mm")


class TableError(InputError, ValueError):
    """A table that cannot be analysed; the message names column/condition/line."""


@dataclass(frozen=True)
class TableSpec:
    """What the columns of a validated table are."""

    kind: str  # "groups" | "iso230-2"
    value_columns: tuple[str, ...] = ()
    nominal: dict = field(default_factory=dict)  # value column -> nominal column
    instrument_u: dict = field(default_factory=dict)  # value column -> u_ column (random)
    systematic_u: dict = field(default_factory=dict)  # value column -> us_ column
    truth: dict = field(default_factory=dict)
    warnings: tuple[str, ...] = ()


def _line(index) -> str:
    """Line in a CSV with one header line (the frame index is the 0-based data row)."""
    try:
        return f"line {int(index) + 2}"
    except (TypeError, ValueError):
        return f"row {index}"


def _numeric(df: pd.DataFrame, column: str, source: str, by_condition: bool = True) -> pd.Series:
    """Column as float; empty -> NaN; text -> TableError naming column, condition, line."""
    s = df[column]
    if pd.api.types.is_numeric_dtype(s) and not pd.api.types.is_bool_dtype(s):
        return s.astype(float)
    text = s.astype("string").str.strip()
    empty = s.isna() | (text == "") | text.str.lower().isin(["nan", "na", "null", "none"])
    converted = pd.to_numeric(text.where(~empty), errors="coerce")
    bad = converted.isna() & ~empty
    if bad.any():
        i = bad[bad].index[0]
        where = ""
        if by_condition and "condition" in df.columns:
            where = f", condition {df.at[i, 'condition']!r}"
        raise TableError(
            f"{source}: column {column!r}{where} ({_line(i)}): {s.at[i]!r} is not a number"
        )
    return converted.astype(float)


#: Largest magnitude accepted: squares and sums of squares must stay finite in float64.
MAX_ABS_VALUE = 1e100


def _in_range(df: pd.DataFrame, values: pd.Series, column: str, source: str) -> pd.Series:
    """Reject inf and magnitudes whose squares would overflow (no statistic survives them)."""
    bad = values.notna() & ~(values.abs() <= MAX_ABS_VALUE)
    if bad.any():
        i = bad[bad].index[0]
        raise TableError(f"{source}: column {column!r}, condition {df.at[i, 'condition']!r}"
                         f" ({_line(i)}): {float(values.at[i]):g} is out of range"
                         f" (|value| <= {MAX_ABS_VALUE:g} and finite)")
    return values


def _clean_keys(df: pd.DataFrame, source: str) -> None:
    """Condition, sample, trial, status and reason checked and normalised in place."""
    cond = df["condition"]
    if cond.isna().any() or (cond.astype(str).str.strip() == "").any():
        i = df.index[cond.isna() | (cond.astype(str).str.strip() == "")][0]
        raise TableError(f"{source}: column 'condition' ({_line(i)}): empty condition")
    df["condition"] = cond.astype(str).str.strip()
    df["sample"] = df["sample"].fillna("").astype(str).str.strip()
    trial = _numeric(df, "trial", source)
    bad_trial = trial.isna() | (trial != np.round(trial))
    if bad_trial.any():
        i = bad_trial[bad_trial].index[0]
        raise TableError(f"{source}: column 'trial', condition {df.at[i, 'condition']!r}"
                         f" ({_line(i)}): {df.at[i, 'trial']!r} is not a whole number")
    df["trial"] = trial.astype(int)
    if "status" in df.columns:
        df["status"] = df["status"].fillna("ok").astype(str).str.strip().str.lower()
        df.loc[df["status"] == "", "status"] = "ok"
    else:
        df["status"] = "ok"
    if "reason" not in df.columns:
        df["reason"] = ""
    df["reason"] = df["reason"].fillna("").astype(str)


def validate_table(table: pd.DataFrame, source: str = "table") -> tuple[pd.DataFrame, TableSpec]:
    """Check a measurement table or ISO 230-2 data set and return (clean copy, spec).

    Raises
    ------
    TableError
        Empty table, missing column, text in a number column, no value column, bad trial
        or direction -- with a one-line message naming the column (and condition, line).
    """
    if not isinstance(table, pd.DataFrame):
        raise TableError(f"{source}: not a table")
    df = table.copy()
    df.columns = [str(c).strip() for c in df.columns]
    dup = df.columns[df.columns.duplicated()].tolist()
    if dup:
        raise TableError(f"{source}: column {dup[0]!r} appears twice")
    if len(df) == 0:
        raise TableError(f"{source}: the table is empty (no rows)")
    if set(ISO230_COLUMNS) <= set(df.columns):
        return _validate_iso230(df, source)
    missing = [c for c in KEY_COLUMNS if c not in df.columns]
    if missing:
        raise TableError(
            f"{source}: missing column {missing[0]!r} (a measurement table needs condition,"
            " trial, sample and unit-suffixed value columns; an ISO 230-2 data set needs"
            " target_mm, direction, cycle, actual_mm)"
        )
    _clean_keys(df, source)
    values, warnings = [], []
    for c in df.columns:
        if c in NON_VARIABLE or c.startswith(PREFIXES):
            continue
        if unit_of(c) is None:
            warnings.append(f"{source}: column {c!r} has no unit suffix (x_mm, theta_deg, ...);"
                            " ignored")
            continue
        values.append(c)
    if not values:
        raise TableError(f"{source}: no value column (unit-suffixed, e.g. x_mm, theta_deg)")
    nominal, inst_u, truth, sys_u = {}, {}, {}, {}
    for c in values:
        df[c] = _in_range(df, _numeric(df, c, source), c, source)
        for prefix, target in (("nominal_", nominal), ("u_", inst_u), ("true_", truth),
                               ("us_", sys_u)):
            name = prefix + c
            if name in df.columns:
                df[name] = _in_range(df, _numeric(df, name, source), name, source)
                target[c] = name
    for c in df.columns:
        if c.startswith(PREFIXES) and not any(c == p + v for p in PREFIXES for v in values):
            warnings.append(f"{source}: column {c!r} names no value column; ignored")
    for col in (*inst_u.values(), *sys_u.values()):
        if (df[col] < 0).any():
            i = df.index[df[col] < 0][0]
            raise TableError(f"{source}: column {col!r}, condition {df.at[i, 'condition']!r}"
                             f" ({_line(i)}): a standard uncertainty cannot be negative")
    spec = TableSpec("groups", tuple(values), nominal, inst_u, sys_u, truth, tuple(warnings))
    keys = ["condition", "trial", "sample"]
    if "frame" in df.columns:
        df, note = aggregate_frames(df, spec)
        spec = dataclasses.replace(spec, warnings=(*spec.warnings, note))
    elif df.duplicated(keys).any():
        i = df.index[df.duplicated(keys)][0]
        raise TableError(
            f"{source}: condition {df.at[i, 'condition']!r}, trial {df.at[i, 'trial']},"
            f" sample {df.at[i, 'sample']!r} appears twice ({_line(i)}); one row per sample"
            " (or a 'frame' column for one row per frame)"
        )
    return df, spec


def aggregate_frames(df: pd.DataFrame, spec: TableSpec) -> tuple[pd.DataFrame, str]:
    """Average a one-row-per-frame table into one row per sample (DESIGN.md).

    Frames whose status is not ``ok`` or with an empty value are left out; a sample with no
    good frame is failed. ``_deg`` values take the circular mean. ``u_`` (random, independent
    between frames) becomes the standard uncertainty of the frame mean, RMS(u) / sqrt(n_good);
    ``us_`` (systematic, common to all frames) stays its RMS: averaging does not reduce it.
    """
    from seeprobe.stats.circular import circular_mean_deg

    rows = []
    values = list(spec.value_columns)
    n_frames = 0
    for (condition, trial, sample), part in df.groupby(["condition", "trial", "sample"],
                                                      sort=False):
        n_frames += len(part)
        good = part[(part["status"] == "ok") & part[values].notna().all(axis=1)]
        row = {"condition": condition, "trial": trial, "sample": sample}
        if good.empty:
            reasons = sorted({r for r in part["reason"] if r}) or ["no good frame"]
            row.update(status="failed", reason="; ".join(reasons))
            row.update({v: math.nan for v in values})
        else:
            row.update(status="ok", reason="")
            for v in values:
                col = good[v].to_numpy(dtype=float)
                row[v] = circular_mean_deg(col) if unit_of(v) == "deg" else float(col.mean())
        for c in (*spec.nominal.values(), *spec.truth.values()):
            row[c] = part[c].iloc[0]
        for c, averages in ([(c, True) for c in spec.instrument_u.values()]
                            + [(c, False) for c in spec.systematic_u.values()]):
            u = (good if not good.empty else part)[c].to_numpy(dtype=float)
            u = u[np.isfinite(u)]
            rms = float(np.sqrt(np.mean(u**2))) if u.size else math.nan
            row[c] = rms / math.sqrt(max(len(good), 1)) if averages else rms
        rows.append(row)
    out = pd.DataFrame(rows)
    return out, (f"one row per frame: {n_frames} frames averaged into {len(out)} samples"
                 " (circular mean for _deg; u_ of a mean = RMS(u)/sqrt(n frames))")


def _validate_iso230(df: pd.DataFrame, source: str) -> tuple[pd.DataFrame, TableSpec]:
    for c in ("target_mm", "cycle", "actual_mm"):
        df[c] = _numeric(df, c, source, by_condition=False)
        if df[c].isna().any():
            i = df.index[df[c].isna()][0]
            raise TableError(f"{source}: column {c!r} ({_line(i)}): empty value")
    d = df["direction"].astype(str).str.strip().str.lower()
    d = d.replace({"+": "up", "fwd": "up", "forward": "up", "-": "down", "bwd": "down",
                   "backward": "down"})
    bad = ~d.isin(["up", "down"])
    if bad.any():
        i = bad[bad].index[0]
        raise TableError(f"{source}: column 'direction' ({_line(i)}):"
                         f" {df.at[i, 'direction']!r} is not up or down")
    df["direction"] = d
    if "axis" in df.columns:
        df["axis"] = df["axis"].fillna("").astype(str).str.strip()
    return df, TableSpec("iso230-2", ("actual_mm",))


_PSI = re.compile(r"^\s*(TGT_DATA|REF_DATA_FWD|REF_DATA_BWD)\[([^\]]*)\]\s*=\s*(\S+)\s*$")
_UNIT_MM = {"mm": 1.0, "um": 1e-3, "µm": 1e-3, "nm": 1e-6, "m": 1e3}


def parse_psi_iso230(text: str, source: str = "data") -> pd.DataFrame:
    """Read a PSI ISO 230-2 input file (``TGT_DATA[i]``, ``REF_DATA_FWD/BWD[i,j]``, ``UNIT``).

    FWD approaches are the positive direction (``up``), BWD the negative (``down``).
    Returns the ISO 230-2 table ``target_mm, direction, cycle, actual_mm`` in mm.
    """
    targets: dict[int, float] = {}
    refs: list[tuple[str, int, int, float, int]] = []
    scale = 1.0
    for lineno, line in enumerate(text.splitlines(), start=1):
        body = line.split("=", 1)[-1] if line.startswith("TEST_DATA=") else line
        if not body.strip() or body.lstrip().startswith("#"):
            continue
        if body.strip().upper().startswith("UNIT="):
            unit = body.split("=", 1)[1].strip()
            if unit not in _UNIT_MM:
                raise TableError(f"{source}:{lineno}: UNIT={unit!r} is not a length unit")
            scale = _UNIT_MM[unit]
            continue
        m = _PSI.match(body)
        if not m:
            continue
        name, index, value = m.groups()
        try:
            number = float(value)
            parts = [int(p) for p in index.split(",")]
        except ValueError:
            raise TableError(f"{source}:{lineno}: {body.strip()!r} is not a number") from None
        if name == "TGT_DATA":
            targets[parts[0]] = number
        else:
            if len(parts) != 2:
                raise TableError(f"{source}:{lineno}: {name} needs [position,cycle]")
            refs.append(("up" if name.endswith("FWD") else "down", parts[0], parts[1], number,
                         lineno))
    if not targets or not refs:
        raise TableError(f"{source}: no TGT_DATA / REF_DATA_FWD / REF_DATA_BWD lines")
    rows = []
    for direction, pos, cycle, value, lineno in refs:
        if pos not in targets:
            raise TableError(f"{source}:{lineno}: position {pos} has no TGT_DATA[{pos}]")
        rows.append({"target_mm": targets[pos] * scale, "direction": direction,
                     "cycle": cycle, "actual_mm": value * scale})
    out = pd.DataFrame(rows)
    return out.sort_values(["target_mm", "direction", "cycle"], kind="stable").reset_index(
        drop=True)


def read_table(path: str | Path) -> pd.DataFrame:
    """Read a table file: CSV (long table or ISO 230-2 set) or a PSI ISO 230-2 ``.dat``.

    Raises
    ------
    TableError
        When the file cannot be read as a table.
    """
    path = Path(path)
    try:
        head = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise TableError(f"{path}: cannot be read ({exc.strerror})") from None
    if "TGT_DATA[" in head and "REF_DATA_" in head:
        return parse_psi_iso230(head, str(path))
    if not head.strip():
        raise TableError(f"{path}: the table is empty (no header, no rows)")
    try:
        df = pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True,
                         sep=None if path.suffix.lower() in (".tsv", ".txt") else ",",
                         engine="python")
    except (pd.errors.ParserError, UnicodeDecodeError, ValueError) as exc:
        raise TableError(f"{path}: cannot be read as CSV ({str(exc).splitlines()[0]})") from None
    df = df.replace({"": math.nan})
    return df
