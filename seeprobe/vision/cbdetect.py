"""Noise-robust checkerboard corner detection (Geiger et al. 2012, libcbdetect).

The detector of the five-axis paper (seed 000, §3.1):

1. **Corner likelihood** -- the grey image is correlated with corner prototypes: for each
   radius r, two templates of four kernels each (axis-aligned quadrants and diagonal
   wedges, 8 kernels per radius), cut from the Gaussian of Eq. 2 and normalised per
   quadrant. A pixel is corner-like when both kernels of one opposite pair are brighter than
   the mean of the four and both of the other pair darker (:func:`corner_likelihood`).
2. **Non-maximum suppression** of the likelihood gives integer candidates.
3. **Gradient-orientation check** -- the two dominant edge orientations around each
   candidate (histogram of gradient angles), refined from the gradient scatter; the
   candidate is scored by the correlation of its gradient magnitude with an ideal two-line
   pattern times the intensity contrast of a prototype aligned with those edges. Weak
   candidates are dropped (:func:`score_corners`).
4. **Sub-pixel refinement from the gradient condition** (Eq. 3-5): the corner c is the point
   that every edge gradient around it is orthogonal to, ``c = (sum g g^T)^-1 sum g g^T c_i``,
   iterated with a point-symmetric window centred on the estimate (which makes the fixed
   point unbiased for any point-symmetric blur and for additive noise).
5. **Board growing** -- from every seed a 3x3 grid along the edge orientations, grown
   row/column at a time while the structure energy ``E = -N + N max |c_i + c_k - 2 c_j| /
   |c_i - c_k|`` (over all collinear triples) decreases; overlapping boards keep the lower
   energy (:func:`grow_boards`). This orders the corners into a grid, never a coordinate sort.

Everything is vectorised over pixels (``cv2.filter2D``/``sepFilter2D``, ``cv2.remap`` of
all windows at once); loops run over kernels, iterations and board rows only. Large images
are detected on a pyramid level (:data:`DETECTION_SIDE_PX`) and refined at full resolution.

Pixel centres sit at integer coordinates (OpenCV's convention) throughout.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

__all__ = [
    "CheckerboardDetection",
    "contrast_scores",
    "corner_polarity",
    "corner_kernels",
    "corner_likelihood",
    "detect_checkerboard",
    "edge_run_px",
    "estimate_noise_sigma",
    "grid_neighbour_distance",
    "grow_boards",
    "line_reach_px",
    "non_maximum_suppression",
    "read_gray",
    "refine_corners_subpixel",
    "score_corners",
    "to_gray01",
]

#: Kernel radii (px, on the detection level) of the corner prototypes.
DEFAULT_RADII = (4, 8, 12)
#: Minimum Gaussian blur (px) of the image the final Eq. 5 refinement sees.
FINAL_BLUR_PX = 1.5
#: Window radius (px, detection level) of the corner polarity the grower checks: well inside
#: the smallest squares detected, wide enough to average noise.
POLARITY_RADIUS_PX = 6
#: Longest image side (px) the likelihood is computed at; larger images use a pyramid level.
DETECTION_SIDE_PX = 1024
#: Contrast (of the grid's median) at which a grown row's corner shows a corner.
MIN_CONTRAST_RATIO = 0.3


# ----------------------------------------------------------------------------------------
# image preparation
# ----------------------------------------------------------------------------------------
def to_gray01(image: np.ndarray) -> np.ndarray:
    """Grey float32 image stretched to [0, 1] between its 0.5 and 99.5 percentiles.

    Accepts grey or BGR/BGRA images of any integer or float dtype.
    """
    img = np.asarray(image)
    if img.ndim == 3:
        if img.shape[2] == 1:
            img = img[:, :, 0]
        else:
            code = cv2.COLOR_BGRA2GRAY if img.shape[2] == 4 else cv2.COLOR_BGR2GRAY
            if img.dtype not in (np.uint8, np.uint16, np.float32):
                img = img.astype(np.float32)
            img = cv2.cvtColor(img, code)
    if img.ndim != 2:
        raise ValueError(f"image must be 2-D grey or 3-channel colour, got shape {img.shape}")
    sub = img[:: max(1, img.shape[0] // 256), :: max(1, img.shape[1] // 256)]
    lo, hi = np.percentile(sub.astype(np.float32), [0.5, 99.5])
    if not np.isfinite(lo) or hi - lo <= 1e-12:
        return np.zeros(img.shape, np.float32)
    if img.dtype == np.uint8:  # one table look-up instead of four passes over the image
        lut = np.clip((np.arange(256, dtype=np.float32) - np.float32(lo)) / np.float32(hi - lo),
                      0.0, 1.0).astype(np.float32)
        return lut[img]
    img = img.astype(np.float32, copy=False)
    return np.clip((img - lo) / (hi - lo), 0.0, 1.0).astype(np.float32)


def read_gray(image: str | Path | np.ndarray) -> np.ndarray | None:
    """A grey uint8 image from a file (None when it cannot be read as one) or from a grey or
    BGR array (clipped to 0..255)."""
    if isinstance(image, (str, Path)):
        return cv2.imread(str(image), cv2.IMREAD_GRAYSCALE)
    gray = np.asarray(image)
    if gray.ndim == 3:
        gray = cv2.cvtColor(gray, cv2.COLOR_BGR2GRAY)
    return gray if gray.dtype == np.uint8 else np.clip(gray, 0, 255).astype(np.uint8)


def estimate_noise_sigma(gray01: np.ndarray) -> float:
    """Standard deviation of additive white noise (Immerkaer 1996), on the image's scale.

    The Laplacian-difference mask cancels smooth structure; the median absolute response
    (not the mean) keeps edges and corners from inflating the estimate.
    """
    mask = np.array([[1, -2, 1], [-2, 4, -2], [1, -2, 1]], np.float32)
    resp = cv2.filter2D(gray01, cv2.CV_32F, mask)[1:-1, 1:-1]
    # the median of a quarter of the responses (every other row and column) is as good an
    # estimate on a megapixel image, at a quarter of the cost
    if resp.size > 1 << 20:
        resp = resp[::2, ::2]
    # |N(0, 36 sigma^2)| has median 0.6745 * 6 sigma.
    return float(np.median(np.abs(resp)) / (0.6745 * 6.0))


def _smoothing_sigma(noise_sigma: float) -> float:
    """Gaussian pre-smoothing (px) that keeps gradients meaningful at a given noise level."""
    if noise_sigma < 0.01:
        return 0.0
    return float(min(3.0, 0.8 + 6.0 * noise_sigma))


def _blur(img: np.ndarray, sigma: float) -> np.ndarray:
    if sigma <= 0:
        return img
    return cv2.GaussianBlur(img, (0, 0), sigma)


def _gradients(img: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Central-difference gradients (per pixel) smoothed across by Sobel's [1 2 1] / 4."""
    gx = cv2.Sobel(img, cv2.CV_32F, 1, 0, ksize=3, scale=0.125)
    gy = cv2.Sobel(img, cv2.CV_32F, 0, 1, ksize=3, scale=0.125)
    return gx, gy


# ----------------------------------------------------------------------------------------
# 1. corner likelihood
# ----------------------------------------------------------------------------------------
def corner_kernels(radius: int, angle_1: float, angle_2: float) -> list[np.ndarray]:
    """The four prototype kernels ``a1, a2, b1, b2`` of one template (Eq. 2).

    The disc of radius ``radius`` is cut by two lines through its centre along the edge
    directions ``angle_1`` and ``angle_2`` (rad, image x to the right, y down); each of the
    four sectors carries the Gaussian weights ``exp(-(x^2 + y^2) / (2 sigma^2))`` of Eq. 2
    (sigma = r/2, as in libcbdetect) normalised to sum 1. ``a1``/``a2`` and ``b1``/``b2`` are
    opposite sectors, so a corner shows both ``a`` brighter and both ``b`` darker than their
    mean (or the reverse).
    ``(0, pi/2)`` gives the quadrant kernels A1..D1 of the paper, ``(pi/4, -pi/4)`` the
    diagonal kernels A2..D2.
    """
    r = int(radius)
    ys, xs = np.mgrid[-r : r + 1, -r : r + 1].astype(np.float64)
    n1 = np.array([-np.sin(angle_1), np.cos(angle_1)])
    n2 = np.array([-np.sin(angle_2), np.cos(angle_2)])
    s1 = xs * n1[0] + ys * n1[1]
    s2 = xs * n2[0] + ys * n2[1]
    inside = np.hypot(xs, ys) <= r
    sigma = 0.5 * r  # libcbdetect's width: Eq. 2's bell, sharp enough to localise
    gauss = np.exp(-(xs**2 + ys**2) / (2.0 * sigma**2)) / (2.0 * np.pi * sigma**2)
    kernels = []
    for sector in _sectors(s1, s2):
        k = np.where(sector & inside, gauss, 0.0)
        kernels.append((k / k.sum()).astype(np.float32))
    return kernels


def _sectors(s1: np.ndarray, s2: np.ndarray) -> tuple[np.ndarray, ...]:
    """The sectors ``a1, a2, b1, b2`` between two lines, from the signed distances s1, s2 to
    them (``a``: s1 and s2 of one sign; a 0.1 px gap along the lines)."""
    return ((s1 <= -0.1) & (s2 <= -0.1), (s1 >= 0.1) & (s2 >= 0.1),
            (s1 <= -0.1) & (s2 >= 0.1), (s1 >= 0.1) & (s2 <= -0.1))


def _quadrant_responses(img: np.ndarray, radius: int) -> list[np.ndarray]:
    """Responses to the axis-aligned quadrant kernels A1..D1, computed separably.

    ``G(x, y) = g(x) g(y)``: restricted to a quadrant (on the square of side 2r+1 rather
    than the disc, where the Gaussian of sigma r/2 has fallen to < 2 %) the kernel is the
    outer product of two half-Gaussians -- two 1-D passes instead of one 2-D filter. The two
    row passes are shared by the four quadrants, and each half-Gaussian is applied as the
    one-sided kernel it is (r+1 taps with its anchor at the centre tap, not 2r+1 taps of
    which r are zero): 6 passes of r+1 taps instead of 8 of 2r+1, equal to float32 rounding.
    """
    r = int(radius)
    x = np.arange(-r, r + 1, dtype=np.float64)
    g = np.exp(-(x**2) / (2.0 * (0.5 * r) ** 2))
    pos = np.where(x > 0, g, 0.0)
    neg = np.where(x < 0, g, 0.0)
    pos = (pos / pos.sum()).astype(np.float32)[r:]  # taps at x = 0..r (x = 0 is zero)
    neg = (neg / neg.sum()).astype(np.float32)[: r + 1]  # taps at x = -r..0

    def rows(k, anchor):
        return cv2.filter2D(img, cv2.CV_32F, k[None, :], anchor=(anchor, 0),
                            borderType=cv2.BORDER_REPLICATE)

    def cols(h, k, anchor):
        return cv2.filter2D(h, cv2.CV_32F, k[:, None], anchor=(0, anchor),
                            borderType=cv2.BORDER_REPLICATE)

    right, left = rows(pos, 0), rows(neg, r)
    # (a1, a2) and (b1, b2) are opposite quadrants, as in corner_kernels(r, 0, pi/2)
    return [cols(right, neg, r), cols(left, pos, 0), cols(left, neg, r), cols(right, pos, 0)]


def _filter_support(img: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """``cv2.filter2D`` with a centred kernel cut to the box of its non-zero taps (and its
    centre): a diagonal wedge fills a quarter of its square, so most taps were zeros (equal
    to float32 rounding)."""
    r_y, r_x = kernel.shape[0] // 2, kernel.shape[1] // 2
    ys, xs = np.nonzero(kernel)
    y0, y1 = min(ys.min(), r_y), max(ys.max(), r_y) + 1
    x0, x1 = min(xs.min(), r_x), max(xs.max(), r_x) + 1
    return cv2.filter2D(img, cv2.CV_32F, np.ascontiguousarray(kernel[y0:y1, x0:x1]),
                        anchor=(r_x - x0, r_y - y0), borderType=cv2.BORDER_REPLICATE)


def _template_response(img: np.ndarray, kernels: list[np.ndarray] | None = None,
                       radius: int | None = None) -> np.ndarray:
    if kernels is None:
        a1, a2, b1, b2 = _quadrant_responses(img, radius)
    else:
        a1, a2, b1, b2 = (_filter_support(img, k) for k in kernels)
    # max(case 1: a bright, b dark; case 2: the reverse), i.e.
    # max(min(min(a) - mu, mu - max(b)), min(mu - max(a), min(b) - mu)), in place on the four
    # fresh responses (the same float32 operations, without ten image-sized temporaries)
    mu = a1 + a2
    mu += b1
    mu += b2
    mu *= 0.25
    lo_a, lo_b = np.minimum(a1, a2), np.minimum(b1, b2)
    hi_a, hi_b = np.maximum(a1, a2, out=a1), np.maximum(b1, b2, out=b1)
    lo_a -= mu
    case_1 = np.minimum(lo_a, np.subtract(mu, hi_b, out=hi_b), out=lo_a)
    lo_b -= mu
    case_2 = np.minimum(np.subtract(mu, hi_a, out=hi_a), lo_b, out=hi_a)
    return np.maximum(case_1, case_2, out=case_1)


def corner_likelihood(gray01: np.ndarray, radii: tuple[int, ...] = DEFAULT_RADII) -> np.ndarray:
    """Corner likelihood of every pixel: the best prototype response over templates and radii.

    Parameters
    ----------
    gray01 : ndarray (H, W) float32
        Grey image on [0, 1].
    radii : tuple of int
        Prototype radii in pixels.

    Returns
    -------
    ndarray (H, W) float32
        Non-negative likelihood (same scale as the image contrast).
    """
    img = np.asarray(gray01, np.float32)
    out = np.zeros_like(img)
    for r in radii:
        np.maximum(out, _template_response(img, radius=r), out=out)  # A1..D1 (separable)
        np.maximum(out, _template_response(img, corner_kernels(r, np.pi / 4, -np.pi / 4)),
                   out=out)  # A2..D2
    return out


# ----------------------------------------------------------------------------------------
# 2. non-maximum suppression
# ----------------------------------------------------------------------------------------
def non_maximum_suppression(
    likelihood: np.ndarray, n: int = 3, tau: float = 0.025, margin: int = 5
) -> np.ndarray:
    """Integer (x, y) positions of the local maxima above ``tau`` in a (2n+1)^2 window.

    Maxima closer than ``margin`` px to the image border are dropped.
    """
    L = np.asarray(likelihood, np.float32)
    dil = cv2.dilate(L, np.ones((2 * n + 1, 2 * n + 1), np.uint8))
    peak = (L >= dil) & (L > tau)
    peak[:margin] = False
    peak[-margin:] = False
    peak[:, :margin] = False
    peak[:, -margin:] = False
    ys, xs = np.nonzero(peak)
    return np.stack([xs, ys], axis=1).astype(np.float64)


# ----------------------------------------------------------------------------------------
# window sampling helpers
# ----------------------------------------------------------------------------------------
def _offsets(radius: int) -> np.ndarray:
    ys, xs = np.mgrid[-radius : radius + 1, -radius : radius + 1]
    return np.stack([xs.ravel(), ys.ravel()], axis=1).astype(np.float64)


def _sample(img: np.ndarray, pts: np.ndarray, *more: np.ndarray):
    """Bilinear samples of ``img`` at ``pts`` (..., 2) (x, y); outside the image reads 0.

    With ``more`` images, a tuple of samples of each at the same points (the maps are built
    once). One channel per image: OpenCV interpolates a single float channel exactly,
    several channels on its 1/32 px table (a two-channel gx/gy remap moved corners by up to
    0.009 px).
    """
    shape = pts.shape[:-1]
    flat = pts.reshape(-1, 2)
    # cv2.remap maps have at most 32767 columns: lay the samples out in rows.
    n = flat.shape[0]
    if n == 0:
        out = tuple(np.zeros(shape, im.dtype) for im in (img, *more))
        return out if more else out[0]
    width = 4096
    rows = -(-n // width)
    maps = np.zeros((2, rows * width), np.float32)
    maps[:, :n] = flat.T  # rounded to float32 as astype does
    mx, my = maps[0].reshape(rows, width), maps[1].reshape(rows, width)
    out = tuple(cv2.remap(im, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                          borderValue=0).reshape(-1)[:n].reshape(shape) for im in (img, *more))
    return out if more else out[0]


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _per_line(value: np.ndarray | float, K: int) -> np.ndarray:
    """A setting of K corners' two edge lines as (K, 2): given as a scalar, (K,) or (K, 2).

    Examples
    --------
    >>> _per_line(np.array([1.0, 2.0]), 2).tolist()
    [[1.0, 1.0], [2.0, 2.0]]
    """
    v = np.asarray(value, np.float64)
    return np.broadcast_to(v.reshape(-1, 1) if v.ndim == 1 else v, (K, 2))


# ----------------------------------------------------------------------------------------
# 3. gradient-orientation check and scoring
# ----------------------------------------------------------------------------------------
def _edge_orientations(gx_w: np.ndarray, gy_w: np.ndarray, bins: int = 32):
    """Two dominant edge directions per window from the magnitude-weighted angle histogram.

    Returns unit edge directions (K, 2) twice and a validity mask.
    """
    K = gx_w.shape[0]
    mag = np.hypot(gx_w, gy_w)
    ang = np.mod(np.arctan2(gy_w, gx_w), np.pi)  # gradient (normal) angle in [0, pi)
    b = np.minimum((ang / np.pi * bins).astype(np.int64), bins - 1)
    flat = (np.arange(K)[:, None] * bins + b).ravel()
    hist = np.bincount(flat, weights=mag.ravel(), minlength=K * bins).reshape(K, bins)
    # circular smoothing (the mean-shift of libcbdetect, as a fixed kernel)
    sm = 0.4 * hist + 0.2 * (np.roll(hist, 1, 1) + np.roll(hist, -1, 1)) \
        + 0.1 * (np.roll(hist, 2, 1) + np.roll(hist, -2, 1))
    is_peak = (sm >= np.roll(sm, 1, 1)) & (sm > np.roll(sm, -1, 1))
    peaks = np.where(is_peak, sm, -1.0)
    order = np.argsort(-peaks, axis=1)
    i1, i2 = order[:, 0], order[:, 1]
    rows = np.arange(K)
    valid = (peaks[rows, i2] > 0.0) & (peaks[rows, i2] > 0.1 * peaks[rows, i1])

    def refine(idx):
        # sub-bin peak: circular weighted mean over the peak and its neighbours
        offs = np.array([-1, 0, 1])
        cols = (idx[:, None] + offs[None]) % bins
        w = sm[rows[:, None], cols]
        centre = (idx[:, None] + offs[None] + 0.5) * np.pi / bins
        c = np.sum(w * np.cos(2 * centre), 1)
        s = np.sum(w * np.sin(2 * centre), 1)
        return 0.5 * np.arctan2(s, c)

    n1, n2 = refine(i1), refine(i2)
    sep = np.abs(np.angle(np.exp(2j * (n1 - n2)))) / 2  # in [0, pi/2]
    valid &= sep > 0.3
    # edge direction = normal + 90 deg
    e1 = np.stack([-np.sin(n1), np.cos(n1)], 1)
    e2 = np.stack([-np.sin(n2), np.cos(n2)], 1)
    return e1, e2, valid


def _scatter_direction(gx_w, gy_w, sel) -> np.ndarray:
    """Edge direction = eigenvector of the smallest eigenvalue of the selected gradient scatter."""
    w = sel.astype(np.float64)
    A = np.empty((gx_w.shape[0], 2, 2))
    A[:, 0, 0] = np.sum(w * gx_w * gx_w, 1)
    A[:, 0, 1] = A[:, 1, 0] = np.sum(w * gx_w * gy_w, 1)
    A[:, 1, 1] = np.sum(w * gy_w * gy_w, 1)
    A += 1e-12 * np.eye(2)
    _, vecs = np.linalg.eigh(A)
    return vecs[:, :, 0]


def _refine_candidates(
    gx: np.ndarray, gy: np.ndarray, points: np.ndarray, radius: int = 10
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """libcbdetect's corner refinement: edge directions, then a gradient-condition step.

    Only pixels lying on one of the two edges (within 3 px of the line and with the gradient
    normal to it) enter Eq. 5, which is what makes the step robust to clutter and noise.
    Returns refined points, v1, v2 and a validity mask.
    """
    offs = _offsets(radius)
    pts = points[:, None, :] + offs[None]
    gx_w, gy_w = _sample(gx, pts, gy)
    v1, v2, valid = _edge_orientations(gx_w, gy_w)
    mag = np.hypot(gx_w, gy_w)
    # "strong" = well above the window's typical magnitude (the edges carry ~1/5 of the
    # pixels, so half the mean sits near a tenth of the edge gradient, libcbdetect's cut)
    strong = mag > 0.5 * np.maximum(mag.mean(axis=1, keepdims=True), 1e-9)
    ox, oy = gx_w / np.maximum(mag, 1e-12), gy_w / np.maximum(mag, 1e-12)
    for _ in range(2):
        on1 = strong & (np.abs(ox * v1[:, :1] + oy * v1[:, 1:]) < 0.25)
        on2 = strong & (np.abs(ox * v2[:, :1] + oy * v2[:, 1:]) < 0.25)
        v1 = _scatter_direction(gx_w, gy_w, on1)
        v2 = _scatter_direction(gx_w, gy_w, on2)
    d1 = np.abs(offs[None, :, 0] * -v1[:, 1:] + offs[None, :, 1] * v1[:, :1])
    d2 = np.abs(offs[None, :, 0] * -v2[:, 1:] + offs[None, :, 1] * v2[:, :1])
    on1 = strong & (np.abs(ox * v1[:, :1] + oy * v1[:, 1:]) < 0.25) & (d1 < 3)
    on2 = strong & (np.abs(ox * v2[:, :1] + oy * v2[:, 1:]) < 0.25) & (d2 < 3)
    sel = (on1 | on2) & (np.abs(offs).sum(1) > 0)[None]
    new, ok = _gradient_condition(gx_w, gy_w, points, offs[None], sel.astype(np.float32))
    moved = np.linalg.norm(new - points, axis=1)
    valid &= ok & (moved < 4.0)
    sep = np.abs(np.sum(v1 * v2, 1))
    valid &= sep < np.cos(0.3)
    return np.where(valid[:, None], new, points), v1, v2, valid


def _gradient_condition(gx_w, gy_w, centre, offs, w) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 5: ``c = (sum w g g^T)^-1 sum w g g^T c_i`` for every window at once.

    With ``c_i = centre + o_i`` this is ``centre + A^-1 sum w g (g . o_i)``: the offsets
    ``offs`` (K, P, 2) or (P, 2) stay small, which keeps float32 sums exact enough.
    """
    gxw, gyw = w * gx_w, w * gy_w
    gxx = np.sum(gxw * gx_w, 1)
    gxy = np.sum(gxw * gy_w, 1)
    gyy = np.sum(gyw * gy_w, 1)
    q = gx_w * offs[..., 0] + gy_w * offs[..., 1]
    bx = np.sum(gxw * q, 1, dtype=np.float64)
    by = np.sum(gyw * q, 1, dtype=np.float64)
    gxx, gxy, gyy = (np.asarray(a, np.float64) for a in (gxx, gxy, gyy))
    det = gxx * gyy - gxy**2
    trace = gxx + gyy
    ok = det > 1e-6 * np.maximum(trace, 1e-30) ** 2
    det = np.where(ok, det, 1.0)
    dx = (gyy * bx - gxy * by) / det
    dy = (-gxy * bx + gxx * by) / det
    return np.asarray(centre, np.float64) + np.stack([dx, dy], 1), ok


def _sector_means(img_w, s1, s2, dist, r):
    """Gaussian-weighted means ``a1, a2, b1, b2`` of the four sectors of windows (K, P) split
    by the lines with signed distances s1, s2 (``a``: s1 and s2 of one sign)."""
    gauss = np.exp(-(dist**2) / (2.0 * (r / 2.0) ** 2)) * (dist <= r)
    sums = []
    for sector in _sectors(s1, s2):
        wk = sector * gauss
        sums.append(np.sum(wk * img_w, 1) / np.maximum(wk.sum(1), 1e-12))
    return sums


def _intensity_score(img_w, s1, s2, dist, r):
    """Prototype contrast of windows (K, P) split by the lines with signed distances s1, s2."""
    a1, a2, b1, b2 = _sector_means(img_w, s1, s2, dist, r)
    mu = 0.25 * (a1 + a2 + b1 + b2)
    s_1 = np.minimum(np.minimum(a1, a2) - mu, mu - np.maximum(b1, b2))
    s_2 = np.minimum(mu - np.maximum(a1, a2), np.minimum(b1, b2) - mu)
    return np.maximum(np.maximum(s_1, s_2), 0.0)


def _window_geometry(points, v1, v2, r):
    offs = _offsets(r)
    n1 = np.stack([-v1[:, 1], v1[:, 0]], 1)
    n2 = np.stack([-v2[:, 1], v2[:, 0]], 1)
    ox, oy = offs[None, :, 0], offs[None, :, 1]
    s1 = ox * n1[:, :1] + oy * n1[:, 1:]
    s2 = ox * n2[:, :1] + oy * n2[:, 1:]
    dist = np.hypot(ox, oy)
    return points[:, None, :] + offs[None], s1, s2, dist


def contrast_scores(gray01, points, v1, v2, radius) -> np.ndarray:
    """Intensity part of the corner score alone (contrast of an aligned prototype)."""
    pts, s1, s2, dist = _window_geometry(points, v1, v2, int(radius))
    return _intensity_score(_sample(gray01, pts), s1, s2, dist, int(radius))


def corner_polarity(gray01, points, v1, v2, radius) -> np.ndarray:
    """Which pair of opposite sectors is the brighter (K,): positive when the sectors between
    ``+v1`` and ``+v2`` (and between ``-v1`` and ``-v2``) are, by half their mean difference.

    With directions taken consistently over a grid (``v1`` along the rows, ``v2`` along the
    columns, both pointing the same way at every node) the sign alternates like the
    squares: neighbouring corners of a checkerboard have opposite polarity, corners two
    apart (a grid that skipped a missing row) the same.

    Examples
    --------
    >>> img = np.zeros((40, 40), np.float32)
    >>> img[:20, :20] = img[20:, 20:] = 1.0  # bright top-left and bottom-right
    >>> v1, v2 = np.array([[1.0, 0.0]]), np.array([[0.0, 1.0]])
    >>> round(float(corner_polarity(img, np.array([[19.5, 19.5]]), v1, v2, 8)[0]), 2)
    1.0
    """
    pts, s1, s2, dist = _window_geometry(points, v1, v2, int(radius))
    a1, a2, b1, b2 = _sector_means(_sample(gray01, pts), s1, s2, dist, int(radius))
    return 0.5 * (b1 + b2 - a1 - a2)  # b: offsets along v1 and v2 of one sign


def score_corners(
    gray01: np.ndarray,
    gx: np.ndarray,
    gy: np.ndarray,
    points: np.ndarray,
    v1: np.ndarray,
    v2: np.ndarray,
    radii: tuple[int, ...] = DEFAULT_RADII,
) -> np.ndarray:
    """libcbdetect's corner score: gradient-pattern correlation x intensity contrast.

    The gradient score is the correlation of the gradient magnitude with an ideal pattern
    (+1 within 1 px of the two edge lines, -1 elsewhere); the intensity score is the
    prototype response of a template aligned with ``v1``/``v2``. The best radius counts.
    """
    K = len(points)
    best = np.zeros(K)
    if K == 0:
        return best
    mag_img = np.hypot(gx, gy)
    for r in radii:
        pts, s1, s2, dist = _window_geometry(points, v1, v2, r)
        img_w, mag_w = _sample(gray01, pts, mag_img)
        pattern = np.where((np.abs(s1) <= 1) | (np.abs(s2) <= 1), 1.0, -1.0)
        zf = (pattern - pattern.mean(1, keepdims=True)) / np.maximum(
            pattern.std(1, keepdims=True, ddof=1), 1e-12)
        zw = (mag_w - mag_w.mean(1, keepdims=True)) / np.maximum(
            mag_w.std(1, keepdims=True, ddof=1), 1e-12)
        score_grad = np.maximum(np.sum(zf * zw, 1) / (pts.shape[1] - 1), 0.0)
        best = np.maximum(best, score_grad * _intensity_score(img_w, s1, s2, dist, r))
    return best


# ----------------------------------------------------------------------------------------
# 4. sub-pixel refinement (Eq. 3-5), full resolution
# ----------------------------------------------------------------------------------------
def refine_corners_subpixel(
    gx: np.ndarray,
    gy: np.ndarray,
    points: np.ndarray,
    half_window_px: np.ndarray | float,
    directions: tuple[np.ndarray, np.ndarray],
    band_px: np.ndarray | float | None = None,
    iterations: int = 12,
    tol_px: float = 1e-3,
) -> tuple[np.ndarray, np.ndarray]:
    """Iterate the gradient condition of Eq. 5 in windows centred on each estimate.

    Parameters
    ----------
    gx, gy : ndarray (H, W)
        Image gradients.
    points : ndarray (K, 2)
        Initial (x, y) estimates.
    half_window_px : float, ndarray (K,) or (K, 2)
        Window half-size; the weights are a Gaussian of sigma ``half_window/2`` truncated to the
        disc. Keep it below the distance to the neighbouring corners. (K, 2) gives each edge
        line its own reach (column j: ``directions[j]``).
    directions : (ndarray (K, 2), ndarray (K, 2))
        The two edge directions: only gradients within ``band_px`` of the two lines through
        the current estimate count (the edges of the corner), which cuts the noise of the
        flat squares. Both the window and the band are point-symmetric about the estimate,
        so the fixed point is unbiased for point-symmetric blur and additive noise.
    band_px : float, ndarray (K,) or (K, 2), optional
        Half-width of the edge bands (default: a quarter of the window, at least 2 px); (K, 2)
        per edge line, like ``half_window_px``.
    iterations, tol_px : int, float
        Stop after this many steps or when no corner moves more than ``tol_px``.

    Returns
    -------
    points : ndarray (K, 2)
    ok : ndarray (K,) bool
        False where Eq. 5 was singular or the corner wandered off by more than a window.
    """
    pts0 = np.asarray(points, np.float64).copy()
    K = len(pts0)
    if K == 0:
        return pts0, np.zeros(0, bool)
    hw_lines = _per_line(half_window_px, K)
    hw = hw_lines.max(axis=1)
    W = int(np.ceil(hw.max()))
    # sample only the two edge bands, in line coordinates (s along, d across): the set
    # {c + s e + d n} is point-symmetric about c, and 2-3x smaller than the whole disc
    band = np.maximum(2.0, 0.25 * hw_lines) if band_px is None else _per_line(band_px, K)
    B = int(np.ceil(band.max()))
    sd = np.stack(np.meshgrid(np.arange(-W, W + 1), np.arange(-B, B + 1), indexing="ij"),
                  -1).reshape(-1, 2).astype(np.float64)
    parts, weights = [], []
    r = np.hypot(sd[:, 0], sd[:, 1])[None]
    for j, e in enumerate(directions):
        e = _unit(np.asarray(e, np.float64))
        n = np.stack([-e[:, 1], e[:, 0]], 1)
        h, b = hw_lines[:, j:j + 1], band[:, j:j + 1]
        inside = (r <= h) & (np.abs(sd[None, :, 1]) <= b)
        cols = inside.any(0)  # offsets no corner's window reaches are never sampled
        sd_j, r_j, inside = sd[cols], r[:, cols], inside[:, cols]
        parts.append(sd_j[None, :, :1] * e[:, None, :] + sd_j[None, :, 1:] * n[:, None, :])
        w = np.zeros(inside.shape)  # the Gaussian where the window and band reach, else 0
        w[inside] = np.exp((-(r_j**2) / (2.0 * (h / 2.0) ** 2))[inside])
        weights.append(w)
    offs = np.concatenate(parts, 1)
    weight = np.concatenate(weights, 1)
    offs, weight = offs.astype(np.float32), weight.astype(np.float32)
    pts = pts0.copy()
    ok = np.ones(K, bool)
    active = np.ones(K, bool)
    for _ in range(iterations):
        idx = np.nonzero(active)[0]
        if len(idx) == 0:
            break
        if len(idx) == K:
            o_i, w_i = offs, weight
        else:
            o_i, w_i = offs[idx], weight[idx]
        win = pts[idx, None, :] + o_i
        gx_w, gy_w = _sample(gx, win, gy)
        new, good = _gradient_condition(gx_w, gy_w, pts[idx], o_i, w_i)
        step = np.linalg.norm(new - pts[idx], axis=1)
        ok[idx[~good]] = False
        upd = idx[good]
        pts[upd] = new[good]
        active[:] = False
        active[idx[good & (step > tol_px)]] = True
    ok &= np.linalg.norm(pts - pts0, axis=1) <= hw
    return pts, ok


# ----------------------------------------------------------------------------------------
# 5. board growing by structure energy
# ----------------------------------------------------------------------------------------
def _energy(P: np.ndarray) -> float:
    """Structure energy ``-N + N max_triples |a + c - 2b| / |a - c|`` of a grid (R, C, 2)
    (libcbdetect's chessboardEnergy)."""
    n = P.shape[0] * P.shape[1]
    e = 0.0
    for Q in (P, P.transpose(1, 0, 2)):
        if Q.shape[1] >= 3:
            a, b, c = Q[:, :-2], Q[:, 1:-1], Q[:, 2:]
            num = np.linalg.norm(a + c - 2 * b, axis=-1)
            den = np.maximum(np.linalg.norm(a - c, axis=-1), 1e-9)
            e = max(e, float(np.max(num / den)))
    return -n + n * e


def _directional_neighbour(p, idx, v, used):
    d = p - p[idx]
    along = d @ v
    perp = np.linalg.norm(d - along[:, None] * v[None], axis=1)
    cost = np.where((along > 0) & ~used, along + 5.0 * perp, np.inf)
    j = int(np.argmin(cost))
    return j, float(cost[j])


def _init_board(p, v1, v2, seed) -> np.ndarray | None:
    """3x3 grid around ``seed`` along its edge directions, or None if not homogeneous."""
    used = np.zeros(len(p), bool)
    grid = np.full((3, 3), -1)
    grid[1, 1] = seed
    used[seed] = True
    d1, d2 = [], []
    for (r, c), (fr, fc), v, dl in (
        ((1, 2), (1, 1), v1[seed], d1), ((1, 0), (1, 1), -v1[seed], d1),
        ((2, 1), (1, 1), v2[seed], d2), ((0, 1), (1, 1), -v2[seed], d2),
        ((0, 0), (1, 0), -v2[seed], d2), ((2, 0), (1, 0), v2[seed], d2),
        ((0, 2), (1, 2), -v2[seed], d2), ((2, 2), (1, 2), v2[seed], d2),
    ):
        j, dist = _directional_neighbour(p, grid[fr, fc], v, used)
        if not np.isfinite(dist):
            return None
        grid[r, c] = j
        used[j] = True
        dl.append(dist)
    d1, d2 = np.array(d1), np.array(d2)
    if d1.std() / d1.mean() > 0.3 or d2.std() / d2.mean() > 0.3:
        return None
    return grid


def _predict(p1, p2, p3):
    """Next corner beyond p3 from the spacing and bending of p1, p2, p3 (libcbdetect).

    It reaches 0.75 of the way, as libcbdetect's does (a short guess, then the nearest
    candidate is taken); 1 would predict the corner itself.
    """
    v1, v2 = p2 - p1, p3 - p2
    a1, a2 = np.arctan2(v1[:, 1], v1[:, 0]), np.arctan2(v2[:, 1], v2[:, 0])
    a3 = 2 * a2 - a1
    s1, s2 = np.linalg.norm(v1, axis=1), np.linalg.norm(v2, axis=1)
    s3 = 2 * s2 - s1
    return p3 + 0.75 * np.stack([s3 * np.cos(a3), s3 * np.sin(a3)], 1)


def _grow_right(grid, p, used):
    pred = _predict(p[grid[:, -3]], p[grid[:, -2]], p[grid[:, -1]])
    cand = np.nonzero(~used)[0]
    if len(cand) < len(pred):
        return None
    D = np.linalg.norm(p[cand][:, None, :] - pred[None], axis=2)
    col = np.full(len(pred), -1)
    for _ in range(len(pred)):
        i, k = np.unravel_index(np.argmin(D), D.shape)
        col[k] = cand[i]
        D[i, :] = np.inf
        D[:, k] = np.inf
    return np.concatenate([grid, col[:, None]], 1)


def _grow(grid, p, used, side):
    """Grid grown by one column/row on ``side`` (0 right, 1 bottom, 2 left, 3 top)."""
    out = _grow_right(_side_view(grid, side), p, used)
    return None if out is None else _side_unview(out, side)


def _axis_differences(P: np.ndarray, axis: int) -> np.ndarray:
    """Differences of a grid (R, C, 2) along ``axis``: central inside, one-sided at the ends
    (the direction of ``np.gradient``, without its overhead on the grower's small grids)."""
    Q = np.moveaxis(P, axis, 0)
    if Q.shape[0] < 2:
        return np.zeros_like(P)
    d = np.empty_like(Q)
    d[0], d[-1] = Q[1] - Q[0], Q[-1] - Q[-2]
    d[1:-1] = Q[2:] - Q[:-2]
    return np.moveaxis(d, 0, axis)


def _grid_polarity(grid: np.ndarray, p: np.ndarray, v1: np.ndarray, v2: np.ndarray,
                   polarity: np.ndarray) -> np.ndarray:
    """Polarity (R, C) of the nodes of an index grid in the grid's own frame.

    ``polarity`` was measured with each corner's own edge directions, whose signs are
    arbitrary: flipping one of them swaps the two pairs of sectors, so the sign is carried
    over to the grid's row and column directions by the signs of their alignment.
    """
    P = p[grid]
    e_col, e_row = _axis_differences(P, 1), _axis_differences(P, 0)
    a, b = v1[grid], v2[grid]
    a_col, a_row = np.sum(a * e_col, -1), np.sum(a * e_row, -1)
    b_col, b_row = np.sum(b * e_col, -1), np.sum(b * e_row, -1)
    along_rows = np.abs(a_col) >= np.abs(a_row)  # v1 along the rows, v2 along the columns
    sign = np.where(along_rows, np.sign(a_col) * np.sign(b_row), np.sign(a_row) * np.sign(b_col))
    return polarity[grid] * sign


def _alternates(pol: np.ndarray) -> bool:
    """Whether the polarities (R, C) of a grid alternate like a checkerboard's squares.

    Examples
    --------
    >>> _alternates(np.array([[1.0, -1.0, 1.0], [-1.0, 1.0, -1.0]]))
    True
    >>> _alternates(np.array([[1.0, 1.0, -1.0], [-1.0, -1.0, 1.0]]))  # a skipped column
    False
    """
    R, C = pol.shape
    s = np.sign(pol) * (-1.0) ** np.add.outer(np.arange(R), np.arange(C))
    return bool(np.all(s == s.flat[0]) and s.flat[0] != 0)


def grow_boards(
    points: np.ndarray, v1: np.ndarray, v2: np.ndarray, min_corners: int = 12,
    polarity: np.ndarray | None = None,
) -> list[np.ndarray]:
    """Checkerboards as grids of corner indices, grown by structure-energy minimisation.

    Parameters
    ----------
    points : ndarray (K, 2)
        Corner positions.
    v1, v2 : ndarray (K, 2)
        Edge directions of each corner.
    min_corners : int
        Smallest board kept (libcbdetect keeps boards with energy < -10).
    polarity : ndarray (K,), optional
        :func:`corner_polarity` of each corner with its own ``v1``, ``v2``. When given, a grid
        (the seed's 3x3 and every row grown) must alternate in polarity like the squares:
        where a corner is missing, the nearest candidate along the line is the corner two
        on, and libcbdetect's energy accepts the double step (a webcam view at sigma 120
        grew rows 0, 1, 2, 4, 6 of its board; another every other column).

    Returns
    -------
    list of ndarray (R, C) int
        Index grids into ``points``, lowest energy first; rows follow ``v2`` of the seed,
        columns ``v1`` (an arbitrary labelling -- resolve it against the board).
    """
    p = np.asarray(points, np.float64)
    K = len(p)
    boards: list[tuple[float, np.ndarray]] = []
    if K < 9:
        return []

    def alternates(grid, side=None):
        # a grown grid alternates when its new line does against the line before it
        if polarity is None:
            return True
        if side is not None:
            grid = _side_view(grid, side)[:, -2:]
        return _alternates(_grid_polarity(grid, p, v1, v2, polarity))
    in_board = np.zeros(K, bool)
    # seeds by descending distinctness: central corners of a board come first
    for seed in range(K):
        if in_board[seed]:
            continue
        grid = _init_board(p, v1, v2, seed)
        if grid is None or (energy := _energy(p[grid])) > 0 or not alternates(grid):
            continue
        while True:
            used = np.zeros(K, bool)
            used[grid.ravel()] = True
            best = (energy, None)
            for side in range(4):
                prop = _grow(grid, p, used, side)
                if prop is None:
                    continue
                e = _energy(p[prop])
                if e < best[0] and alternates(prop, side):  # the cheaper test first
                    best = (e, prop)
            if best[1] is None:
                break
            energy, grid = best
        if energy >= -min_corners + 2:  # -N + N*E < -(min-2)
            continue
        members = set(grid.ravel().tolist())
        overlapping = [i for i, (_, g) in enumerate(boards) if members & set(g.ravel().tolist())]
        if not overlapping:
            boards.append((energy, grid))
            in_board[grid.ravel()] = True
        elif all(boards[i][0] > energy for i in overlapping):
            for i in sorted(overlapping, reverse=True):
                del boards[i]
            boards.append((energy, grid))
            in_board[grid.ravel()] = True
    boards.sort(key=lambda b: b[0])
    return [g for _, g in boards]


# ----------------------------------------------------------------------------------------
# the whole detector
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class CheckerboardDetection:
    """Result of :func:`detect_checkerboard`.

    Attributes
    ----------
    ok : bool
        A board of the requested size was found.
    corners_px : ndarray (R, C, 2) or None
        Sub-pixel corners in grid order (rows x columns, x/y in full-resolution pixels).
        The labelling is the grower's; for a board spec with ``rows x cols`` corners
        ``R, C`` equal ``rows, cols`` (transposed if needed).
    error : str or None
        Why no board was returned.
    n_candidates : int
        Corner candidates that passed the score check.
    boards_found : list of tuple
        Sizes (R, C) of all grids grown.
    """

    ok: bool
    corners_px: np.ndarray | None
    error: str | None
    n_candidates: int = 0
    boards_found: list = field(default_factory=list)


def _unique_points(points: np.ndarray, min_dist: float) -> np.ndarray:
    """Indices of points kept greedily in order, dropping any within ``min_dist`` of a kept one."""
    from scipy.spatial import cKDTree

    if len(points) == 0:
        return np.zeros(0, np.int64)
    tree = cKDTree(points)
    dropped = np.zeros(len(points), bool)
    kept = []
    for i in range(len(points)):
        if dropped[i]:
            continue
        kept.append(i)
        dropped[tree.query_ball_point(points[i], min_dist)] = True
    return np.asarray(kept, np.int64)


def detect_checkerboard(image: np.ndarray, pattern_size: tuple[int, int]) -> CheckerboardDetection:
    """Find a checkerboard and its sub-pixel inner corners.

    Parameters
    ----------
    image : ndarray
        Grey or BGR image, any dtype.
    pattern_size : (cols, rows)
        Inner corners of the board sought.

    The prototypes have the radii :data:`DEFAULT_RADII` on a detection level whose longest
    side is at most :data:`DETECTION_SIDE_PX`; the thresholds are libcbdetect's on the
    [0, 1] image (likelihood 0.025, score 0.01).

    Returns
    -------
    CheckerboardDetection
        ``ok=False`` with a reason when no board (or not the whole board) is found.
    """
    full = to_gray01(image)
    if full.shape[0] < 16 or full.shape[1] < 16:
        return CheckerboardDetection(False, None, f"image too small ({full.shape[1]}x{full.shape[0]} px)")
    if float(full.std()) < 1e-3:
        return CheckerboardDetection(False, None, "blank image (no contrast)")
    scale = min(1.0, DETECTION_SIDE_PX / max(full.shape))
    small = full if scale == 1.0 else cv2.resize(full, None, fx=scale, fy=scale,
                                                 interpolation=cv2.INTER_AREA)
    noise = estimate_noise_sigma(small)
    small_s = _blur(small, _smoothing_sigma(noise))
    L = corner_likelihood(small_s)
    cand = non_maximum_suppression(L, margin=max(DEFAULT_RADII) + 1)
    # the board's corners are among the strongest peaks: refining all clutter costs time only
    cols, rows = pattern_size
    n_keep = max(400, 6 * cols * rows)
    if len(cand) > n_keep:
        strength = L[cand[:, 1].astype(int), cand[:, 0].astype(int)]
        cand = cand[np.argsort(-strength)[:n_keep]]
    if len(cand) == 0:
        return CheckerboardDetection(False, None, "no board: no corner-like points")
    gx, gy = _gradients(small_s)
    # a likelihood peak can sit a few px off the corner: three rounds, each on the candidates
    # that every round so far kept (a dropped one stays dropped; each is refined on its own)
    pts = cand
    for _ in range(3):
        pts, v1, v2, ok = _refine_candidates(gx, gy, pts)
        pts, v1, v2 = pts[ok], v1[ok], v2[ok]
    score = score_corners(small_s, gx, gy, pts, v1, v2)
    keep = np.nonzero(score > 0.01)[0]
    # strongest first (seeds, and the survivor when refinement merged two candidates)
    keep = keep[np.argsort(-score[keep])]
    keep = keep[_unique_points(pts[keep], min_dist=2.0)]
    pts, v1, v2 = pts[keep], v1[keep], v2[keep]
    n_cand = len(pts)
    boards = grow_boards(pts, v1, v2, polarity=corner_polarity(small_s, pts, v1, v2,
                                                               POLARITY_RADIUS_PX))
    sizes = [tuple(int(s) for s in b.shape) for b in boards]
    if not boards:
        return CheckerboardDetection(False, None, f"no board: {n_cand} corners but no grid",
                                     n_cand, sizes)
    grid = None
    for b in boards:
        if b.shape == (rows, cols):
            grid = b
            break
        if b.shape == (cols, rows):
            grid = b.T
            break
    if grid is None:
        grid_pts, reached = _complete_board(boards, pts, pattern_size, gx, gy, small_s)
        if grid_pts is None:
            biggest = max(boards, key=lambda b: b.size)
            what = "partial board" if biggest.size < cols * rows else "board of another size"
            grew = ("" if reached is None or reached.shape[:2] == biggest.shape
                    else f" (completed to {reached.shape[1]}x{reached.shape[0]})")
            return CheckerboardDetection(
                False, None,
                f"{what}: found a {biggest.shape[1]}x{biggest.shape[0]} grid{grew}, "
                f"expected {cols}x{rows} inner corners",
                n_cand, sizes)
    else:
        grid_pts = pts[grid]
    # to full resolution, then Eq. 3-5 with a window fitted to the local grid spacing
    P = (grid_pts + 0.5) / scale - 0.5
    # the detection level is the full image when scale is 1: its noise is already known
    noise_full = noise if scale == 1.0 else estimate_noise_sigma(full)
    corners, ok = _refine_grid(full, P, noise_full)
    if not np.all(ok):
        return CheckerboardDetection(
            False, None, f"sub-pixel refinement failed at {int((~ok).sum())} corners",
            n_cand, sizes)
    return CheckerboardDetection(True, corners, None, n_cand, sizes)


def _fits(shape: tuple[int, int], pattern: tuple[int, int]) -> bool:
    (r, c), (cols, rows) = shape, pattern
    return (r <= rows and c <= cols) or (r <= cols and c <= rows)


def _complete_board(boards, pts, pattern_size, gx, gy, img):
    """Grow a partial grid to the expected size by searching at predicted corners.

    The grower stops at the first hole: under heavy noise a few corners (2-7 of 49 on the
    webcam views at sigma 120 + shadow) never become candidates, and the nearest candidate
    to a hole's prediction belongs to another row. Here each new row or column is predicted
    from the grid itself, every predicted corner takes the free candidate next to it or is
    looked for by Eq. 5, and the row is accepted by what it shows as a whole
    (:func:`_new_line_on_board`) and only if the structure energy decreases -- the growing
    rule of libcbdetect. The three largest fitting grids are tried in turn.

    Returns the completed grid (rows, cols, 2) or None, and the largest grid (R, C, 2) it
    reached (None when no grid fits the pattern).
    """
    fitting = sorted((b for b in boards if _fits(b.shape, pattern_size)), key=lambda b: -b.size)
    reached = None
    for b in fitting[:3]:
        P = _complete_grid(pts[b], pts, pattern_size, gx, gy, img)
        if P.shape[:2] == pattern_size[::-1]:
            return P, P
        if reached is None or P.size > reached.size:
            reached = P
    return None, reached


def _extrapolate_line(Q: np.ndarray, n_fit: int = 4) -> np.ndarray:
    """The column beyond the last one of a grid Q (R, C, 2): a homography fitted to its last
    ``n_fit`` columns (the perspective of the board, noise averaged over 4R corners;
    extrapolating each row from its own last three corners triples their noise).

    Examples
    --------
    >>> Q = np.stack(np.meshgrid(10.0 * np.arange(3), 10.0 * np.arange(3)), -1)
    >>> _extrapolate_line(Q).round(6).tolist()
    [[30.0, 0.0], [30.0, 10.0], [30.0, 20.0]]
    """
    R, C = Q.shape[:2]
    k = min(C, n_fit)
    if R >= 2 and k >= 2:
        ij = np.stack(np.meshgrid(np.arange(C - k, C), np.arange(R)), -1).astype(np.float64)
        H, _ = cv2.findHomography(ij.reshape(-1, 2), Q[:, C - k:].reshape(-1, 2), 0)
        if H is not None and np.all(np.isfinite(H)):
            nxt = np.stack([np.full(R, float(C)), np.arange(R, dtype=np.float64)], 1)
            return cv2.perspectiveTransform(nxt[None], H)[0].astype(np.float64)
    return 2 * Q[:, -1] - Q[:, -2]


def _new_line_on_board(contrast, polarity, polarity_last, snapped, ref):
    """Whether a grown row belongs to the board, and which of its corners show a corner.

    A corner is **supported** when it is a candidate or shows a corner's contrast (at least
    :data:`MIN_CONTRAST_RATIO` of the grid's median ``ref``) *and* its polarity is the opposite
    of its neighbour's in the last row (checkerboard corners alternate; a T-junction at the
    board's border or a corner two rows on does not). The row is the board's when at least
    60 % of its corners are supported and its median contrast is at least half the grid's:
    past the board's border the contrast is ~0 everywhere (no X-junction), inside it noise
    drowns some corners but not most.

    Examples
    --------
    >>> c = np.array([0.9, 0.0, 0.7, 0.8, 0.0]); pol = np.array([1.0, -1, 1, -1, 1])
    >>> _new_line_on_board(c, pol, -pol, np.zeros(5, bool), 1.0)[0]
    True
    >>> _new_line_on_board(c, pol, pol, np.zeros(5, bool), 1.0)[0]  # no flip: 2 on
    False
    """
    flipped = np.sign(polarity) == -np.sign(polarity_last)
    supported = flipped & (snapped | (contrast >= MIN_CONTRAST_RATIO * ref))
    on_board = bool(supported.sum() >= max(2, int(np.ceil(0.6 * len(contrast))))
                    and np.median(contrast) >= 0.5 * ref)
    return on_board, supported


def _complete_grid(P, pts, pattern_size, gx, gy, img):
    """One partial grid P (R, C, 2) grown row/column at a time towards ``pattern_size``
    (cols, rows): the grid (rows, cols, 2) when complete, else where growing stopped."""
    cols, rows = pattern_size
    h, w = img.shape
    while True:
        R, C = P.shape[:2]
        if (R, C) == (rows, cols):
            return P
        if (R, C) == (cols, rows):
            return P.transpose(1, 0, 2)
        e_col, e_row, spacing = _grid_directions(P)
        r_c = int(np.clip(0.4 * np.median(spacing), 3, 15))
        ref = np.median(contrast_scores(img, P.reshape(-1, 2), _unit(e_col.reshape(-1, 2)),
                                        _unit(e_row.reshape(-1, 2)), r_c))
        # candidates not in the grid yet
        d_grid = np.linalg.norm(pts[:, None] - P.reshape(1, -1, 2), axis=2).min(1)
        free = pts[d_grid > 1.0]
        best = (_energy(P), None)
        for side in range(4):
            new_shape = (R, C + 1) if side in (0, 2) else (R + 1, C)
            if not _fits(new_shape, pattern_size):
                continue
            Q = _side_view(P, side)
            pred = _extrapolate_line(Q)
            along = pred - Q[:, -1]
            across = np.gradient(pred, axis=0)
            step = np.linalg.norm(along, axis=1)
            margin = r_c + 2
            if np.any((pred < margin) | (pred > np.array([w, h]) - 1 - margin)):
                continue
            found, snapped = pred.copy(), np.zeros(len(pred), bool)
            if len(free):
                D = np.linalg.norm(free[:, None] - pred[None], axis=2)
                j = D.argmin(0)
                near = D[j, np.arange(len(pred))] < 0.3 * step
                # a candidate serves one prediction only (the nearer)
                for k in np.nonzero(near)[0]:
                    if np.any(near & (j == j[k]) & (D[j[k]] < D[j[k], k])):
                        near[k] = False
                found[near], snapped = free[j[near]], near
            look = np.nonzero(~snapped)[0]
            if len(look):
                got, ok = refine_corners_subpixel(
                    gx, gy, pred[look], np.clip(0.45 * step[look], 3, 40),
                    directions=(along[look], across[look]))
                ok &= np.linalg.norm(got - pred[look], axis=1) < 0.35 * step[look]
                found[look[ok]] = got[ok]
            ua, uc = _unit(along), _unit(across)
            contrast = contrast_scores(img, found, ua, uc, r_c)
            on_board, supported = _new_line_on_board(
                contrast, corner_polarity(img, found, ua, uc, r_c),
                corner_polarity(img, Q[:, -1], ua, uc, r_c), snapped, ref)
            if not on_board:
                continue
            # a corner drowned in noise stays at its prediction (the full-resolution Eq. 5
            # and the pose's RMS check judge it again). No straightening of the others
            # towards their row: at sigma 120 the grid's own corners are 1-3 px off, and
            # pulling a found corner onto their extrapolation threw it 9-19 px off the board
            # within two rows
            found[~supported] = pred[~supported]
            grown = _side_unview(np.concatenate([Q, found[:, None, :]], 1), side)
            e = _energy(grown)
            if e < best[0]:
                best = (e, grown)
        if best[1] is None:
            return P
        P = best[1]


def _side_view(P, side):
    """View of a grid P (R, C, ...) -- of points (R, C, 2) or of indices (R, C) -- in which
    ``side`` (0 right, 1 bottom, 2 left, 3 top) is the last column."""
    return {0: P, 1: P.swapaxes(0, 1), 2: P[:, ::-1], 3: P.swapaxes(0, 1)[:, ::-1]}[side]


def _side_unview(Q, side):
    """Inverse of :func:`_side_view`."""
    return {0: Q, 1: Q.swapaxes(0, 1), 2: Q[:, ::-1], 3: Q[:, ::-1].swapaxes(0, 1)}[side]


def _grid_directions(P: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Row/column directions and nearest-neighbour spacing at every node of a grid (R, C, 2)."""
    e_col = np.gradient(P, axis=1)  # along a row (increasing column index)
    e_row = np.gradient(P, axis=0)
    spacing = np.minimum(np.linalg.norm(e_col, axis=-1), np.linalg.norm(e_row, axis=-1))
    return e_col, e_row, spacing


def grid_neighbour_distance(P: np.ndarray, axis: int) -> np.ndarray:
    """Distance (R, C) from every node of a grid (R, C, 2) to its nearer neighbour along
    ``axis`` (inf where the axis has one node).

    Examples
    --------
    >>> P = np.stack(np.meshgrid([0.0, 10.0, 30.0], [0.0, 5.0]), -1)
    >>> grid_neighbour_distance(P, 1).tolist()
    [[10.0, 10.0, 20.0], [10.0, 10.0, 20.0]]
    """
    d = np.linalg.norm(np.diff(P, axis=axis), axis=-1)
    before = [(0, 0), (0, 0)]
    before[axis] = (1, 0)
    after = [(0, 0), (0, 0)]
    after[axis] = (0, 1)
    return np.minimum(np.pad(d, before, constant_values=np.inf),
                      np.pad(d, after, constant_values=np.inf))


def edge_run_px(img: np.ndarray, corners: np.ndarray, outward: np.ndarray, across: np.ndarray,
                spacing_px: np.ndarray, across_px: np.ndarray) -> np.ndarray:
    """Length (px) of the edge that leaves each corner along ``outward``, up to ``spacing_px``.

    The contrast across the line ``c + s u`` (the mean of ``I(c + s u + d v) - I(c + s u - d v)``
    with ``v`` the other edge line's direction and ``d`` = 0.15..0.35 of ``across_px``, the
    spacing along it: the samples stay inside the two squares the edge separates however
    sheared the grid), averaged over ~0.15 spacing along the line, is followed outward from
    the corner: the edge ends where it falls below half its median over 0.1..0.3 spacing.
    A border corner has no neighbour off the board, so this is the only measure of how far
    its outer squares reach; printed boards often cut them short.

    Parameters
    ----------
    img : ndarray (H, W)
        Smoothed grey image.
    corners, outward, across : ndarray (K, 2)
        Corner positions, the edge direction pointing off the board and the other edge
        line's direction (any lengths).
    spacing_px, across_px : ndarray (K,)
        Grid spacing along and across the line (the inner neighbours' distances).

    Returns
    -------
    ndarray (K,)
        Edge length, ``spacing_px`` where the edge runs at least that far.

    Examples
    --------
    >>> img = np.zeros((60, 60), np.float32)
    >>> img[30:, 30:45] = 1.0  # an edge along y = 30 from x = 30 to x = 45
    >>> float(edge_run_px(img, np.array([[30.0, 30.0]]), np.array([[1.0, 0.0]]),
    ...                   np.array([[0.0, 1.0]]), np.array([25.0]), np.array([25.0]))[0])
    15.0
    """
    c = np.asarray(corners, np.float64)
    u = _unit(np.asarray(outward, np.float64))
    v = _unit(np.asarray(across, np.float64))
    sp = np.asarray(spacing_px, np.float64)
    step = 0.5
    s = np.arange(step, max(1.0, float(sp.max())) + step, step)  # (S,)
    d = np.asarray(across_px, np.float64)[:, None] * np.array([0.15, 0.25, 0.35])[None]  # (K, D)
    on = c[:, None, None, :] + s[None, :, None, None] * u[:, None, None, :]
    off = d[:, None, :, None] * v[:, None, None, :]
    prof = (_sample(img, on + off) - _sample(img, on - off)).mean(axis=2)  # (K, S)
    # the edge's contrast: median over 0.1..0.3 of a spacing (clear of the corner's blur and
    # of any cut an outer square plausibly has); robust to noise, unlike the peak
    near = (s[None] >= 0.1 * sp[:, None]) & (s[None] <= 0.3 * sp[:, None])
    near[:, 0] |= ~near.any(1)
    ref = np.array([np.median(row[m]) for row, m in zip(prof, near, strict=True)])
    p = prof * np.sign(ref)[:, None]
    # centred running mean over ~0.15 spacing (at least 2 px): a noise dip is not an end,
    # and a step end crosses half the contrast where it is
    n_win = max(4, int(round(0.15 * float(np.median(sp)) / step)))
    kernel = np.ones(n_win) / n_win
    p = np.stack([np.convolve(np.pad(row, (n_win // 2, n_win - 1 - n_win // 2), mode="edge"),
                              kernel, mode="valid") for row in p])
    # the edge ends where its contrast falls below half after having risen above it (near
    # the corner it builds up over the blur, from a start a px or two off more slowly)
    above = p >= 0.5 * np.abs(ref)[:, None]
    ended = ~above & (np.cumsum(above, axis=1) > 0) & (s[None] <= sp[:, None])
    first = np.where(ended.any(1), ended.argmax(1), -1)
    run = np.where(first >= 0, s[np.maximum(first, 0)], sp)
    return np.where(np.abs(ref) > 0, run, sp)


def _neighbour_reach(P: np.ndarray) -> np.ndarray:
    """Nearer neighbour's distance (R, C, 2) of every node of a grid (R, C, 2) along its two
    edge lines (column 0: along the rows, 1: along the columns); a line with one node takes
    the other line's."""
    along = np.stack([grid_neighbour_distance(P, 1), grid_neighbour_distance(P, 0)], -1)
    return np.where(np.isfinite(along), along, along[..., ::-1])


def line_reach_px(img: np.ndarray, P: np.ndarray) -> np.ndarray:
    """How far (px) each corner of a grid (R, C, 2) sees its two edge lines run clear (R*C, 2).

    Column 0: the line along the rows, column 1: along the columns. Inside the board that is
    the nearer neighbour along the line (its corner's edges cross the line there); at the
    board's border, where one side has no neighbour, also the length of the edge that leaves
    the board (:func:`edge_run_px`).
    """
    e_col, e_row, _ = _grid_directions(P)
    along = _neighbour_reach(P)
    for line, axis, other in ((0, 1, e_row), (1, 0, e_col)):
        if P.shape[axis] < 2:
            continue
        for end, inner in ((0, 1), (-1, -2)):
            edge = np.take(P, end, axis=axis)  # (n, 2) corners on that border
            out = edge - np.take(P, inner, axis=axis)
            sp = np.take(along[..., line], end, axis=axis)
            across = np.take(along[..., 1 - line], end, axis=axis)
            run = edge_run_px(img, edge, out, np.take(other, end, axis=axis), sp, across)
            idx = [slice(None), slice(None), line]
            idx[axis] = end
            along[tuple(idx)] = np.minimum(sp, run)
    return along.reshape(-1, 2)


def _blurred_gradients_near(full: np.ndarray, P: np.ndarray, sigma: float,
                            reach: np.ndarray):
    """The blurred image and its gradients, computed only around a grid (R, C, 2) whose
    nodes' :func:`_neighbour_reach` is ``reach``.

    Everything the final refinement samples lies within two windows (<= 40 px each) of a
    corner or, for the border's edge runs, within 1.35 spacings of one; outside a box with
    that margin (plus the blur's and Sobel's reach) the arrays stay zero. Inside it the
    values are those of the whole image (the filters are local), so the corners are the same
    -- at a third of the cost when the board fills a third of the image.
    """
    h, w = full.shape
    spacing = float(np.max(reach[np.isfinite(reach)], initial=0.0))
    margin = max(2 * 40 + 12, 1.5 * spacing) + 4 * sigma + 4
    lo = np.floor(P.reshape(-1, 2).min(0) - margin).astype(int)
    hi = np.ceil(P.reshape(-1, 2).max(0) + margin).astype(int) + 1
    x0, y0 = max(int(lo[0]), 0), max(int(lo[1]), 0)
    x1, y1 = min(int(hi[0]), w), min(int(hi[1]), h)
    if (x1 - x0) * (y1 - y0) > 0.8 * w * h:
        img = _blur(full, sigma)
        return (img, *_gradients(img))
    out = [np.zeros_like(full, np.float32) for _ in range(3)]
    crop = _blur(np.ascontiguousarray(full[y0:y1, x0:x1]), sigma)
    out[0][y0:y1, x0:x1] = crop
    out[1][y0:y1, x0:x1], out[2][y0:y1, x0:x1] = _gradients(crop)
    return tuple(out)


def _refine_grid(full: np.ndarray, P: np.ndarray, noise: float) -> tuple[np.ndarray, np.ndarray]:
    R, C, _ = P.shape
    # at least 1 px: Eq. 5 weights g g^T, which is biased by a few 0.01 px on sharp,
    # sampled edges; a light blur keeps the point symmetry and removes most of it
    sigma = max(FINAL_BLUR_PX, _smoothing_sigma(noise))
    along = _neighbour_reach(P).reshape(-1, 2)
    img, gx, gy = _blurred_gradients_near(full, P, sigma, along)
    e_col, e_row, _ = _grid_directions(P)
    directions = (e_col.reshape(-1, 2), e_row.reshape(-1, 2))

    def refine(start, reach, idx=slice(None)):
        # each edge line reaches 0.6 of the way to the next feature along it: the
        # neighbouring corner, whose edges cross the line (on a board foreshortened 2:1 one
        # window for both lines starved the long line or let the short one reach the next
        # corner's edges, 0.07 -> 0.04 px on 21 px squares, benchmarks/detector_real_like.py),
        # or, at the border, the end of the outer square, whose boundary edge runs across the
        # line and pulls the corner off the board (OpenCV's left*.jpg: outer columns cut to
        # half a square, 0.75-1.3 px outward). A band stays within 0.4 of the other line's
        # reach (cornerSubPix's window rule): the edge parallel to a line nearest to it is
        # where the outer square is cut, across the other line (21 px squares cut to half:
        # 0.17 -> 0.06 px; inside the board no change)
        hw = np.clip(0.6 * reach, 3.0, 40.0)
        band = np.minimum(np.clip(0.2 * hw, 2.0, 6.0) + 1.5 * sigma,
                          np.maximum(0.4 * reach[:, ::-1], 2.0))
        return refine_corners_subpixel(gx, gy, start, hw, band_px=band,
                                       directions=(directions[0][idx], directions[1][idx]))

    corners, ok = refine(P.reshape(-1, 2), along)
    # how far the border corners' edges run is measured from the refined corners (a start a
    # few px off, as the completion path can give, would measure the wrong edge) and only
    # corners whose edges end short are refined again
    reach = line_reach_px(img, corners.reshape(R, C, 2))
    short = np.nonzero(np.any(reach < along - 0.5, axis=1))[0]
    if len(short):
        again, ok_again = refine(corners[short], reach[short], short)
        corners[short] = again
        ok[short] &= ok_again
    return corners.reshape(R, C, 2), ok
