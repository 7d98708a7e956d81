"""The PDF document: page templates, numbered figures and tables, vector figures.

Text and tables are laid out by reportlab Platypus. Figures are drawn by matplotlib as PDF
and merged as vector graphics into the space Platypus reserved for them (pypdf), so that
lines and text in figures stay sharp at any zoom and remain searchable.
"""

from __future__ import annotations

import functools
import io
import math
import os
import re
import tempfile
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # no display; reports are built headless

import matplotlib.pyplot as plt  # noqa: E402
from pypdf import PdfReader, PdfWriter, Transformation  # noqa: E402
from reportlab.lib import colors  # noqa: E402
from reportlab.lib.enums import TA_CENTER, TA_LEFT  # noqa: E402
from reportlab.lib.pagesizes import A4  # noqa: E402
from reportlab.lib.styles import ParagraphStyle, StyleSheet1  # noqa: E402
from reportlab.lib.units import mm  # noqa: E402
from reportlab.pdfbase import pdfmetrics  # noqa: E402
from reportlab.pdfbase.ttfonts import TTFont  # noqa: E402
from reportlab.pdfgen import canvas as rl_canvas  # noqa: E402
from reportlab.platypus import (  # noqa: E402
    BaseDocTemplate,
    CondPageBreak,
    Flowable,
    Frame,
    KeepTogether,
    PageTemplate,
    Paragraph,
    Spacer,
    Table,
    TableStyle,
)

from seeprobe.report.formatting import safe_text  # noqa: E402

FONT = "DejaVuSans"
FONT_BOLD = "DejaVuSans-Bold"
FONT_ITALIC = "DejaVuSans-Oblique"

PAGE_WIDTH, PAGE_HEIGHT = A4
MARGIN = 18 * mm
TEXT_WIDTH = PAGE_WIDTH - 2 * MARGIN


@functools.cache  # once per process
def register_fonts() -> None:
    """Register the DejaVu fonts shipped with matplotlib (Greek letters, ±, arrows, µ)."""
    font_dir = Path(matplotlib.get_data_path()) / "fonts" / "ttf"
    for name in (FONT, FONT_BOLD, FONT_ITALIC, "DejaVuSans-BoldOblique"):  # NAME.ttf
        pdfmetrics.registerFont(TTFont(name, str(font_dir / f"{name}.ttf")))
    pdfmetrics.registerFontFamily(
        FONT, normal=FONT, bold=FONT_BOLD, italic=FONT_ITALIC, boldItalic="DejaVuSans-BoldOblique"
    )


def _styles() -> StyleSheet1:
    sheet = StyleSheet1()
    base = ParagraphStyle("body", fontName=FONT, fontSize=9.5, leading=13, spaceAfter=4)
    sheet.add(base)
    sheet.add(ParagraphStyle("title", parent=base, fontName=FONT_BOLD, fontSize=18, leading=23,
                             spaceAfter=6, alignment=TA_LEFT))
    sheet.add(ParagraphStyle("subtitle", parent=base, fontSize=11, leading=15,
                             textColor=colors.HexColor("#444444"), spaceAfter=10))
    sheet.add(ParagraphStyle("h1", parent=base, fontName=FONT_BOLD, fontSize=13.5, leading=17,
                             spaceBefore=10, spaceAfter=5))
    sheet.add(ParagraphStyle("h2", parent=base, fontName=FONT_BOLD, fontSize=11, leading=14,
                             spaceBefore=8, spaceAfter=3))
    sheet.add(ParagraphStyle("caption", parent=base, fontSize=8.5, leading=11, spaceBefore=2,
                             spaceAfter=10, alignment=TA_CENTER))
    sheet.add(ParagraphStyle("table_title", parent=base, fontSize=8.5, leading=11,
                             spaceBefore=6, spaceAfter=3, alignment=TA_LEFT))
    sheet.add(ParagraphStyle("cell", parent=base, fontSize=7.6, leading=9.4, spaceAfter=0))
    sheet.add(ParagraphStyle("cell_head", parent=base, fontName=FONT_BOLD, fontSize=7.6,
                             leading=9.4, spaceAfter=0))
    sheet.add(ParagraphStyle("note", parent=base, fontSize=8, leading=10.5,
                             textColor=colors.HexColor("#333333")))
    sheet.add(ParagraphStyle("warning", parent=base, fontSize=8.5, leading=11,
                             textColor=colors.HexColor("#8a4b00"), leftIndent=8))
    return sheet


@dataclass(frozen=True)
class ReportInfo:
    """What was written: the file, its page count, figure captions and table titles."""

    path: str
    pages: int
    figures: tuple[str, ...] = ()
    tables: tuple[str, ...] = ()
    sections: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {"path": self.path, "pages": self.pages, "figures": list(self.figures),
                "tables": list(self.tables), "sections": list(self.sections)}


class _FigureSlot(Flowable):
    """Space for one matplotlib figure; records where it landed so the PDF can be merged in."""

    def __init__(self, pdf_bytes: bytes, width: float, height: float, placements: list):
        super().__init__()
        self.pdf_bytes = pdf_bytes
        self.width = width
        self.height = height
        self._placements = placements

    def wrap(self, avail_width: float, avail_height: float) -> tuple[float, float]:
        return self.width, self.height

    def draw(self) -> None:
        x0, y0 = self.canv.absolutePosition(0, 0)
        self._placements.append(
            (self.canv.getPageNumber(), x0, y0, self.width, self.height, self.pdf_bytes)
        )


class _FigureBlock(Flowable):
    """A figure with its caption (and the heading or intro kept with it): drawn at its
    natural size where it fits, shrunk down to 60 % to fill the rest of a page rather
    than leave it half empty, else moved whole to the next page."""

    def __init__(self, before: list[Flowable], slot: _FigureSlot, caption: Paragraph):
        super().__init__()
        self.before, self.slot, self.caption = before, slot, caption
        self.natural = (slot.width, slot.height)
        self._parts: list[tuple[Flowable, float, float]] = []

    def _layout(self, avail_width: float, scale: float) -> float:
        self.slot.width, self.slot.height = self.natural[0] * scale, self.natural[1] * scale
        self._parts = []
        total = 0.0
        for f in [*self.before, self.slot, self.caption]:
            w, h = f.wrap(avail_width, 10_000)
            space = f.getSpaceBefore() if total else 0.0
            self._parts.append((f, w, h + space))
            total += h + space + (f.getSpaceAfter() if f is not self.caption else 0.0)
        return total

    def wrap(self, avail_width: float, avail_height: float) -> tuple[float, float]:
        self.width = avail_width
        self.height = self._layout(avail_width, 1.0)
        if self.height > avail_height:
            fixed = self.height - self.natural[1]
            scale = (avail_height - fixed) / self.natural[1]
            if scale >= 0.6:
                self.height = self._layout(avail_width, scale * 0.995)
        return self.width, self.height

    def split(self, avail_width: float, avail_height: float) -> list[Flowable]:
        return []  # never split: shrunk by wrap, else moved to the next page

    def draw(self) -> None:
        y = self.height
        for f, w, h in self._parts:
            y -= h
            x = (self.width - w) / 2 if f is self.slot else 0.0
            f.drawOn(self.canv, x, y)


class _Heading(Paragraph):
    """A heading that also becomes an entry of the PDF's outline (bookmarks)."""

    def __init__(self, text: str, style: ParagraphStyle, title: str, level: int):
        super().__init__(text, style)
        self._title = title
        self._level = level

    def draw(self) -> None:
        super().draw()
        key = f"h{id(self)}"
        self.canv.bookmarkPage(key)
        self.canv.addOutlineEntry(self._title, key, level=self._level, closed=False)


def _numbered_canvas(header_left: str, header_right: str, footer_left: str) -> type:
    """A canvas class that writes "Page N of M" once the page count is known."""

    class NumberedCanvas(rl_canvas.Canvas):
        def __init__(self, *args: Any, **kwargs: Any):
            super().__init__(*args, **kwargs)
            self._page_states: list[dict] = []

        def showPage(self) -> None:  # noqa: N802 - reportlab's name
            self._page_states.append(dict(self.__dict__))
            self._startPage()

        def save(self) -> None:
            total = len(self._page_states)
            for state in self._page_states:
                self.__dict__.update(state)
                self._decorate(total)
                super().showPage()
            super().save()

        def _decorate(self, total: int) -> None:
            page = self._pageNumber
            self.saveState()
            self.setStrokeColor(colors.HexColor("#999999"))
            self.setLineWidth(0.4)
            self.setFillColor(colors.HexColor("#444444"))
            self.setFont(FONT, 7.5)
            if page > 1:
                top = PAGE_HEIGHT - MARGIN + 6 * mm
                self.drawString(MARGIN, top, header_left[:110])
                self.drawRightString(PAGE_WIDTH - MARGIN, top, header_right)
                self.line(MARGIN, top - 2 * mm, PAGE_WIDTH - MARGIN, top - 2 * mm)
            bottom = MARGIN - 9 * mm
            self.line(MARGIN, bottom + 4 * mm, PAGE_WIDTH - MARGIN, bottom + 4 * mm)
            self.drawString(MARGIN, bottom, footer_left)
            self.drawRightString(PAGE_WIDTH - MARGIN, bottom, f"Page {page} of {total}")
            self.restoreState()

    return NumberedCanvas


class ReportDocument:
    """A report being assembled: add headings, text, figures and tables, then :meth:`save`.

    Figures and tables are numbered in the order they are added ("Figure 3: ...").

    Parameters
    ----------
    title : the document title (title block and page header).
    reference : short identifier for the page header (a run id, a study name).
    generator : text of the page footer's left side (tool and version).
    progress : called with a short message as each figure is drawn and at each stage of
        :meth:`save` (long reports).
    """

    def __init__(self, title: str, *, reference: str = "", generator: str = "",
                 progress: Any = None):
        register_fonts()
        self.progress = progress or (lambda _msg: None)
        self.title = title
        self.reference = reference
        self.generator = generator or "seeprobe"
        self.styles = _styles()
        self.story: list[Flowable] = []
        self.figure_captions: list[str] = []
        self.table_titles: list[str] = []
        self.section_titles: list[str] = []
        self._placements: list[tuple] = []
        self._pending: list[Flowable] = []  # heading (and intro) kept with what follows
        self._sized_styles: dict[str, ParagraphStyle] = {}

    def _emit(self, flowables: list[Flowable], *, keep: bool = True) -> None:
        """Add flowables; a pending heading travels with them onto the same page."""
        parts = self._pending + flowables
        self._pending = []
        if keep:
            self.story.append(KeepTogether(parts))
        else:
            self.story.extend(parts)

    def flush(self) -> None:
        """Place a pending heading even if nothing follows it."""
        if self._pending:
            self.story.extend(self._pending)
            self._pending = []

    # -- text ---------------------------------------------------------------------------
    def title_block(self, title: str, subtitle: str | None = None) -> None:
        self.story.append(Paragraph(safe_text(title), self.styles["title"]))
        if subtitle:
            self.story.append(Paragraph(safe_text(subtitle), self.styles["subtitle"]))

    def heading(self, text: str, level: int = 1) -> None:
        """A section heading; level 1 starts on a fresh page when little room is left."""
        self.flush()
        if level == 1:
            self.section_titles.append(text)
            self.story.append(CondPageBreak(40 * mm))
        style = self.styles["h1" if level == 1 else "h2"]
        self._pending.append(_Heading(safe_text(text), style, text, level - 1))

    def paragraph(self, text: str, style: str = "body", *, markup: bool = False,
                  intro: bool = False) -> None:
        """A paragraph; ``markup=True`` keeps reportlab tags (``<b>``), else text is escaped.

        ``intro=True`` keeps it with the next figure or table (like a heading).
        """
        par = Paragraph(text if markup else safe_text(text), self.styles[style])
        if intro:
            self._pending.append(par)
        else:
            self._emit([par], keep=False)

    def bullets(self, items: list[str], style: str = "body") -> None:
        self._emit([Paragraph(safe_text(item), self.styles[style], bulletText="•")
                    for item in items], keep=False)

    # -- figures ------------------------------------------------------------------------
    def figure(self, fig: plt.Figure, caption: str, *, width_mm: float | None = None) -> int:
        """Add a matplotlib figure (vector) with the caption "Figure N: caption"; closes ``fig``.

        Returns the figure number.
        """
        number = len(self.figure_captions) + 1
        short = caption if len(caption) <= 60 else caption[:59] + "…"
        self.progress(f"figure {number}: {short}")
        w_in, h_in = fig.get_size_inches()
        width = min((width_mm * mm) if width_mm else w_in * 72, TEXT_WIDTH)
        height = width * h_in / w_in
        max_height = PAGE_HEIGHT - 2 * MARGIN - 30 * mm
        if height > max_height:  # keep caption and figure on one page
            width *= max_height / height
            height = max_height
        buffer = io.BytesIO()
        # Type 3 glyphs (matplotlib's default) keep the text searchable and save twice as
        # fast as embedding TrueType subsets per figure
        with plt.rc_context({"pdf.fonttype": 3}):
            fig.savefig(buffer, format="pdf")
        plt.close(fig)
        text = f"Figure {number}: {caption}"
        self.figure_captions.append(text)
        slot = _FigureSlot(buffer.getvalue(), width, height, self._placements)
        block = _FigureBlock(self._pending, slot, Paragraph(safe_text(text),
                                                            self.styles["caption"]))
        self._pending = []
        self.story.append(block)
        return number

    # -- tables -------------------------------------------------------------------------
    def table(self, header: list[str], rows: list[list[Any]], title: str, *,
              col_widths: list[float] | None = None, notes: list[str] | None = None,
              first_col_bold: bool = False, row_height_mm: float | None = None) -> int:
        """A table titled "Table N: title" above it; the header repeats when it splits.

        ``col_widths`` are fractions of the text width (normalised). Cells are wrapped
        paragraphs; a reportlab ``Flowable`` cell is placed as it is. Returns the table number.
        """
        number = len(self.table_titles) + 1
        text = f"Table {number}: {title}"
        self.table_titles.append(text)
        cell, head = self.styles["cell"], self.styles["cell_head"]
        mins, naturals = _column_needs(header, rows, first_col_bold)
        widths = _auto_widths(mins, naturals)
        if col_widths:  # the requested layout, unless it would break a word
            total = sum(col_widths)
            wanted = [TEXT_WIDTH * w / total for w in col_widths]
            if all(w >= m for w, m in zip(wanted, mins, strict=True)):
                widths = wanted

        def para(value: Any, style: ParagraphStyle, width: float) -> Paragraph:
            markup, size = fit_cell(str(value), width - 6.0, style.fontName, style.fontSize)
            if size != style.fontSize:
                style = self._sized(style, size)
            return Paragraph(markup, style)

        data = [[para(h, head, widths[j]) for j, h in enumerate(header)]]
        # a Flowable cell (an image, a plugin's own paragraph) goes in as it is
        data += [[value if isinstance(value, Flowable) else
                  para("" if value is None else value, head if first_col_bold and j == 0
                       else cell, widths[j]) for j, value in enumerate(row)] for row in rows]
        heights = None if row_height_mm is None else [None] + [row_height_mm * mm] * len(rows)
        table = Table(data, colWidths=widths, rowHeights=heights, repeatRows=1, hAlign="LEFT")
        style = [
            ("LINEABOVE", (0, 0), (-1, 0), 0.8, colors.black),
            ("LINEBELOW", (0, 0), (-1, 0), 0.5, colors.black),
            ("LINEBELOW", (0, -1), (-1, -1), 0.8, colors.black),
            ("VALIGN", (0, 0), (-1, -1), "TOP"),
            ("TOPPADDING", (0, 0), (-1, -1), 1.6),
            ("BOTTOMPADDING", (0, 0), (-1, -1), 1.6),
            ("LEFTPADDING", (0, 0), (-1, -1), 3),
            ("RIGHTPADDING", (0, 0), (-1, -1), 3),
        ]
        for i in range(2, len(data), 2):
            style.append(("BACKGROUND", (0, i), (-1, i), colors.HexColor("#f1f3f6")))
        table.setStyle(TableStyle(style))
        title_par = Paragraph(f"<b>Table {number}:</b> {safe_text(title)}",
                              self.styles["table_title"])
        parts: list[Flowable] = [title_par, table]
        if notes:
            parts += [Paragraph(safe_text(n), self.styles["note"]) for n in notes]
        parts.append(Spacer(1, 3 * mm))
        if len(rows) <= 14:  # short tables stay whole; longer ones flow on, header repeated
            self._emit(parts)
        else:
            self.story.append(CondPageBreak(50 * mm))
            self._emit(parts, keep=False)
        return number

    def key_value_table(self, header: list[str], rows: list[list[Any]], title: str,
                        key_width: float) -> int:
        """A two-column table, its key column ``key_width`` of the text width, in bold."""
        return self.table(header, rows, title, col_widths=[key_width, 1 - key_width],
                          first_col_bold=True)

    def _sized(self, style: ParagraphStyle, size: float) -> ParagraphStyle:
        """``style`` at a smaller font size (cached): a long token shrinks, never breaks."""
        key = f"{style.name}@{size:.2f}"
        if key not in self._sized_styles:
            self._sized_styles[key] = ParagraphStyle(
                key, parent=style, fontSize=size, leading=style.leading * size / style.fontSize)
        return self._sized_styles[key]

    # -- output -------------------------------------------------------------------------
    def save(self, path: str | Path) -> ReportInfo:
        """Write the PDF atomically: a temporary file in the target folder, then rename.

        A failure at any point leaves no file at ``path`` (nor a stale temporary file).
        """
        path = Path(path)
        self.flush()
        self.progress("laying out pages")
        layout = io.BytesIO()
        self._placements.clear()
        doc = BaseDocTemplate(layout, pagesize=A4, leftMargin=MARGIN, rightMargin=MARGIN,
                              topMargin=MARGIN, bottomMargin=MARGIN)  # metadata: see below
        frame = Frame(MARGIN, MARGIN, TEXT_WIDTH, PAGE_HEIGHT - 2 * MARGIN, id="body",
                      leftPadding=0, rightPadding=0, topPadding=0, bottomPadding=0)
        doc.addPageTemplates([PageTemplate(id="page", frames=[frame])])
        canvasmaker = _numbered_canvas(self.title, self.reference, self.generator)
        doc.build(list(self.story), canvasmaker=canvasmaker)
        self.progress(f"merging {len(self._placements)} vector figures")
        reader = PdfReader(io.BytesIO(layout.getvalue()))
        writer = PdfWriter(clone_from=reader)
        for page_no, x0, y0, width, height, pdf_bytes in self._placements:
            fig_page = PdfReader(io.BytesIO(pdf_bytes)).pages[0]
            box = fig_page.mediabox
            transform = Transformation().scale(width / float(box.width),
                                               height / float(box.height)).translate(x0, y0)
            writer.pages[page_no - 1].merge_transformed_page(fig_page, transform)
        stamp = datetime.now(UTC).strftime("D:%Y%m%d%H%M%S+00'00'")
        writer.add_metadata({"/Title": self.title, "/Author": "seeprobe",
                             "/Subject": self.reference, "/Creator": self.generator,
                             "/Producer": self.generator,
                             "/CreationDate": stamp, "/ModDate": stamp})
        if self.section_titles:
            writer.page_mode = "/UseOutlines"  # open with the section bookmarks shown
        pages = len(writer.pages)
        self.progress(f"writing {pages} pages")
        write_atomically(path, writer)
        return ReportInfo(path=str(path), pages=pages, figures=tuple(self.figure_captions),
                          tables=tuple(self.table_titles), sections=tuple(self.section_titles))


def current_umask() -> int:
    """The process umask (read by setting it and putting it back)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_atomically(path: Path, writer: PdfWriter) -> None:
    """Write ``writer`` to a temporary file beside ``path``, fsync it, then ``os.replace``."""
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~current_umask())  # mkstemp makes 0600: colleagues could not read
        with os.fdopen(fd, "wb") as fh:
            writer.write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp_name, path)
    except BaseException:
        try:
            os.unlink(tmp_name)
        except FileNotFoundError:
            pass
        raise


#: Characters after which a long key or path may wrap (``device.right_wheel_bias_pct``).
_SEPARATORS = re.compile(r"(?<=[/._\-,:=])")
MIN_CELL_FONT = 6.0


def fit_cell(text: str, width: float, font: str, size: float) -> tuple[str, float]:
    """Paragraph markup and font size that fit every token of ``text`` into ``width``
    points without breaking it mid-token: the font shrinks (down to 6 pt); a token still
    too long wraps after a separator (``/ . _ - , : =``).

    Examples
    --------
    >>> register_fonts()
    >>> fit_cell("x (mm)", 100, FONT, 7.6)
    ('x (mm)', 7.6)
    >>> fit_cell("device.right_wheel_bias_pct", 60, FONT, 7.6)[0]
    'device.right_wheel_<br/>bias_pct'
    """
    words = _split_words(text)
    widest = max(pdfmetrics.stringWidth(w, font, size) for w in words)
    if widest <= width or width <= 0:
        return safe_text(text), size
    shrunk = size * width / widest
    if shrunk >= MIN_CELL_FONT:
        return safe_text(text), math.floor(shrunk * 20) / 20
    size = MIN_CELL_FONT
    out = []
    for word in words:
        if pdfmetrics.stringWidth(word, font, size) <= width:
            out.append(safe_text(word))
            continue
        lines, line = [], ""
        for part in _SEPARATORS.split(word):
            if line and pdfmetrics.stringWidth(line + part, font, size) > width:
                lines.append(line)
                line = part
            else:
                line += part
        lines.append(line)
        out.append("<br/>".join(safe_text(x) for x in lines))
    return " ".join(out), size


def _split_words(text: str) -> list[str]:
    """Words a Paragraph may break between (a no-break space joins, unlike ``str.split``)."""
    return [w for w in re.split(r"[ \t\n]+", text) if w] or [""]


def _column_needs(header: list[str], rows: list[list[Any]], bold_first: bool
                  ) -> tuple[list[float], list[float]]:
    """Per column: the width of its longest word and of its longest cell at the cell font
    size (points, padded)."""
    pad = 6.5  # left + right cell padding and a little air
    mins, naturals = [], []
    for j, head in enumerate(header):
        cells = ["" if j >= len(r) or isinstance(r[j], Flowable) or r[j] is None else str(r[j])
                 for r in rows]

        cell_font = FONT_BOLD if (bold_first and j == 0) else FONT

        def width(text: str, font: str = cell_font) -> float:
            return pdfmetrics.stringWidth(text, font, 7.6)

        words = [w for t in cells for w in _split_words(t)]
        min_w = max(max(width(w) for w in words),
                    max((width(w, FONT_BOLD) for w in _split_words(str(head))), default=0.0))
        nat_w = max(max((width(t) for t in cells), default=0.0), width(str(head), FONT_BOLD))
        mins.append(min(min_w, TEXT_WIDTH * 0.45) + pad)
        naturals.append(min(max(nat_w, min_w), TEXT_WIDTH) + pad)
    return mins, naturals


def _auto_widths(mins: list[float], naturals: list[float]) -> list[float]:
    """Column widths as a browser lays out a table: every column at least as wide as its
    longest word (numbers never break), the rest of the text width shared in proportion to
    how much more each column would need to fit its longest cell on one line (``mins``
    and ``naturals`` from :func:`_column_needs`)."""
    total_nat, total_min = sum(naturals), sum(mins)
    if total_nat <= TEXT_WIDTH:
        return [w * TEXT_WIDTH / total_nat for w in naturals]
    if total_min >= TEXT_WIDTH:
        return [w * TEXT_WIDTH / total_min for w in mins]
    extra = TEXT_WIDTH - total_min
    want = [n - m for n, m in zip(naturals, mins, strict=True)]
    total_want = sum(want) or 1.0
    return [m + extra * w / total_want for m, w in zip(mins, want, strict=True)]
