"""Re-deriving the published numbers of the seed studies, and auditing them.

``reproduce(study, data_dir=None, **options) -> ReproductionResult`` runs one study declared in
``analysis/<study>.yaml``: ``see-nxt`` (needs the authors' data folder), ``see-youbot`` and
``five-axis`` (no data published; audited from their own numbers and simulated). Replicas of a
seed's own (flawed) methods live only in this package, named ``seed_*``, beside the correct
computation, which always goes through :mod:`seeprobe.stats`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from seeprobe.reproduce.result import VERDICTS, ReproductionResult, Row, Tolerance

__all__ = ["STUDIES", "VERDICTS", "ReproductionResult", "Row", "Tolerance", "reproduce"]

#: study name -> whether it reads a data folder
STUDIES = {"see-nxt": True, "see-youbot": False, "five-axis": False}


def reproduce(study: str, data_dir: str | Path | None = None, *, figures: bool = True,
              **options: Any) -> ReproductionResult:
    """Run the audit of ``study``.

    Parameters
    ----------
    study : one of :data:`STUDIES`.
    data_dir : the data folder (see-nxt only).
    figures : build the figures for the PDF.
    options : passed to the study (``overrides=[...]`` for the simulated runs,
        ``simulate=False`` to skip them).

    Raises
    ------
    KeyError
        Unknown study.
    seeprobe.reproduce.nxt_data.NxtDataError
        see-nxt with a missing or malformed data folder.
    seeprobe.reproduce.spec.SpecError
        A missing or malformed ``analysis/<study>.yaml``.
    """
    if study == "see-nxt":
        from seeprobe.reproduce.see_nxt import reproduce_see_nxt

        if data_dir is None:
            raise ValueError("see-nxt needs its data folder")
        return reproduce_see_nxt(data_dir, figures=figures)
    if study == "see-youbot":
        from seeprobe.reproduce.see_youbot import reproduce_see_youbot

        return reproduce_see_youbot(figures=figures, **options)
    if study == "five-axis":
        from seeprobe.reproduce.five_axis import reproduce_five_axis

        return reproduce_five_axis(figures=figures, **options)
    raise KeyError(f"unknown study {study!r} (known: {', '.join(STUDIES)})")
