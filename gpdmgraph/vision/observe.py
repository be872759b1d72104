"""What the tracker sees of one frame: a foreground mask and a blurred edge map, made once.

The foreground comes from background subtraction against the bundle's empty frame, cleaned
with morphology; the edge map is Canny edges (optionally kept only near the foreground, as the
HumanEva baseline does) blurred with a Gaussian and scaled to [0, 1]. Everything the likelihood
reads per particle (padded maps, a blurred foreground, a sample of foreground pixels) is
precomputed here, so scoring 1000 poses is only gathers and small matrix products.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from gpdmgraph.errors import BundleError


@dataclass(frozen=True)
class ObserveSettings:
    """Background subtraction and edge extraction."""

    threshold: float = 28.0
    """A pixel is foreground when some channel differs from the background by more (grey levels),
    after both are blurred by ``pre_blur_sigma``."""
    pre_blur_sigma: float = 1.2
    """Gaussian blur (px) of frame and background before differencing, against sensor noise."""
    open_px: int = 3
    """Diameter of the morphological opening that removes speckles."""
    close_px: int = 7
    """Diameter of the morphological closing that fills small holes and cracks."""
    min_area_px: int = 150
    """Connected foreground blobs smaller than this are dropped."""
    canny_low: float = 40.0
    """Canny hysteresis low threshold."""
    canny_high: float = 100.0
    """Canny hysteresis high threshold."""
    edge_mask_px: int = 11
    """Keep edges within this many pixels of the foreground (0 keeps every edge)."""
    edge_blur_sigma: float = 3.0
    """Gaussian blur (px) of the binary edge map, so edge scores fall off smoothly."""
    fg_blur_sigma: float = 2.0
    """Gaussian blur (px) of the foreground for the model-outside-foreground term."""
    fg_samples: int = 160
    """Foreground pixels sampled (on a regular grid) for the uncovered-foreground term."""


@dataclass
class Observation:
    """One frame as the likelihood reads it.

    Attributes:
        foreground: (H, W) bool mask of the person.
        edges: (H, W) float32 blurred edge map in [0, 1].
        fg_soft: (H + 2, W + 2) float32 blurred foreground in [0, 1], padded by a zero border.
        edges_padded: (H + 2, W + 2) float32 ``edges`` with a zero border (reads outside the
            image land there).
        fg_points: (N, 2) float32 pixel coordinates (x, y) of a grid sample of the foreground.
        fg_area: number of foreground pixels.
        floor_px: (H + 2, W + 2) float32 distance (px) to the nearest pixel where the
            silhouette meets the floor (see :func:`floor_distance`), padded like the others.
    """

    foreground: np.ndarray
    edges: np.ndarray
    fg_soft: np.ndarray = field(repr=False)
    edges_padded: np.ndarray = field(repr=False)
    fg_points: np.ndarray = field(repr=False)
    fg_area: int = 0
    floor_px: np.ndarray = field(default=None, repr=False)

    @property
    def shape(self) -> tuple[int, int]:
        return self.foreground.shape

    @classmethod
    def from_frame(cls, frame_bgr: np.ndarray, background_bgr: np.ndarray,
                   settings: ObserveSettings = ObserveSettings()) -> Observation:
        """Foreground and edges of a BGR frame against the empty background frame."""
        frame_bgr = np.asarray(frame_bgr)
        background_bgr = np.asarray(background_bgr)
        if frame_bgr.shape != background_bgr.shape or frame_bgr.ndim != 3:
            raise BundleError(f"frame {frame_bgr.shape} and background {background_bgr.shape} "
                              "must be BGR images of the same size")
        foreground = foreground_mask(frame_bgr, background_bgr, settings)
        edges = edge_map(frame_bgr, foreground, settings)
        return cls.from_maps(foreground, edges, settings)

    @classmethod
    def from_maps(cls, foreground: np.ndarray, edges: np.ndarray,
                  settings: ObserveSettings = ObserveSettings()) -> Observation:
        """An observation from a given mask and edge map (e.g. a true silhouette in tests)."""
        foreground = np.asarray(foreground, dtype=bool)
        edges = np.asarray(edges, dtype=np.float32)
        area = int(foreground.sum())
        return cls(foreground=foreground, edges=edges,
                   fg_soft=_padded_blur(foreground.astype(np.float32), settings.fg_blur_sigma),
                   edges_padded=_padded_blur(edges, 0.0),
                   fg_points=grid_sample(foreground, settings.fg_samples), fg_area=area,
                   floor_px=floor_distance(foreground))


def floor_distance(foreground: np.ndarray, band_px: int = 40, reach_px: int = 64) -> np.ndarray:
    """(H + 2, W + 2) float32 distance (px) to the nearest floor-contact pixel, zero-padded.

    Floor-contact pixels are each column's lowest foreground pixel, kept where it lies within
    ``band_px`` rows of the silhouette's very bottom (the feet, not the crotch between them).
    A distance map is continuous in the image, so a projected sole sliding sideways off a shoe
    costs gradually more rather than in a jump. Only rows within ``reach_px`` above the contact
    band are computed (the likelihood caps the distance well below that); the rest read as far.
    """
    height, width = foreground.shape
    far = np.float32(height + width)
    distance = np.full((height + 2, width + 2), far, np.float32)
    box = _grown_box(foreground, 0)
    if box is None:
        return distance
    # each column's lowest foreground pixel, searched inside the silhouette's bounding box only
    window = foreground[box]
    has = np.zeros(width, bool)
    has[box[1]] = window.any(axis=0)
    rows = np.zeros(width, np.intp)
    rows[box[1]] = box[0].stop - 1 - np.argmax(window[::-1], axis=0)
    bottom = int(rows[has].max())
    keep = has & (rows >= bottom - band_px)
    top = max(0, bottom - band_px - reach_px)
    contact = np.ones((height - top, width), np.uint8)
    contact[rows[keep] - top, np.flatnonzero(keep)] = 0
    distance[1 + top:1 + height, 1:1 + width] = cv2.distanceTransform(contact, cv2.DIST_L2, 3)
    return distance


def foreground_mask(frame_bgr: np.ndarray, background_bgr: np.ndarray,
                    settings: ObserveSettings = ObserveSettings()) -> np.ndarray:
    """(H, W) bool foreground by background subtraction, opened, closed and despeckled.

    Works on 8-bit images with OpenCV's saturating arithmetic (a few ms for 640 x 480)."""
    a = _as_u8(frame_bgr)
    if settings.pre_blur_sigma > 0:
        a = cv2.GaussianBlur(a, (0, 0), settings.pre_blur_sigma)
    b = _blurred_background(background_bgr, settings.pre_blur_sigma)
    channels = cv2.split(cv2.absdiff(a, b))
    largest = channels[0]
    for channel in channels[1:]:
        largest = cv2.max(largest, channel)
    _, mask = cv2.threshold(largest, settings.threshold, 1, cv2.THRESH_BINARY)
    if settings.open_px > 1:
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (settings.open_px,) * 2)
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, kernel)
    if settings.close_px > 1:
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (settings.close_px,) * 2)
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, kernel)
    if settings.min_area_px > 0:
        # every blob lies inside the mask's bounding box: label only that window
        window = _grown_box(mask, 1)
        if window is None:
            return mask.astype(bool)
        count, labels, stats, _ = cv2.connectedComponentsWithStats(mask[window], connectivity=8)
        keep = stats[:, cv2.CC_STAT_AREA] >= settings.min_area_px
        keep[0] = False
        if count > 1:
            mask[window] = keep[labels]
    return mask.astype(bool)


_LAST_BACKGROUND: list[tuple[np.ndarray, float, np.ndarray]] = []
"""The last background blurred, kept as (the caller's array, sigma, blurred): a capture's frames
are all compared with one background, so it is blurred once, not once per frame."""


def _blurred_background(background_bgr: np.ndarray, sigma: float) -> np.ndarray:
    """The background as uint8, blurred by ``sigma`` (cached for the same array object)."""
    for source, cached_sigma, blurred in _LAST_BACKGROUND:
        if source is background_bgr and cached_sigma == sigma:
            return blurred
    blurred = _as_u8(background_bgr)
    if sigma > 0:
        blurred = cv2.GaussianBlur(blurred, (0, 0), sigma)
    _LAST_BACKGROUND[:] = [(background_bgr, sigma, blurred)]
    return blurred


def _as_u8(image: np.ndarray) -> np.ndarray:
    """An image as uint8 (values outside [0, 255] clipped)."""
    image = np.asarray(image)
    if image.dtype == np.uint8:
        return image
    return np.clip(np.rint(image), 0, 255).astype(np.uint8)


def edge_map(frame_bgr: np.ndarray, foreground: np.ndarray,
             settings: ObserveSettings = ObserveSettings()) -> np.ndarray:
    """(H, W) float32 blurred Canny edges in [0, 1], kept near the foreground.

    With ``edge_mask_px`` > 0 only the foreground's bounding box, grown by the mask width and the
    blur's reach, is processed: everything outside it is zero anyway.
    """
    grey = cv2.cvtColor(_as_u8(frame_bgr), cv2.COLOR_BGR2GRAY)
    out = np.zeros(grey.shape, np.float32)
    window = (slice(None), slice(None))
    if settings.edge_mask_px > 0:
        reach = settings.edge_mask_px + _blur_reach(settings.edge_blur_sigma) + 4
        window = _grown_box(foreground, reach)
        if window is None:
            return out
    grey = cv2.GaussianBlur(grey[window], (0, 0), 1.0)
    edges = cv2.Canny(grey, settings.canny_low, settings.canny_high).astype(np.float32) / 255.0
    if settings.edge_mask_px > 0:
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * settings.edge_mask_px + 1,) * 2)
        near = cv2.dilate(foreground[window].astype(np.uint8), kernel).astype(bool)
        edges[~near] = 0.0
    if settings.edge_blur_sigma > 0:
        edges = cv2.GaussianBlur(edges, (0, 0), settings.edge_blur_sigma)
    peak = float(edges.max())
    out[window] = edges / peak if peak > 0 else edges
    return out


def _blur_reach(sigma: float) -> int:
    """Pixels beyond which OpenCV's Gaussian of ``sigma`` (kernel size from sigma) is zero."""
    return int(np.ceil(4.0 * sigma)) + 1 if sigma > 0 else 0


def _grown_box(mask: np.ndarray, grow: int) -> tuple[slice, slice] | None:
    """The bounding box of a mask's nonzero pixels grown by ``grow`` px (clipped to the image),
    or None for an empty mask."""
    rows = np.flatnonzero(mask.any(axis=1))
    if len(rows) == 0:
        return None
    cols = np.flatnonzero(mask.any(axis=0))
    h, w = mask.shape
    return (slice(max(rows[0] - grow, 0), min(rows[-1] + grow + 1, h)),
            slice(max(cols[0] - grow, 0), min(cols[-1] + grow + 1, w)))


def _padded_blur(image: np.ndarray, sigma: float) -> np.ndarray:
    """``image`` (float32, zero outside some region) Gaussian-blurred and zero-padded by 1 px;
    only the nonzero region (grown by the blur's reach) is filtered."""
    out = np.zeros((image.shape[0] + 2, image.shape[1] + 2), np.float32)
    window = _grown_box(image != 0, _blur_reach(sigma) + 2)
    if window is None:
        return out
    inner = out[1:-1, 1:-1]
    inner[window] = cv2.GaussianBlur(image[window], (0, 0), sigma) if sigma > 0 else image[window]
    return out


def grid_sample(mask: np.ndarray, count: int) -> np.ndarray:
    """About ``count`` pixel coordinates (x, y) float32 on a regular grid over a mask's pixels."""
    area = int(mask.sum())
    if area == 0 or count <= 0:
        return np.zeros((0, 2), np.float32)
    step = max(1, int(np.floor(np.sqrt(area / count))))
    sub = mask[step // 2::step, step // 2::step]
    ys, xs = np.nonzero(sub)
    points = np.stack([xs * step + step // 2, ys * step + step // 2], axis=1).astype(np.float32)
    if len(points) > count:
        points = points[np.linspace(0, len(points) - 1, count).round().astype(int)]
    return points
