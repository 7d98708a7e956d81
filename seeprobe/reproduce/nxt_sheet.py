"""The NXT data folder: checking it, and reading the authors' sheet ``Results.xlsx``.

The raw marker files are read by :func:`seeprobe.reproduce.nxt_data.load_nxt_runs`; this module
adds the strict check a reproduction needs (every file present and readable, else one error
naming the expected files) and the sheet the authors computed Table 2 from: one worksheet per
condition (``Right``, ``Left``, ``Start``, ``Forward``), three header rows, then per run the
centre (back) marker x, y, the front marker x, y — the same integers as the .txt files, labelled
"mm" — and the authors' heading in degrees.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pandas as pd

from seeprobe.reproduce.nxt_data import NXT_FILES, NxtDataError, load_nxt_runs

__all__ = ["EXPECTED_FILES", "SHEETS", "check_nxt_dir", "load_nxt_sheet", "load_nxt_data"]

EXPECTED_FILES = ("start.txt", "forward.txt", "left.txt", "right.txt", "Results.xlsx")
#: condition -> worksheet name in Results.xlsx
SHEETS = {"right": "Right", "left": "Left", "start": "Start", "straight": "Forward"}
SHEET_COLUMNS = ["u_back_px", "v_back_px", "u_front_px", "v_front_px", "theta_sheet_deg"]


def _expected(data_dir: Path) -> str:
    return f"expected {', '.join(EXPECTED_FILES)} in {data_dir}"


def check_nxt_dir(data_dir: str | Path) -> Path:
    """Return ``data_dir`` if it holds every expected file, else raise :class:`NxtDataError`."""
    data_dir = Path(data_dir)
    if not data_dir.is_dir():
        raise NxtDataError(f"{data_dir}: no such data folder ({_expected(data_dir)})")
    missing = [f for f in EXPECTED_FILES if not (data_dir / f).is_file()]
    if missing:
        raise NxtDataError(f"{data_dir}: missing {', '.join(missing)} ({_expected(data_dir)})")
    return data_dir


def load_nxt_sheet(data_dir: str | Path) -> dict[str, pd.DataFrame]:
    """Per condition, the rows of the authors' worksheet (see :data:`SHEET_COLUMNS`).

    Raises
    ------
    NxtDataError
        When the workbook cannot be opened, a worksheet is missing, or a cell is not a number.
    """
    import openpyxl

    path = Path(data_dir) / "Results.xlsx"
    try:
        wb = openpyxl.load_workbook(path, read_only=True, data_only=True)
    except (OSError, zipfile.BadZipFile, KeyError, ValueError) as exc:
        raise NxtDataError(f"{path}: not a readable .xlsx workbook ({exc})") from None
    out: dict[str, pd.DataFrame] = {}
    try:
        for condition, name in SHEETS.items():
            if name not in wb.sheetnames:
                raise NxtDataError(f"{path}: no worksheet {name!r} (has {wb.sheetnames})")
            rows = []
            for r, cells in enumerate(wb[name].iter_rows(min_row=4, values_only=True), start=4):
                cells = tuple(cells[:5]) + (None,) * max(0, 5 - len(cells))
                if all(c is None for c in cells):
                    continue
                try:
                    rows.append([float(c) for c in cells])
                except (TypeError, ValueError):
                    raise NxtDataError(f"{path}: worksheet {name!r} row {r}: expected five"
                                       f" numbers, got {list(cells)}") from None
            out[condition] = pd.DataFrame(np.array(rows, dtype=float).reshape(-1, 5),
                                          columns=SHEET_COLUMNS)
    finally:
        wb.close()
    return out


def load_nxt_data(data_dir: str | Path) -> tuple[pd.DataFrame, dict[str, pd.DataFrame]]:
    """Check ``data_dir`` and read both the raw runs (long table) and the authors' sheet."""
    data_dir = check_nxt_dir(data_dir)
    runs = load_nxt_runs(data_dir)
    for stem, (condition, _sample) in NXT_FILES.items():
        if not (runs["condition"] == condition).any():
            raise NxtDataError(f"{data_dir / (stem + '.txt')}: no runs ({_expected(data_dir)})")
    return runs, load_nxt_sheet(data_dir)
