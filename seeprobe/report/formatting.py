"""Number formatting for reports: uncertainties to 2 significant digits, values to match.

One place decides how every number in a report is written, so that tests can find the
numbers of ``analyze --json`` in the PDF by formatting them the same way.
"""

from __future__ import annotations

import math
from typing import Any

#: Unit suffixes of column names (DESIGN.md) and how a report writes them.
UNIT_SUFFIXES: dict[str, str] = {"mm": "mm", "um": "µm", "nm": "nm", "m": "m", "deg": "°",
                                 "rad": "rad", "px": "px", "s": "s", "ms": "ms", "kg": "kg",
                                 "g": "g", "pct": "%", "mm_min": "mm/min"}

#: Symbols for common variable stems (``theta_deg`` is written θ).
_STEM_SYMBOLS: dict[str, str] = {"theta": "θ", "phi": "φ", "psi": "ψ", "alpha": "α", "beta": "β",
                                 "gamma": "γ", "rx": "r_x", "ry": "r_y", "rz": "r_z"}

_MINUS = "\u2212"  # typographic minus


def is_finite_number(value: Any) -> bool:
    """True for an int/float (not bool) that is finite."""
    return (
        isinstance(value, (int, float))
        and not isinstance(value, bool)
        and math.isfinite(float(value))
    )


def dig(doc: Any, *keys: str) -> Any:
    """``doc[k1][k2]...`` of a result document, ``None`` where a level is missing.

    Examples
    --------
    >>> dig({"x_mm": {"U": 0.2}}, "x_mm", "U"), dig({"x_mm": None}, "x_mm", "U")
    (0.2, None)
    """
    for k in keys:
        if not isinstance(doc, dict):
            return None
        doc = doc.get(k)
    return doc


def split_unit(name: str) -> tuple[str, str | None]:
    """Split a unit-suffixed column name into its stem and the unit as printed.

    Examples
    --------
    >>> split_unit("x_mm")
    ('x', 'mm')
    >>> split_unit("theta_deg")
    ('theta', '°')
    >>> split_unit("condition")
    ('condition', None)
    """
    for suffix in sorted(UNIT_SUFFIXES, key=len, reverse=True):
        tail = "_" + suffix
        if name.endswith(tail) and len(name) > len(tail):
            return name[: -len(tail)], UNIT_SUFFIXES[suffix]
    return name, None


def printed_unit(name: str) -> str | None:
    """The printed unit of a unit-suffixed name (``"x_mm"`` → ``"mm"``), else ``None``."""
    return split_unit(name)[1]


def symbol(stem: str) -> str:
    """A readable symbol for a variable stem (``theta`` → θ, ``R_up`` → R↑)."""
    return _STEM_SYMBOLS.get(stem) or stem.replace("_up", "↑").replace("_down", "↓").replace(
        "_mean", " mean")


def label(name: str, *, unit: bool = True) -> str:
    """A header label with its unit: ``"x_mm"`` → ``"x (mm)"``, ``"theta_deg"`` → ``"θ (°)"``."""
    stem, u = split_unit(name)
    return f"{symbol(stem)} ({u})" if unit and u else symbol(stem)


def decimals_for(u: float, sig: int) -> int:
    """Decimal places that show ``u`` with ``sig`` significant digits (may be negative)."""
    exponent = math.floor(math.log10(abs(u)))
    decimals = sig - 1 - exponent
    # 9.96 at 2 digits rounds to 10: one digit fewer keeps it at 2 significant digits
    if abs(round(abs(u), decimals)) >= 10 ** (exponent + 1):
        decimals -= 1
    return decimals


def _fixed(value: float, decimals: int) -> str:
    """``value`` rounded to ``decimals`` places (negative: to tens, hundreds ...)."""
    if decimals >= 0:
        text = f"{value:.{decimals}f}"
    else:
        text = f"{round(value, decimals):.0f}"
    if text.startswith("-") and float(text) == 0:
        text = text[1:]  # never print -0.00
    return text.replace("-", _MINUS)


def format_number(value: Any, sig: int = 4) -> str:
    """A plain number with ``sig`` significant digits; ``—`` when missing.

    Integers print as integers; very large or very small magnitudes in scientific notation.
    """
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value).replace("-", _MINUS)
    if not hasattr(value, "__float__"):
        return str(value)
    x = float(value)
    if x == 0:
        return "0"
    exponent = math.floor(math.log10(abs(x)))
    if exponent >= 6 or exponent <= -5:
        mantissa = f"{x:.{sig - 1}e}"
        base, exp = mantissa.split("e")
        return f"{base}e{int(exp)}".replace("-", _MINUS)
    return _fixed(x, max(sig - 1 - exponent, 0))


def format_uncertainty(u: Any, sig: int = 2) -> str:
    """An uncertainty with ``sig`` (default 2) significant digits."""
    if not is_finite_number(u) or float(u) == 0:
        return format_number(u)
    return _fixed(float(u), decimals_for(float(u), sig))


def format_value(value: Any, u: Any, sig: int = 2) -> str:
    """``value`` rounded to the last digit of its uncertainty ``u`` (``u`` at ``sig`` digits)."""
    if not (is_finite_number(value) and is_finite_number(u) and float(u)):
        return format_number(value)
    return _fixed(float(value), decimals_for(float(u), sig))


def format_measurement(value: Any, u: Any, sig: int = 2, unit: str | None = None) -> str:
    """``"765.8 ± 1.2"`` (and the unit when given): value to the digits of ``u``."""
    if not is_finite_number(u) or not is_finite_number(value) or float(u) == 0:
        text = format_number(value)  # a zero uncertainty is not stated as "± 0"
    else:
        text = f"{format_value(value, u, sig)} ± {format_uncertainty(u, sig)}"
    return f"{text} {unit}" if unit and text != "—" else text


def format_statistic(x: Any, sig: int = 3) -> str:
    """A test statistic: ``sig`` significant digits, but a value below 0.001 (a χ² of
    2e−29 from numerically equal counts) is written ``< 0.001`` rather than 2.05e−29.

    Examples
    --------
    >>> format_statistic(2.05e-29)
    '<\xa00.001'
    >>> format_statistic(12.3456)
    '12.3'
    """
    if not is_finite_number(x):
        return "—"
    if abs(float(x)) < 1e-3:
        return "0" if float(x) == 0 else "<\u00a00.001"
    return format_number(float(x), sig)


def format_pvalue(p: Any) -> str:
    """A p-value: 3 significant digits, ``< 0.0001`` below that (never rounded to 0)."""
    if not is_finite_number(p):
        return "—"
    p = float(p)
    if p < 1e-4:
        return "<\u00a00.0001"  # no-break space: never wrapped inside a table cell
    return format_number(p, 3)


def safe_text(text: Any) -> str:
    """Escape text for a reportlab Paragraph (its mini-markup treats <, > and & specially)."""
    s = str(text)
    return s.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def humanize_key(key: str) -> str:
    """A key of a result document as a header: ``"mean_abs_um"`` → ``"mean abs (µm)"``."""
    stem, u = split_unit(key)
    text = symbol(stem)
    parts = text.split("_")
    if len(parts) > 1 and any(len(p) > 2 for p in parts[1:]):
        text = " ".join(parts)  # words (mean_abs), not a subscript (AP_x)
    return f"{text} ({u})" if u else text


def column_decimals(values: Any, sig: int = 4, max_decimals: int = 8) -> int:
    """Decimals that give a column's largest magnitude ``sig`` significant digits, so that a
    column of a table is written with one number of decimals."""
    finite = [abs(float(v)) for v in values if is_finite_number(v)]
    top = max(finite, default=0.0)
    if top == 0:
        return min(sig - 1, max_decimals)
    return int(min(max(sig - 1 - math.floor(math.log10(top)), 0), max_decimals))


def format_fixed(value: Any, decimals: int) -> str:
    """``value`` with exactly ``decimals`` decimals (typographic minus); ``—`` when missing."""
    if not is_finite_number(value):
        return "—"
    return _fixed(float(value), decimals)
