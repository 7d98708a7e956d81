"""matplotlib figures of a report, each a pure function of plain arrays returning a Figure.

Sizes are in inches at the width of the text column (about 6.7 in), fonts at 8 pt so that
the figure text matches the body text once placed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Ellipse  # noqa: E402
from scipy import stats  # noqa: E402

from seeprobe.report.formatting import format_uncertainty, format_value  # noqa: E402

TEXT_WIDTH_IN = 6.7
COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2",
          "#17becf", "#7f7f7f", "#bcbd22"]

RC = {"font.size": 8, "axes.titlesize": 8.5, "axes.labelsize": 8, "xtick.labelsize": 7,
      "ytick.labelsize": 7, "legend.fontsize": 7, "axes.grid": True, "grid.alpha": 0.3,
      "grid.linewidth": 0.5, "lines.linewidth": 1.0, "axes.spines.top": False,
      "axes.spines.right": False, "figure.constrained_layout.use": True}


@dataclass
class PoseGroup:
    """Planar poses of one group, in the map frame: what the pose figures need."""

    name: str
    x_mm: np.ndarray
    y_mm: np.ndarray
    excluded: np.ndarray  # bool mask: outliers left out of the statistics
    theta_deg: np.ndarray | None = None
    nominal_x_mm: float | None = None
    nominal_y_mm: float | None = None
    nominal_theta_deg: float | None = None
    units: tuple[str, str] = ("mm", "mm")
    labels: tuple[str, str] = ("x", "y")

    @property
    def used(self) -> np.ndarray:
        return np.isfinite(self.x_mm) & np.isfinite(self.y_mm) & ~self.excluded


def _grid_margins(fig: plt.Figure, height_in: float, *, suptitle: bool = False,
                  rows: int) -> None:
    """Fixed margins for a grid of panels (a constrained layout costs one extra draw).

    The 0.9 in gap between rows holds the upper panel's (rotated) tick labels and x label
    and the lower panel's two-line title.
    """
    top_in = 0.4 + (0.2 if suptitle else 0)
    bottom_in = 0.5
    gap_in = 0.9
    panel_in = (height_in - top_in - bottom_in - gap_in * (rows - 1)) / rows
    fig.subplots_adjust(left=0.085, right=0.985, bottom=bottom_in / height_in,
                        top=1 - top_in / height_in, wspace=0.52,
                        hspace=gap_in / max(panel_in, 0.3))


def ellipse_scale(n: int, *, level: float = 0.95, kind: str = "prediction", p: int = 2) -> float:
    """Squared Mahalanobis radius of a ``level`` region from a sample of ``n`` (F quantile).

    ``prediction``: where a new observation falls with probability ``level``;
    ``confidence``: the region of the mean. Both use the F distribution, since mean and
    covariance are estimated (an "n_std = 2" ellipse holds 86 %, not 95 %).
    """
    if n <= p:
        return float("nan")
    f = stats.f.ppf(level, p, n - p)
    c = p * (n - 1) / (n - p) * f
    return c * (n + 1) / n if kind == "prediction" else c / n


def _ellipse(mean: np.ndarray, cov: np.ndarray, scale: float, **kw) -> Ellipse | None:
    if not np.all(np.isfinite(cov)) or not math.isfinite(scale):
        return None
    values, vectors = np.linalg.eigh(cov)
    values = np.clip(values, 0, None)
    angle = math.degrees(math.atan2(vectors[1, 1], vectors[0, 1]))
    width, height = 2 * np.sqrt(scale * values[::-1])
    return Ellipse(tuple(mean), width, height, angle=angle, **kw)


def _legend_outside(ax, *handles_labels) -> None:
    """The legend to the right of the axes, where it hides no data."""
    ax.legend(*handles_labels, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False,
              borderaxespad=0)


def _arrows(ax, x, y, theta_deg, length, color, alpha=0.8, width=0.6) -> None:
    t = np.radians(theta_deg)
    ax.quiver(x, y, length * np.cos(t), length * np.sin(t), angles="xy", scale_units="xy",
              scale=1, color=color, alpha=alpha, width=0.0025 * width / 0.6, headwidth=4,
              headlength=5, zorder=3)


def pose_map(groups: Sequence[PoseGroup], *,
             map_sheet_mm: tuple[float, float, float, float] | None = None) -> plt.Figure:
    """All poses on the map: samples, heading arrows, nominal poses and 95 % ellipses;
    ``map_sheet_mm`` = (x0, y0, width, height) of the sheet in the map frame, drawn below."""
    with plt.rc_context(RC):
        fig, ax = plt.subplots(figsize=(TEXT_WIDTH_IN, 3.8))
        nominal = np.array([(g.nominal_x_mm, g.nominal_y_mm) for g in groups if
                            g.nominal_x_mm is not None and g.nominal_y_mm is not None],
                           float).reshape(-1, 2)
        xs = np.concatenate([*(g.x_mm[np.isfinite(g.x_mm)] for g in groups), nominal[:, 0]])
        ys = np.concatenate([*(g.y_mm[np.isfinite(g.y_mm)] for g in groups), nominal[:, 1]])
        span = max(np.ptp(xs), np.ptp(ys), 1e-9)
        arrow = 0.045 * span
        for i, g in enumerate(groups):
            color = COLORS[i % len(COLORS)]
            used = g.used
            ax.scatter(g.x_mm[used], g.y_mm[used], s=9, color=color, label=g.name, zorder=4,
                       linewidths=0)
            if g.excluded.any():
                ax.scatter(g.x_mm[g.excluded], g.y_mm[g.excluded], s=22, marker="x",
                           color=color, linewidths=0.9, zorder=4)
            if g.theta_deg is not None:
                _arrows(ax, g.x_mm[used], g.y_mm[used], g.theta_deg[used], arrow, color, 0.5)
            _draw_prediction_ellipse(ax, g, color)
            if g.nominal_x_mm is not None and g.nominal_y_mm is not None:
                ax.scatter([g.nominal_x_mm], [g.nominal_y_mm], marker="+", s=70, color="black",
                           linewidths=1.1, zorder=5)
                if g.nominal_theta_deg is not None:
                    _arrows(ax, [g.nominal_x_mm], [g.nominal_y_mm], [g.nominal_theta_deg],
                            1.5 * arrow, "black", 0.9, width=0.9)
        handles, labels = ax.get_legend_handles_labels()
        from matplotlib.lines import Line2D

        handles += [Line2D([], [], marker="+", color="black", ls="", markersize=8),
                    Line2D([], [], color="gray", lw=0.8)]
        labels += ["nominal pose", "95 % prediction ellipse"]
        if any(g.excluded.any() for g in groups):
            handles.append(Line2D([], [], marker="x", color="gray", ls="", markersize=5))
            labels.append("excluded (outlier)")
        _legend_outside(ax, handles, labels)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel(f"{groups[0].labels[0]} ({groups[0].units[0]})")
        ax.set_ylabel(f"{groups[0].labels[1]} ({groups[0].units[1]})")
        if map_sheet_mm:  # the sheet the robot works on, as in the seed's Figs. 11-15
            from matplotlib.patches import Rectangle

            x0, y0, w, h = map_sheet_mm
            ax.add_patch(Rectangle((x0, y0), w, h, fill=False, ec="0.45", lw=0.9, zorder=1))
            x_lo, x_hi = min(x0, float(np.min(xs))), max(x0 + w, float(np.max(xs)))
            y_lo, y_hi = min(y0, float(np.min(ys))), max(y0 + h, float(np.max(ys)))
            mx, my = 0.03 * (x_hi - x_lo), 0.03 * (y_hi - y_lo)
            ax.set_xlim(x_lo - mx, x_hi + mx)
            ax.set_ylim(y_lo - my, y_hi + my)
            ax.set_aspect("equal", adjustable="box")
        return fig


def _draw_prediction_ellipse(ax, g: PoseGroup, color: str, *, with_mean: bool = False) -> None:
    used = g.used
    n = int(used.sum())
    if n < 3:
        return
    pts = np.column_stack([g.x_mm[used], g.y_mm[used]])
    mean = pts.mean(axis=0)
    cov = np.cov(pts, rowvar=False, ddof=1)
    e = _ellipse(mean, cov, ellipse_scale(n, kind="prediction"), fill=False, ec=color, lw=0.9)
    if e is not None:
        ax.add_patch(e)
    if with_mean:
        e = _ellipse(mean, cov, ellipse_scale(n, kind="confidence"), fill=False, ec=color,
                     lw=0.8, ls="--")
        if e is not None:
            ax.add_patch(e)
        ax.scatter([mean[0]], [mean[1]], marker="o", s=20, facecolor="white", edgecolor=color,
                   linewidths=1.0, zorder=6)


def _panel_grid(n: int, row_height_in: float):
    """A text-wide grid of ``n`` panels, at most 3 a row: ``(fig, axes)``, the ``n`` axes
    in reading order."""
    ncols = max(1, min(3, n))
    nrows = math.ceil(n / ncols)
    height = row_height_in * nrows + 0.3
    fig, axes = plt.subplots(nrows, ncols, figsize=(TEXT_WIDTH_IN, height), squeeze=False,
                             layout="none")
    _grid_margins(fig, height, rows=nrows)
    for ax in axes.flat[n:]:  # the empty cells of the last row
        ax.set_visible(False)
    return fig, axes.flat[:n]


def pose_panels(groups: Sequence[PoseGroup]) -> plt.Figure:
    """One zoomed panel per group: samples, heading arrows, mean, 95 % prediction ellipse
    (solid) and 95 % confidence ellipse of the mean (dashed); the nominal pose when near."""
    with plt.rc_context(RC):
        fig, axes = _panel_grid(len(groups), 2.45)
        for k, (g, ax) in enumerate(zip(groups, axes, strict=True)):
            color = COLORS[k % len(COLORS)]
            used = g.used
            x, y = g.x_mm[used], g.y_mm[used]
            if len(x) == 0:
                ax.set_title(f"{g.name}: no valid samples")
                continue
            spread = max(np.ptp(x), np.ptp(y), 1e-6)
            arrow_len = 0.18 * spread
            if len(x) >= 3:  # the panel shows the prediction ellipse: the nominal may be as far
                cov = np.cov(np.column_stack([x, y]), rowvar=False, ddof=1)
                semi = math.sqrt(max(ellipse_scale(len(x)) * float(np.max(np.linalg.eigvalsh(
                    cov))), 0.0)) if np.all(np.isfinite(cov)) else 0.0
                spread = max(spread, 2 * semi if math.isfinite(semi) else 0.0)
            ax.scatter(x, y, s=10, color=color, zorder=4, linewidths=0)
            if g.excluded.any():
                ax.scatter(g.x_mm[g.excluded], g.y_mm[g.excluded], s=25, marker="x",
                           color="black", linewidths=0.9, zorder=5)
            if g.theta_deg is not None:
                _arrows(ax, x, y, g.theta_deg[used], arrow_len, color, 0.55)
            _draw_prediction_ellipse(ax, g, color, with_mean=True)
            title = g.name
            if g.nominal_x_mm is not None and g.nominal_y_mm is not None:
                dx = g.nominal_x_mm - np.mean(x)
                dy = g.nominal_y_mm - np.mean(y)
                distance = math.hypot(dx, dy)
                if distance <= 1.5 * spread:
                    ax.scatter([g.nominal_x_mm], [g.nominal_y_mm], marker="+", s=60,
                               color="black", linewidths=1.1, zorder=6)
                else:  # the nominal pose would squeeze the scatter to a dot: point at it
                    ax.annotate("", xy=(0.5 + 0.42 * dx / distance, 0.5 + 0.42 * dy / distance),
                                xytext=(0.5, 0.5), xycoords="axes fraction",
                                textcoords="axes fraction", annotation_clip=False,
                                arrowprops=dict(arrowstyle="-|>", color="black", lw=0.9,
                                                mutation_scale=9), zorder=7)
                    title += f"\nnominal {distance:.0f} {g.units[0]} away (arrow)"
            ax.set_title(title)
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_xlabel(f"{g.labels[0]} ({g.units[0]})")
            ax.set_ylabel(f"{g.labels[1]} ({g.units[1]})")
            ax.tick_params(axis="x", labelrotation=30)
        return fig


def distribution_panels(group: str, variables: dict[str, np.ndarray],
                        labels: dict[str, str]) -> plt.Figure:
    """Per variable: histogram with the fitted normal density (upper row) and the normal
    Q-Q plot below it; variables side by side, 3 per row pair."""
    names = list(variables)
    ncols = max(1, min(3, len(names)))
    pairs = math.ceil(len(names) / ncols)
    with plt.rc_context(RC):
        height = 4.3 * pairs + 0.2
        fig, axes = plt.subplots(2 * pairs, ncols, figsize=(TEXT_WIDTH_IN, height),
                                 squeeze=False, layout="none")
        _grid_margins(fig, height, suptitle=True, rows=2 * pairs)
        # variable k sits in row pair k // ncols, column k % ncols: histogram above, Q-Q below
        cells = [(axes[2 * (k // ncols), k % ncols], axes[2 * (k // ncols) + 1, k % ncols])
                 for k in range(pairs * ncols)]
        for unused in cells[len(names):]:
            for ax in unused:
                ax.set_visible(False)
        for name, (ax_h, ax_q) in zip(names, cells[:len(names)], strict=True):
            values = np.asarray(variables[name], dtype=float)
            values = values[np.isfinite(values)]
            if len(values) < 2:
                ax_h.set_title(f"{labels[name]}: fewer than 2 values")
                ax_q.set_visible(False)
                continue
            mu, sd = float(np.mean(values)), float(np.std(values, ddof=1))
            bins = max(4, min(12, int(math.ceil(math.log2(len(values)) + 1))))  # Sturges
            ax_h.hist(values, bins=bins, density=True, color=COLORS[0], alpha=0.55,
                      edgecolor="white", linewidth=0.5)
            if sd > 0:
                grid = np.linspace(min(values.min(), mu - 3.2 * sd),
                                   max(values.max(), mu + 3.2 * sd), 200)
                ax_h.plot(grid, stats.norm.pdf(grid, mu, sd), color=COLORS[1])
            ax_h.set_xlabel(labels[name])
            ax_h.set_ylabel(f"density (1/{_unit_in(labels[name])})")
            ax_h.set_title(f"{labels[name]}: n = {len(values)}\n"
                           f"x̄ = {format_value(mu, sd)}, s = {format_uncertainty(sd)}",
                           fontsize=7.5)
            ax_h.tick_params(axis="x", labelrotation=30)
            (osm, osr), (slope, intercept, r) = stats.probplot(values, dist="norm")
            ax_q.scatter(osm, osr, s=8, color=COLORS[0], zorder=3, linewidths=0)
            line = np.array([osm.min(), osm.max()])
            ax_q.plot(line, slope * line + intercept, color=COLORS[1], lw=0.9)
            ax_q.set_title(f"normal Q-Q, r = {r:.3f}", fontsize=7.5)
            ax_q.set_xlabel("normal quantile")
            ax_q.set_ylabel(f"ordered {labels[name]}")
        fig.suptitle(f"{group}", fontsize=8.5, y=1 - 0.06 / height)
        return fig


def _unit_in(label_text: str) -> str:
    """``"x (mm)"`` → ``"mm"``."""
    if label_text.endswith(")") and "(" in label_text:
        return label_text[label_text.rindex("(") + 1:-1]
    return "unit"


def pca_panels(groups: Sequence[PoseGroup]) -> plt.Figure:
    """Centred position scatter per group with its principal axes (2·√λ long) and the share
    of variance each explains."""
    with plt.rc_context(RC):
        fig, axes = _panel_grid(len(groups), 2.35)
        for k, (g, ax) in enumerate(zip(groups, axes, strict=True)):
            used = g.used
            pts = np.column_stack([g.x_mm[used], g.y_mm[used]])
            if len(pts) < 3:
                ax.set_title(f"{g.name}: n < 3")
                continue
            centred = pts - pts.mean(axis=0)
            values, vectors = np.linalg.eigh(np.cov(centred, rowvar=False, ddof=1))
            order = np.argsort(values)[::-1]
            values, vectors = np.clip(values[order], 0, None), vectors[:, order]
            share = values / values.sum() if values.sum() > 0 else values
            ax.scatter(centred[:, 0], centred[:, 1], s=9, color=COLORS[k % len(COLORS)],
                       linewidths=0, zorder=3)
            for j, style in enumerate(("-", "--")):
                v = vectors[:, j] * 2 * math.sqrt(values[j])
                ax.plot([-v[0], v[0]], [-v[1], v[1]], color="black", ls=style, lw=1.0)
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_title(f"{g.name}\nPC1 {100 * share[0]:.1f} %, PC2 {100 * share[1]:.1f} %",
                         fontsize=7.5)
            ax.set_xlabel(f"{g.labels[0]} − mean ({g.units[0]})")
            ax.set_ylabel(f"{g.labels[1]} − mean ({g.units[1]})")
        return fig


def before_after_plot(before: Sequence[float], after: Sequence[float], *, ylabel: str,
                      paper: tuple[float, float] | None = None) -> plt.Figure:
    """An error along the validation poses before and after calibration, with the means;
    ``paper`` = (mean before, mean after) of the published study as dotted lines."""
    before = np.asarray(before, dtype=float)
    after = np.asarray(after, dtype=float)
    with plt.rc_context(RC):
        fig, ax = plt.subplots(figsize=(TEXT_WIDTH_IN, 2.7))
        series = (("before", before, COLORS[1]), ("after", after, COLORS[0]))
        for when, values, color in series:
            ax.plot(np.arange(1, len(values) + 1), values, color=color, lw=0.9, marker=".",
                    ms=2.5, label=f"{when} calibration (mean {np.nanmean(values):.4g})")
            ax.axhline(np.nanmean(values), color=color, lw=0.7, ls="--")
        for (when, _, color), published in zip(series, paper or (), strict=False):
            ax.axhline(published, color=color, lw=0.7, ls=":",
                       label=f"paper {when} ({published:g})")
        ax.set_xlabel("validation pose index")
        ax.set_ylabel(ylabel)
        ax.set_ylim(bottom=0)
        ax.set_xlim(0.5, max(len(before), len(after), 1) + 0.5)
        _legend_outside(ax)
        return fig


def distance_check_plot(d_e_um: dict[str, Sequence[float]], *, bound_um: float | None = 5.0
                        ) -> plt.Figure:
    """d_e = d_m − d_a per 1 mm step for each axis (the paper's Fig. 6)."""
    with plt.rc_context(RC):
        fig, ax = plt.subplots(figsize=(TEXT_WIDTH_IN, 2.8))
        markers = ["o", "s", "^", "D", "v"]
        for i, (axis, values) in enumerate(d_e_um.items()):
            v = np.asarray(values, dtype=float)
            ax.plot(np.arange(1, len(v) + 1), v, marker=markers[i % len(markers)], ms=3.5,
                    color=COLORS[i % len(COLORS)], label=f"{axis} axis")
        if bound_um:
            for s in (-1, 1):
                ax.axhline(s * bound_um, color="gray", ls=":", lw=0.8,
                           label=f"±{bound_um:g} µm (paper, X and Y)" if s > 0 else None)
        ax.axhline(0, color="black", lw=0.5)
        ax.set_xlabel("step (1 mm each)")
        ax.set_ylabel("d_e = d_m − d_a (µm)")
        ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
        _legend_outside(ax)
        return fig


def iso230_deviation_plot(targets: Sequence[dict], *, points: tuple | None = None,
                          axis: str | None = None) -> plt.Figure:
    """ISO 230-2 deviation plot from the per-target figures of the analysis: the mean
    unidirectional deviations x̄↑, x̄↓ (µm) with their x̄ ± 2s bands, and every approach's
    deviation when ``points`` = (target_mm, direction, deviation_um) is given."""
    t = np.array([float(d["target_mm"]) for d in targets])
    order = np.argsort(t)
    t = t[order]

    def col(key: str) -> np.ndarray:
        v = np.array([np.nan if d.get(key) is None else float(d[key]) for d in targets])
        return v[order] * 1e3  # mm -> µm

    with plt.rc_context(RC):
        fig, ax = plt.subplots(figsize=(TEXT_WIDTH_IN, 3.0))
        ys = []  # the y range is the data's (deviations far from 0 would sit in a sliver)
        if points is not None:
            pt, pd_, pv = (np.asarray(points[0], float), np.asarray(points[1]).astype(str),
                           np.asarray(points[2], float))
            ys.append(pv)
        for d, color, marker, name in (("up", COLORS[0], "^", "↑"), ("down", COLORS[1], "v", "↓")):
            if points is not None:
                sel = pd_ == d
                ax.scatter(pt[sel], pv[sel], s=10, marker=marker, color=color, alpha=0.6,
                           linewidths=0, label=f"approaches {name}")
            mean, s = col(f"mean_{d}_mm"), col(f"s_{d}_mm")
            ax.plot(t, mean, color=color, lw=1.1, marker=marker, ms=3.5, label=f"x̄{name}")
            ax.plot(t, mean + 2 * s, color=color, lw=0.6, ls="--")
            ax.plot(t, mean - 2 * s, color=color, lw=0.6, ls="--", label=f"x̄{name} ± 2s")
            ys += [mean + 2 * s, mean - 2 * s]
        ys = np.concatenate(ys)
        ys = ys[np.isfinite(ys)]
        if ys.size:
            lo, hi = float(ys.min()), float(ys.max())
            pad = 0.08 * (hi - lo) if hi > lo else max(abs(hi), 1.0) * 0.1
            ax.set_ylim(lo - pad, hi + pad)
            if lo - pad <= 0 <= hi + pad:
                ax.axhline(0, color="black", lw=0.5)
        ax.set_xlabel(f"target position P_i{f' ({axis})' if axis else ''} (mm)")
        ax.set_ylabel("positioning deviation x_ij (µm)")
        _legend_outside(ax)
        return fig
