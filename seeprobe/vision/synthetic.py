"""Synthetic camera: planar textured layers seen through a distorted pinhole camera.

The renderer works by inverse mapping, vectorised over all (super)samples: every sample
position of the image is undistorted once to a ray (cached per camera), each ray is
intersected with each layer's plane, and the texture is looked up bilinearly
(``cv2.remap``) at the hit point. Samples are box-averaged down to pixels (anti-aliasing);
then come the shadow field, the thin-lens depth-of-field blur, a Gaussian blur and
Gaussian sensor noise. Geometry is exact: a texture feature at plane point ``p`` appears
at ``camera.project(p, layer.T_cam_plane)`` (``cv2.projectPoints``), to the texture
resolution.

Conventions
-----------
- Pixel centres are at integer coordinates (OpenCV); pixel ``u`` covers ``[u-0.5, u+0.5]``.
- A :class:`Texture` lies in its plane's z = 0: texel ``(row r, col c)`` covers plane
  ``x in origin_x + [c, c+1] * mm_per_texel``, ``y in origin_y + [r, r+1] * mm_per_texel``
  (rows run along +y). Outside its extent a layer is transparent.
- Layers are painted in list order (painter's algorithm: list them back to front).
- Texture values are reflectances in [0, 1] (0 black ink, 1 white paper); the image maps
  them to grey levels ``black_level .. white_level``.

Typical use::

    cam = CameraModel.from_focal(1500, (1920, 1080))
    tex = checkerboard_texture(parse_board("checkerboard:7x7:25"), margin_mm=20)
    img = render(cam, [PlanarLayer(tex, T_cam_board)], RenderEffects(noise_sigma=2),
                 rng=np.random.default_rng(1))
"""

from __future__ import annotations

import weakref
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from functools import lru_cache

import cv2
import numpy as np
from scipy.interpolate import RectBivariateSpline
from scipy.spatial.transform import Rotation

from seeprobe.vision.boards import CharucoSpec, CheckerboardSpec, aruco_dictionary, centred_pose
from seeprobe.vision.camera_model import CameraModel

__all__ = ["Texture", "PlanarLayer", "RenderEffects", "Canvas", "SyntheticCamera",
           "synthetic_camera", "render", "checkerboard_texture", "charuco_texture",
           "aruco_marker_texture", "uniform_texture", "translate", "look_at", "sheet_layers",
           "robot_layers", "overhead_camera_pose", "webcam_response", "spread_board_poses"]


# -- scene description --------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Texture:
    """A planar texture: reflectance image plus its placement in its plane (mm).

    Parameters
    ----------
    image : ndarray, shape (H, W)
        Reflectance in [0, 1] (float) or 0..255 (uint8, scaled on construction).
    mm_per_texel : float
        Side of one texel in mm.
    origin_mm : tuple of float
        Plane coordinates (x, y) of the outer corner of texel (0, 0).
    """

    image: np.ndarray
    mm_per_texel: float
    origin_mm: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        img = np.asarray(self.image)
        if img.ndim != 2 or min(img.shape) < 1:
            raise ValueError(f"texture image must be 2-D, got shape {img.shape}")
        img = img.astype(np.float32) / 255.0 if img.dtype == np.uint8 else img.astype(np.float32)
        img = np.ascontiguousarray(img)
        img.setflags(write=False)
        object.__setattr__(self, "image", img)
        if not self.mm_per_texel > 0:
            raise ValueError("mm_per_texel must be positive")
        object.__setattr__(self, "origin_mm", (float(self.origin_mm[0]), float(self.origin_mm[1])))

    @property
    def size_mm(self) -> tuple[float, float]:
        """Extent (width along x, height along y) in mm."""
        h, w = self.image.shape
        return (w * self.mm_per_texel, h * self.mm_per_texel)

    def corners_mm(self) -> np.ndarray:
        """The four corners of the extent in plane coordinates, shape (4, 3)."""
        x0, y0 = self.origin_mm
        w, h = self.size_mm
        return np.array([[x0, y0, 0], [x0 + w, y0, 0], [x0 + w, y0 + h, 0], [x0, y0 + h, 0]],
                        dtype=np.float64)


@dataclass(frozen=True, eq=False)
class PlanarLayer:
    """A texture placed in 3-D: ``T_cam_plane`` is the plane frame's pose in the camera frame."""

    texture: Texture
    T_cam_plane: np.ndarray
    name: str = ""

    def __post_init__(self) -> None:
        T = np.asarray(self.T_cam_plane, dtype=np.float64)
        if T.shape != (4, 4):
            raise ValueError(f"T_cam_plane must be 4x4, got shape {T.shape}")
        object.__setattr__(self, "T_cam_plane", T)


@dataclass(frozen=True)
class RenderEffects:
    """Image effects, applied after the geometric rendering.

    Parameters
    ----------
    supersample : int
        Samples per pixel along each axis (anti-aliasing by box averaging).
    noise_sigma : float
        Gaussian sensor noise, grey levels (0..255 scale).
    blur_sigma_px : float
        Gaussian blur of the whole image (optics, motion), pixels.
    shadow_strength : float
        Depth of a smooth multiplicative shadow field, 0 (none) .. <1.
    shadow_scale_px : float
        Typical size of the shadow's light/dark patches, pixels.
    focus_distance_mm : float or None
        Thin-lens focus distance (along the optical axis); None disables depth of field.
    aperture_mm : float
        Entrance-pupil diameter: the DOF strength. The blur circle diameter is
        ``aperture_mm * fx * |1/z - 1/focus_distance_mm|`` pixels (Gaussian sigma = 1/4 of it).
    black_level, white_level : float
        Grey levels of reflectance 0 and 1.
    background : float
        Reflectance where no layer is hit.
    quantize : bool
        Return uint8 (rounded, clipped) if True, else float32 grey levels.
    """

    supersample: int = 2
    noise_sigma: float = 0.0
    blur_sigma_px: float = 0.0
    shadow_strength: float = 0.0
    shadow_scale_px: float = 400.0
    focus_distance_mm: float | None = None
    aperture_mm: float = 0.0
    black_level: float = 20.0
    white_level: float = 235.0
    background: float = 0.35
    quantize: bool = True

    def __post_init__(self) -> None:
        if int(self.supersample) < 1:
            raise ValueError("supersample must be >= 1")
        if self.noise_sigma < 0 or self.blur_sigma_px < 0 or self.aperture_mm < 0:
            raise ValueError("noise_sigma, blur_sigma_px and aperture_mm must be >= 0")
        if not 0 <= self.shadow_strength < 1:
            raise ValueError("shadow_strength must be in [0, 1)")

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(eq=False)
class Canvas:
    """Supersampled reflectance and depth (z along the optical axis, mm; inf = background)."""

    reflectance: np.ndarray
    depth_mm: np.ndarray

    def copy(self) -> Canvas:
        return Canvas(self.reflectance.copy(), self.depth_mm.copy())


# -- pose helpers -------------------------------------------------------------------------


def translate(T: np.ndarray, offset_mm: Sequence[float]) -> np.ndarray:
    """``T @ Trans(offset)``: the frame ``T`` moved by ``offset_mm`` along its own axes."""
    out = np.array(T, dtype=np.float64)
    out[:3, 3] = out[:3, :3] @ np.asarray(offset_mm, dtype=np.float64) + out[:3, 3]
    return out


def look_at(eye_mm: Sequence[float], target_mm: Sequence[float],
            up: Sequence[float] = (0, 1, 0)) -> np.ndarray:
    """``T_cam_world`` of a camera at ``eye_mm`` looking at ``target_mm`` (world frame).

    The image's "up" (camera -y) is as close as possible to the world direction ``up``.
    """
    eye, target = np.asarray(eye_mm, float), np.asarray(target_mm, float)
    z = target - eye
    z /= np.linalg.norm(z)
    y = -np.asarray(up, float)
    y = y - z * (y @ z)
    if np.linalg.norm(y) < 1e-9:
        raise ValueError("look_at: 'up' is parallel to the viewing direction")
    y /= np.linalg.norm(y)
    x = np.cross(y, z)
    R_world_cam = np.column_stack([x, y, z])
    T = np.eye(4)
    T[:3, :3] = R_world_cam.T
    T[:3, 3] = -R_world_cam.T @ eye
    return T


# -- renderer -----------------------------------------------------------------------------


def _ray_grid(camera: CameraModel, supersample: int) -> tuple[np.ndarray, np.ndarray]:
    """Normalised coordinates (x/z, y/z) of every sample position, float32 (H*s, W*s).

    Samples sit on a regular s x s grid per pixel (not jittered: layer boundaries and
    texture edges are ramps at least one sample wide, see ``SyntheticCamera.paint``, so the
    regular grid does not quantise edge positions).

    Exact undistortion on a coarse grid (every 8 px), then a bicubic spline: errors far
    below 1e-3 px.
    """
    w, h = camera.image_size
    s = supersample
    us = (np.arange(w * s) + 0.5) / s - 0.5
    vs = (np.arange(h * s) + 0.5) / s - 0.5
    if not camera.has_distortion:
        xn, yn = np.meshgrid((us - camera.cx) / camera.fx, (vs - camera.cy) / camera.fy)
        return xn.astype(np.float32), yn.astype(np.float32)
    step = 8.0
    cu = np.linspace(-1.0, w, int(np.ceil((w + 1) / step)) + 1)
    cv = np.linspace(-1.0, h, int(np.ceil((h + 1) / step)) + 1)
    gu, gv = np.meshgrid(cu, cv)
    norm = camera.undistort_points(np.column_stack([gu.ravel(), gv.ravel()]))
    xn, yn = (RectBivariateSpline(cv, cu, norm[:, k].reshape(gv.shape), kx=3, ky=3)(vs, us)
              .astype(np.float32) for k in (0, 1))
    return xn, yn


def _roi(camera: CameraModel, layer: PlanarLayer, s: int) -> tuple[int, int, int, int] | None:
    """Sample-grid bounding box (r0, r1, c0, c1) of the layer's extent; None if unseen."""
    w, h = camera.image_size
    corners = layer.texture.corners_mm()
    t = np.linspace(0, 1, 17)[:, None]
    edge = np.vstack([corners[i] + t * (corners[(i + 1) % 4] - corners[i]) for i in range(4)])
    T = layer.T_cam_plane
    z = (T[:3, :3] @ edge.T).T[:, 2] + T[2, 3]
    if np.any(z <= 1e-6):
        if np.all(z <= 1e-6):
            return None
        return (0, h * s, 0, w * s)  # plane crosses the camera plane: render everywhere
    px = camera.project(edge, T)
    # Distortion may bend edges outward between the sampled points, and the boundary ramp
    # reaches half a texel out: a margin of a few pixels plus a texel.
    texel_px = layer.texture.mm_per_texel * camera.fx / max(float(z.min()), 1e-6)
    margin = 3 + min(texel_px, 50.0)
    u0, v0 = np.floor(px.min(axis=0) - margin)
    u1, v1 = np.ceil(px.max(axis=0) + margin)
    c0, c1 = int(max(u0 + 0.5, 0) * s), int(min(u1 + 0.5, w) * s)
    r0, r1 = int(max(v0 + 0.5, 0) * s), int(min(v1 + 0.5, h) * s)
    if c1 <= c0 or r1 <= r0:
        return None
    return (r0, r1, c0, c1)


class SyntheticCamera:
    """A camera model ready to render: caches the undistorted ray of every sample.

    Parameters
    ----------
    camera : CameraModel
        Intrinsics; ``image_size`` is required.
    supersample : int
        Samples per pixel along each axis.
    """

    def __init__(self, camera: CameraModel, supersample: int = 2) -> None:
        if camera.image_size is None:
            raise ValueError("the synthetic camera needs the camera's image_size")
        self.camera = camera
        self.supersample = int(supersample)
        self._xn, self._yn = _ray_grid(camera, self.supersample)

    @property
    def shape(self) -> tuple[int, int]:
        """Output image shape (h, w)."""
        w, h = self.camera.image_size
        return (h, w)

    def blank_canvas(self, background: float = 0.35) -> Canvas:
        h, w = self.shape
        s = self.supersample
        return Canvas(np.full((h * s, w * s), background, np.float32),
                      np.full((h * s, w * s), np.inf, np.float32))

    def paint(self, layers: Sequence[PlanarLayer], canvas: Canvas) -> Canvas:
        """Paint ``layers`` (back to front) onto ``canvas`` in place and return it.

        Point samples of a step edge would quantise its position to the sample grid, so
        every edge is made a smooth ramp wider than a sample: a layer's boundary fades in
        (smoothstep) over ``max(1 texel, 1.5 samples)`` centred on the boundary, and the
        texture is Gaussian-prefiltered by ``max(0.5 texel, 1 sample)`` (a mip level) and
        looked up bicubically.
        Both ramps are symmetric about the true edge, so box-averaging the samples keeps
        edges where ``cv2.projectPoints`` puts them (to ~0.005 px), at the price of a slight
        blur (sigma ~0.5 px) that any real lens also has.
        """
        for layer in layers:
            roi = _roi(self.camera, layer, self.supersample)
            if roi is None:
                continue
            r0, r1, c0, c1 = roi
            xn, yn = self._xn[r0:r1, c0:c1], self._yn[r0:r1, c0:c1]
            T = layer.T_cam_plane
            R, t = T[:3, :3].astype(np.float32), T[:3, 3].astype(np.float32)
            n = R[:, 2]
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                lam = np.float32(n @ t) / (n[0] * xn + n[1] * yn + n[2])
                # Plane coordinates of the hit point X = lam * (xn, yn, 1): R^T (X - t).
                a = lam * (R[0, 0] * xn + R[1, 0] * yn + R[2, 0]) - np.float32(R[:, 0] @ t)
                b = lam * (R[0, 1] * xn + R[1, 1] * yn + R[2, 1]) - np.float32(R[:, 1] @ t)
            tex = layer.texture
            x0, y0 = tex.origin_mm
            inv = np.float32(1.0 / tex.mm_per_texel)
            col = (a - np.float32(x0)) * inv - np.float32(0.5)
            row = (b - np.float32(y0)) * inv - np.float32(0.5)
            ok = (lam > 0) & np.isfinite(col) & np.isfinite(row)
            col = np.where(ok, col, np.float32(-1e6))
            row = np.where(ok, row, np.float32(-1e6))
            per_sample = _texels_per_sample(col, row)
            ramp = np.float32(max(1.0, 1.5 * per_sample))
            th, tw = tex.image.shape
            half = np.float32(0.5)
            # Distance inside the extent (texels) to the nearest boundary along each axis.
            dx = np.minimum(col + half, np.float32(tw) - half - col)
            dy = np.minimum(row + half, np.float32(th) - half - row)
            inv_ramp = np.float32(1.0) / ramp
            alpha = _smoothstep(dx * inv_ramp + half)
            alpha *= _smoothstep(dy * inv_ramp + half)
            if not alpha.any():
                continue
            image = _prefiltered(tex, per_sample)
            value = cv2.remap(image, col, row, cv2.INTER_CUBIC, borderMode=cv2.BORDER_REPLICATE)
            target = canvas.reflectance[r0:r1, c0:c1]
            target += alpha * (value - target)
            np.copyto(canvas.depth_mm[r0:r1, c0:c1], lam, where=alpha > 0.5)
        return canvas

    def finish(self, canvas: Canvas, effects: RenderEffects,
               rng: np.random.Generator | None = None) -> np.ndarray:
        """Downsample the canvas to pixels and apply shadow, DOF, blur, noise."""
        h, w = self.shape
        s = self.supersample
        refl = canvas.reflectance
        if s > 1:
            refl = cv2.resize(refl, (w, h), interpolation=cv2.INTER_AREA)
        needs_rng = effects.noise_sigma > 0 or effects.shadow_strength > 0
        if needs_rng and rng is None:
            raise ValueError("noise or shadow needs a seeded numpy.random.Generator (rng)")
        grey = np.float32(effects.black_level) + np.float32(
            effects.white_level - effects.black_level) * refl
        if effects.shadow_strength > 0:
            grey *= _shadow_field((h, w), effects.shadow_strength, effects.shadow_scale_px, rng)
        if effects.focus_distance_mm is not None and effects.aperture_mm > 0:
            depth = canvas.depth_mm
            if s > 1:  # the nearest surface in each pixel sets its blur
                depth = depth.reshape(h, s, w, s).min(axis=(1, 3))
            grey = _depth_of_field(grey, depth, self.camera.fx, effects.focus_distance_mm,
                                   effects.aperture_mm)
        if effects.blur_sigma_px > 0:
            grey = cv2.GaussianBlur(grey, (0, 0), effects.blur_sigma_px,
                                    borderType=cv2.BORDER_REPLICATE)
        if effects.noise_sigma > 0:
            grey += rng.standard_normal((h, w), dtype=np.float32) * np.float32(effects.noise_sigma)
        if not effects.quantize:
            return grey
        return np.clip(np.rint(grey), 0, 255).astype(np.uint8)

    def render(self, layers: Sequence[PlanarLayer], effects: RenderEffects | None = None,
               rng: np.random.Generator | None = None, base: Canvas | None = None) -> np.ndarray:
        """Render ``layers`` (over a copy of ``base``, e.g. a cached static scene)."""
        effects = effects or RenderEffects(supersample=self.supersample)
        canvas = base.copy() if base is not None else self.blank_canvas(effects.background)
        return self.finish(self.paint(layers, canvas), effects, rng)


def _smoothstep(x: np.ndarray) -> np.ndarray:
    """3x^2 - 2x^3 on [0, 1]: a ramp symmetric about 0.5 with no kinks at its ends (point
    samples of a kinked linear ramp would still carry a phase-dependent bias)."""
    x = np.clip(x, 0, 1, out=x)
    return x * x * (np.float32(3) - np.float32(2) * x)


def _texels_per_sample(col: np.ndarray, row: np.ndarray) -> float:
    """Texture texels spanned by one sample step near the middle of the region (largest
    of the four partial derivatives; 0 if unknown)."""
    h, w = col.shape
    if h < 3 or w < 3:
        return 0.0
    r, c = h // 2, w // 2
    d = [col[r, c + 1] - col[r, c], col[r + 1, c] - col[r, c],
         row[r, c + 1] - row[r, c], row[r + 1, c] - row[r, c]]
    d = np.abs(np.asarray(d, dtype=np.float64))
    d = d[np.isfinite(d) & (d < 1e5)]
    return float(d.max()) if d.size else 0.0


_MIP_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _prefiltered(tex: Texture, texels_per_sample: float) -> np.ndarray:
    """The texture Gaussian-prefiltered so that its edges are smooth and span more than one
    sample: sigma = max(0.5 texel, 1 sample). Interpolated lookup alone gives kinked ramps
    about one texel wide, whose point samples carry a phase-dependent edge bias of up to
    ~0.05 px; with the prefilter and bicubic lookup it stays below ~0.005 px."""
    sigma = round(max(0.5, texels_per_sample), 1)
    levels = _MIP_CACHE.setdefault(tex, {})
    if sigma not in levels:
        if len(levels) > 4:
            levels.clear()
        levels[sigma] = cv2.GaussianBlur(tex.image, (0, 0), sigma, borderType=cv2.BORDER_REPLICATE)
    return levels[sigma]

def _shadow_field(shape: tuple[int, int], strength: float, scale_px: float,
                  rng: np.random.Generator) -> np.ndarray:
    """Smooth multiplicative field in [1 - strength, 1]."""
    h, w = shape
    gh, gw = max(2, int(np.ceil(h / scale_px)) + 1), max(2, int(np.ceil(w / scale_px)) + 1)
    coarse = rng.random((gh, gw)).astype(np.float32)
    field_ = cv2.resize(coarse, (w, h), interpolation=cv2.INTER_CUBIC)
    return 1.0 - np.float32(strength) * np.clip(field_, 0.0, 1.0)


def _depth_of_field(grey: np.ndarray, depth_mm: np.ndarray, fx: float, focus_mm: float,
                    aperture_mm: float) -> np.ndarray:
    """Thin-lens blur: Gaussian sigma = blur-circle diameter / 4, varying per pixel.

    The image is blurred at a ladder of sigmas and each pixel interpolates linearly between
    the two rungs that bracket its own sigma (vectorised; exact at the rungs).
    """
    with np.errstate(divide="ignore"):
        coc_px = aperture_mm * fx * np.abs(1.0 / depth_mm - 1.0 / focus_mm)
    sigma = np.minimum(coc_px / 4.0, 25.0).astype(np.float32)
    sigma[~np.isfinite(depth_mm)] = 0.0  # the uniform background (no layer hit): no blur
    top = float(sigma.max())
    if top < 0.05:
        return grey
    step = 0.5
    rungs = np.arange(0.0, top + step, step)
    out = np.zeros_like(grey)
    pos = sigma / step
    for k, sig in enumerate(rungs):
        weight = np.clip(1.0 - np.abs(pos - k), 0.0, 1.0)
        if not weight.any():
            continue
        img = grey if sig == 0 else cv2.GaussianBlur(grey, (0, 0), sig,
                                                     borderType=cv2.BORDER_REPLICATE)
        out += weight * img
    return out


@lru_cache(maxsize=8)
def _cached_camera(key: tuple, supersample: int) -> SyntheticCamera:
    K, d, size = key
    camera = CameraModel(np.array(K).reshape(3, 3), np.array(d), size)
    return SyntheticCamera(camera, supersample)


def synthetic_camera(camera: CameraModel, supersample: int = 2) -> SyntheticCamera:
    """A (cached) :class:`SyntheticCamera` for these intrinsics and supersampling."""
    key = (tuple(camera.camera_matrix.ravel()), tuple(camera.dist_coeffs), camera.image_size)
    return _cached_camera(key, int(supersample))


def render(camera: CameraModel, layers: Sequence[PlanarLayer],
           effects: RenderEffects | None = None,
           rng: np.random.Generator | None = None) -> np.ndarray:
    """Render planar ``layers`` (back to front) through ``camera``; uint8 grey (h, w).

    ``rng`` is required when the effects include noise or a shadow field.
    """
    effects = effects or RenderEffects()
    return synthetic_camera(camera, effects.supersample).render(layers, effects, rng)


# -- texture builders ---------------------------------------------------------------------


def checkerboard_texture(board: CheckerboardSpec, margin_mm: float | None = None,
                         texels_per_square: int = 32,
                         outer_squares: tuple[float, float] = (1.0, 1.0)) -> Texture:
    """Checkerboard in the target frame (inner corner (i, j) at (i, j) * pitch), white margin.

    The square touching inner corner (0, 0) from below-left is black. ``margin_mm`` (default
    one pitch) is rounded to whole texels. ``outer_squares`` (along x, along y) is the
    fraction of a square the outermost columns / rows keep: printed boards are often cut
    short there (OpenCV's sample views left*.jpg: the outer columns are about half a square).
    """
    p = board.pitch_mm
    n = int(texels_per_square)
    texel = p / n
    margin = p if margin_mm is None else float(margin_mm)
    m = int(round(margin / texel))
    sx, sy = board.squares
    r = np.arange(sy * n) // n
    c = np.arange(sx * n) // n
    squares = ((r[:, None] + c[None, :]) % 2).astype(np.float32)  # 0 = black at (0, 0)
    cut_x, cut_y = (int(round((1.0 - f) * n)) for f in outer_squares)
    if cut_x:
        squares[:, :cut_x] = squares[:, -cut_x:] = 1.0
    if cut_y:
        squares[:cut_y] = squares[-cut_y:] = 1.0
    img = np.pad(squares, m, constant_values=1.0)
    return Texture(img, texel, (-p - m * texel, -p - m * texel))


def charuco_texture(board: CharucoSpec, margin_mm: float | None = None,
                    texels_per_square: int = 48) -> Texture:
    """ChArUco board in the target frame of :class:`CharucoSpec` (corner id k at
    ``object_points()[k]``), white margin (default one square)."""
    sq = board.square_mm
    n = int(texels_per_square)
    texel = sq / n
    cv_board = board.cv_board()
    img = cv_board.generateImage((board.squares_x * n, board.squares_y * n), marginSize=0,
                                 borderBits=1)
    margin = sq if margin_mm is None else float(margin_mm)
    m = int(round(margin / texel))
    img = np.pad(img.astype(np.float32) / 255.0, m, constant_values=1.0)
    # OpenCV's board frame has rows along +y already, origin at the outer corner.
    return Texture(img, texel, (-sq - m * texel, -sq - m * texel))


def aruco_marker_texture(dictionary: str, marker_id: int, length_mm: float,
                         texels_per_bit: int = 12) -> Texture:
    """One ArUco marker centred on its plane's origin, ``length_mm`` black-border to border.

    It is printed upright in a y-up plane (map frame): the marker's top edge toward +y, so
    its OpenCV corner 0 (top-left) sits at ``(-L/2, +L/2)``.
    """
    d = aruco_dictionary(dictionary)
    bits = d.markerSize + 2
    n = int(texels_per_bit)
    img = cv2.aruco.generateImageMarker(d, int(marker_id), bits * n, borderBits=1)
    half = length_mm / 2
    return Texture(img[::-1], float(length_mm) / (bits * n), (-half, -half))


def uniform_texture(size_mm: tuple[float, float], value: float = 1.0,
                    origin_mm: tuple[float, float] = (0.0, 0.0),
                    mm_per_texel: float | None = None) -> Texture:
    """A uniform rectangle (paper, a robot's top plate) of ``size_mm`` = (width, height)."""
    w, h = size_mm
    texel = mm_per_texel or max(w, h) / 64
    nx, ny = max(1, int(round(w / texel))), max(1, int(round(h / texel)))
    # Stretch the texel to fit the size exactly (square texels: use the mean).
    texel = 0.5 * (w / nx + h / ny)
    return Texture(np.full((ny, nx), value, np.float32), texel, origin_mm)



# -- the ArUco map scene ------------------------------------------------------------------


def _planar_pose(x_mm: float, y_mm: float, theta_deg: float, z_mm: float = 0.0) -> np.ndarray:
    """``T_map_frame`` of a frame at (x, y, z) turned by theta about map z."""
    t = np.deg2rad(theta_deg)
    T = np.eye(4)
    T[:2, :2] = [[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]]
    T[:3, 3] = [x_mm, y_mm, z_mm]
    return T


def sheet_layers(aruco_map, T_cam_map: np.ndarray) -> list[PlanarLayer]:
    """The map's sheet (white paper) and its upright corner markers, back to front.

    ``aruco_map`` is a :class:`seeprobe.vision.aruco_map.ArucoMap`; ``T_cam_map`` the map
    frame's pose in the camera frame.
    """
    x0, y0, x1, y1 = aruco_map.sheet_extent_mm()
    layers = [PlanarLayer(uniform_texture((x1 - x0, y1 - y0), 1.0, (x0, y0), 2.0),
                          T_cam_map, "sheet")]
    for mid, (cx, cy) in aruco_map.corner_markers.items():
        tex = aruco_marker_texture(aruco_map.dictionary, mid, aruco_map.corner_marker_length_mm)
        layers.append(PlanarLayer(tex, T_cam_map @ _planar_pose(cx, cy, 0.0), f"marker {mid}"))
    return layers


def robot_layers(aruco_map, T_cam_map: np.ndarray, pose: tuple[float, float, float]
                 ) -> list[PlanarLayer]:
    """The tracked object's top plate (reflectance 0.97) and markers at ``marker_height_mm``,
    for a robot-origin pose ``(x_mm, y_mm, theta_deg)`` in the map frame."""
    robot = aruco_map.robot
    x, y, theta = pose
    t = np.deg2rad(theta)
    ox, oy = robot.origin_offset_mm
    # origin-marker centre = robot origin - R(theta) * offset
    mx = x - (np.cos(t) * ox - np.sin(t) * oy)
    my = y - (np.sin(t) * ox + np.cos(t) * oy)
    T_cam_top = T_cam_map @ _planar_pose(mx, my, theta, robot.marker_height_mm)
    L = robot.marker_length_mm
    fx, fy = robot.front_offset if robot.front_marker is not None else (0.0, 0.0)
    lo = np.minimum([0.0, 0.0], [fx, fy]) - L / 2 - L / 4
    hi = np.maximum([0.0, 0.0], [fx, fy]) + L / 2 + L / 4
    if robot.plate_size_mm is not None:  # a declared plate, centred on the markers' span
        mid = (lo + hi) / 2
        half = np.maximum(np.asarray(robot.plate_size_mm) / 2, (hi - lo) / 2)
        lo, hi = mid - half, mid + half
    layers = [PlanarLayer(uniform_texture(tuple(hi - lo), 0.97, tuple(lo), 1.0), T_cam_top,
                          "robot plate"),
              PlanarLayer(aruco_marker_texture(aruco_map.dictionary, robot.origin_marker, L),
                          T_cam_top, "origin marker")]
    if robot.front_marker is not None:
        layers.append(PlanarLayer(aruco_marker_texture(aruco_map.dictionary, robot.front_marker, L),
                                  translate(T_cam_top, [fx, fy, 0.0]), "front marker"))
    return layers


def overhead_camera_pose(aruco_map, camera: CameraModel, distance_mm: float,
                         tilt_deg: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """``T_cam_map`` of a camera ``distance_mm`` above the sheet centre looking down.

    The image's long side follows the sheet's long side (the camera turns 90° about its
    axis when the sheet is taller than wide); ``tilt_deg`` (about map x, y) models a camera
    that is not quite square to the sheet.
    """
    x0, y0, x1, y1 = aruco_map.sheet_extent_mm()
    centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2, 0.0])
    w, h = camera.image_size
    up = (0, 1, 0) if (x1 - x0 >= y1 - y0) == (w >= h) else (1, 0, 0)
    ax, ay = np.deg2rad(tilt_deg)
    offset = np.array([np.sin(ay), -np.sin(ax), 1.0])
    offset *= distance_mm / np.linalg.norm(offset)
    return look_at(centre + offset, centre, up=up)


# -- a webcam's response and a calibration set's poses -------------------------------------


def webcam_response(grey: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """What a cheap webcam does to a rendered uint8 image: blooming of the whites (0.3 of
    their excess over 70 % spread by a 2.5 px Gaussian), a gamma curve (0.6), sensor noise
    (1.5 grey levels) and JPEG compression (quality 75: 8x8 blocking). Returns uint8 grey.
    """
    g = np.asarray(grey, np.float32) / 255.0
    g = g + np.float32(0.3) * cv2.GaussianBlur(np.clip(g - 0.7, 0, 1), (0, 0), 2.5)
    g = np.clip(g, 0, 1) ** np.float32(0.6)
    g = np.clip(g * 255 + rng.normal(0, 1.5, g.shape), 0, 255).astype(np.uint8)
    ok, buf = cv2.imencode(".jpg", g, [cv2.IMWRITE_JPEG_QUALITY, 75])
    return cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)


def spread_board_poses(board, n: int, rng: np.random.Generator,
                       z_mm: tuple[float, float] = (380.0, 520.0), max_tilt_deg: float = 45.0,
                       spread: tuple[float, float] = (0.3, 0.2)) -> list[np.ndarray]:
    """``T_cam_target`` of a calibration set: tilts 10..``max_tilt_deg`` about random axes,
    roll within ±20°, board centres spread over ``±spread * z`` (x, y), so that boards reach
    the image corners.
    """
    out = []
    for _ in range(n):
        tilt, az = rng.uniform(10, max_tilt_deg), rng.uniform(0, 2 * np.pi)
        R = (Rotation.from_rotvec(np.radians(tilt) * np.array([np.cos(az), np.sin(az), 0]))
             * Rotation.from_euler("z", rng.uniform(-20, 20), degrees=True))
        z = rng.uniform(*z_mm)
        centre = (rng.uniform(-spread[0], spread[0]) * z, rng.uniform(-spread[1], spread[1]) * z, z)
        out.append(centred_pose(board, R.as_matrix(), centre))
    return out
