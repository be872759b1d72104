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
    """

    foreground: np.ndarray
    edges: np.ndarray
    fg_soft: np.ndarray = field(repr=False)
    edges_padded: np.ndarray = field(repr=False)
    fg_points: np.ndarray = field(repr=False)
    fg_area: int = 0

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
        soft = foreground.astype(np.float32)
        if settings.fg_blur_sigma > 0:
            soft = cv2.GaussianBlur(soft, (0, 0), settings.fg_blur_sigma)
        area = int(foreground.sum())
        return cls(foreground=foreground, edges=edges,
                   fg_soft=np.pad(soft, 1), edges_padded=np.pad(edges, 1),
                   fg_points=grid_sample(foreground, settings.fg_samples), fg_area=area)


def foreground_mask(frame_bgr: np.ndarray, background_bgr: np.ndarray,
                    settings: ObserveSettings = ObserveSettings()) -> np.ndarray:
    """(H, W) bool foreground by background subtraction, opened, closed and despeckled."""
    a = frame_bgr.astype(np.float32)
    b = background_bgr.astype(np.float32)
    if settings.pre_blur_sigma > 0:
        a = cv2.GaussianBlur(a, (0, 0), settings.pre_blur_sigma)
        b = cv2.GaussianBlur(b, (0, 0), settings.pre_blur_sigma)
    mask = (np.abs(a - b).max(axis=2) > settings.threshold).astype(np.uint8)
    if settings.open_px > 1:
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (settings.open_px,) * 2)
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, kernel)
    if settings.close_px > 1:
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (settings.close_px,) * 2)
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, kernel)
    if settings.min_area_px > 0:
        count, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        keep = stats[:, cv2.CC_STAT_AREA] >= settings.min_area_px
        keep[0] = False
        mask = keep[labels].astype(np.uint8) if count > 1 else mask
    return mask.astype(bool)


def edge_map(frame_bgr: np.ndarray, foreground: np.ndarray,
             settings: ObserveSettings = ObserveSettings()) -> np.ndarray:
    """(H, W) float32 blurred Canny edges in [0, 1], kept near the foreground."""
    grey = cv2.cvtColor(frame_bgr.astype(np.uint8), cv2.COLOR_BGR2GRAY)
    grey = cv2.GaussianBlur(grey, (0, 0), 1.0)
    edges = cv2.Canny(grey, settings.canny_low, settings.canny_high).astype(np.float32) / 255.0
    if settings.edge_mask_px > 0:
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * settings.edge_mask_px + 1,) * 2)
        near = cv2.dilate(foreground.astype(np.uint8), kernel).astype(bool)
        edges[~near] = 0.0
    if settings.edge_blur_sigma > 0:
        edges = cv2.GaussianBlur(edges, (0, 0), settings.edge_blur_sigma)
    peak = float(edges.max())
    return edges / peak if peak > 0 else edges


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
