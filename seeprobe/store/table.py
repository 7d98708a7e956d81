"""The long measurement table of DESIGN.md, built from a run's stored samples."""

from __future__ import annotations

import pandas as pd

from seeprobe.store.db import RunStore as Store

KEY_COLUMNS = ["condition", "trial", "sample", "status", "reason"]


def _ordered_union(dicts: list[dict]) -> list[str]:
    return list(dict.fromkeys(k for d in dicts for k in d))


def samples_table(store: Store, run_id: str, *, truth: bool = False) -> pd.DataFrame:
    """One row per (condition, trial, sample): values are the frame means.

    Columns: ``condition, trial, sample, status, reason``, then the unit-suffixed values
    (``x_mm``, ``theta_deg``, ...), then ``nominal_*`` and, with ``truth``, the simulated
    ground truth as ``true_*``. A failed sample has empty values.
    """
    store.get_run(run_id)  # raises RunNotFound
    records = list(store.iter_samples(run_id))
    value_cols = _ordered_union([r.values for r in records])
    nominal_cols = _ordered_union([r.nominal for r in records])
    truth_cols = _ordered_union([r.truth or {} for r in records]) if truth else []
    rows = [{"condition": r.condition, "trial": r.trial, "sample": r.sample, "status": r.status,
             "reason": r.reason or "", **r.values,
             **{f"nominal_{c}": v for c, v in r.nominal.items()},
             **{f"true_{c}": v for c, v in (r.truth or {}).items()}} for r in records]
    columns = (KEY_COLUMNS + value_cols + [f"nominal_{c}" for c in nominal_cols]
               + [f"true_{c}" for c in truth_cols])
    frame = pd.DataFrame(rows, columns=columns)
    for c in columns[len(KEY_COLUMNS):]:
        frame[c] = pd.to_numeric(frame[c], errors="coerce")
    return frame


def frames_table(store: Store, run_id: str) -> pd.DataFrame:
    """One row per frame: ``condition, trial, sample, frame, status, reason`` and values."""
    store.get_run(run_id)
    rows = list(store.iter_frames(run_id))
    value_cols = [k for k in _ordered_union(rows) if k not in (*KEY_COLUMNS, "frame")]
    columns = ["condition", "trial", "sample", "frame", "status", "reason", *value_cols]
    frame = pd.DataFrame(rows, columns=columns)
    frame["reason"] = frame["reason"].fillna("")
    return frame
