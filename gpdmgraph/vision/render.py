"""Synthetic monocular capture: 20 landmarks per frame + a camera -> a capture bundle.

The renderer deliberately draws a richer body than the tracker's 10 cones: a torso spanning
shoulders and hips, a neck, an oval head, tapered limbs, hands and feet, each part shaded as a
lit cylinder and painted far-to-near, in front of a textured wall and tiled floor, with optical
blur and sensor noise. The tracker then reads only the video, the background frame and the
camera, as it would for a real video (ARCHITECTURE sections 3 and 4).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np

from gpdmgraph.atomic import atomic_path, write_npz, write_text
from gpdmgraph.errors import BundleError
from gpdmgraph.vision.camera import Camera

# Landmark indices (LANDMARK_NAMES order).
PELVIS, THORAX, HEAD = 0, 1, 2
LSHOULDER, LELBOW, LWRIST, RSHOULDER, RELBOW, RWRIST = 3, 4, 5, 6, 7, 8
LHIP, LKNEE, LANKLE, RHIP, RKNEE, RANKLE = 9, 10, 11, 12, 13, 14
NECK, LHAND, RHAND, LTOE, RTOE = 15, 16, 17, 18, 19

# BGR clothing: a red shirt, skin, dark blue trousers, black shoes; all far from the cool grey
# and beige scene so background subtraction has something to find.
SHIRT, SKIN, TROUSERS, SHOES, HAIR = (40, 50, 190), (120, 160, 220), (120, 50, 25), (30, 30, 35), \
    (30, 40, 60)

# Limb parts: (start landmark, end landmark, start radius, end radius in mm at scale 1, colour).
LIMBS = (
    (THORAX, NECK, 48.0, 44.0, SKIN),
    (LSHOULDER, LELBOW, 55.0, 46.0, SHIRT),
    (RSHOULDER, RELBOW, 55.0, 46.0, SHIRT),
    (LELBOW, LWRIST, 42.0, 33.0, SKIN),
    (RELBOW, RWRIST, 42.0, 33.0, SKIN),
    (LWRIST, LHAND, 36.0, 30.0, SKIN),
    (RWRIST, RHAND, 36.0, 30.0, SKIN),
    (LHIP, LKNEE, 82.0, 58.0, TROUSERS),
    (RHIP, RKNEE, 82.0, 58.0, TROUSERS),
    (LKNEE, LANKLE, 57.0, 42.0, TROUSERS),
    (RKNEE, RANKLE, 57.0, 42.0, TROUSERS),
    (LANKLE, LTOE, 44.0, 36.0, SHOES),
    (RANKLE, RTOE, 44.0, 36.0, SHOES),
)
# Torso outline: landmarks and radii (mm) whose projected discs' convex hull is the torso.
TORSO = ((LSHOULDER, 60.0), (RSHOULDER, 60.0), (THORAX, 95.0), (PELVIS, 105.0),
         (LHIP, 80.0), (RHIP, 80.0))
HEAD_RADIUS = 92.0
REFERENCE_LEG_MM = 820.0  # hip -> knee -> ankle length the radii above are drawn for
# Shading layers: (radius fraction, brightness); inner layers are brighter, so a part looks round.
# Eight small steps, each below the edge detector's threshold, so shading adds no contours.
LAYERS = tuple((1.0 - 0.1 * k, 0.64 + 0.055 * k) for k in range(8))
LIGHT = np.array([0.35, 0.85, 0.4]) / np.linalg.norm([0.35, 0.85, 0.4])


@dataclass(frozen=True)
class RenderSettings:
    """How a synthetic capture looks. Saved in ``meta.json``."""

    noise_sigma: float = 3.0
    """Standard deviation of per-pixel, per-frame Gaussian sensor noise (grey levels)."""
    blur_sigma: float = 0.7
    """Optical blur of each frame (px), applied before the noise."""
    tile_mm: float = 600.0
    """Floor tile size (mm)."""
    codec: str = "mp4v"
    """FourCC of ``video.mp4``."""


def body_scale(landmarks: np.ndarray) -> float:
    """Size of the person relative to the reference radii, from the median leg length."""
    lm = np.asarray(landmarks, dtype=np.float64).reshape(-1, 20, 3)
    leg = (np.linalg.norm(lm[:, [LKNEE, RKNEE]] - lm[:, [LHIP, RHIP]], axis=-1)
           + np.linalg.norm(lm[:, [LANKLE, RANKLE]] - lm[:, [LKNEE, RKNEE]], axis=-1))
    return float(np.median(leg) / REFERENCE_LEG_MM)


def render_background(camera: Camera, rng: np.random.Generator,
                      settings: RenderSettings = RenderSettings()) -> np.ndarray:
    """The empty scene (H, W, 3) float32 BGR in [0, 255], without sensor noise.

    A tiled floor on y = 0 seen through the camera, and above the horizon a wall with a vertical
    gradient, soft blotches and a few panel seams; every texture drawn from ``rng``.
    """
    h, w = camera.height, camera.width
    rays = camera.pixel_rays()
    eye = camera.center
    down = rays[..., 1] < -1e-6
    dist = np.where(down, -eye[1] / np.where(down, rays[..., 1], -1.0), np.inf)
    floor = down & (dist < 25000.0)
    hit_x = eye[0] + dist * rays[..., 0]
    hit_z = eye[2] + dist * rays[..., 2]

    def blotches(cells: int) -> np.ndarray:
        small = rng.random((cells * h // w + 2, cells + 2)).astype(np.float32)
        return cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC)

    rows = np.linspace(0.0, 1.0, h, dtype=np.float32)[:, None, None]
    wall = (np.array([150, 160, 150], np.float32) - 40 * rows
            + 30 * (blotches(6)[..., None] - 0.5) + 12 * (blotches(40)[..., None] - 0.5))
    seams = rng.choice(w, size=5, replace=False)
    wall[:, seams] *= 0.7
    tiles = rng.random((64, 64)).astype(np.float32)
    with np.errstate(invalid="ignore"):
        ix = np.floor(np.where(floor, hit_x, 0.0) / settings.tile_mm).astype(np.int64) % 64
        iz = np.floor(np.where(floor, hit_z, 0.0) / settings.tile_mm).astype(np.int64) % 64
        fx = np.mod(np.where(floor, hit_x, 0.0), settings.tile_mm) / settings.tile_mm
        fz = np.mod(np.where(floor, hit_z, 0.0), settings.tile_mm) / settings.tile_mm
    grout = (np.minimum(np.minimum(fx, 1 - fx), np.minimum(fz, 1 - fz)) < 0.02)
    shade = (0.8 + 0.25 * tiles[ix, iz] - 0.35 * grout).astype(np.float32)
    fade = np.clip(1.0 - np.where(floor, dist, 0.0) / 30000.0, 0.5, 1.0).astype(np.float32)
    floor_rgb = (np.array([150, 175, 195], np.float32) * (shade * fade)[..., None]
                 + 8 * (blotches(50)[..., None] - 0.5))
    image = np.where(floor[..., None], floor_rgb, wall)
    return np.clip(image, 0, 255).astype(np.float32)


def _disc_points(center: np.ndarray, radius: float, n: int = 20) -> np.ndarray:
    angles = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    return center + radius * np.stack([np.cos(angles), np.sin(angles)], axis=-1)


def _parts(landmarks: np.ndarray, camera: Camera, scale: float) -> list[tuple]:
    """Every body part of one pose as (depth, colour, brightness, discs) with discs a list of
    (centre px (2,), radius px) whose convex hull is the part's outline."""
    cam = camera.to_camera(landmarks)
    depth = np.maximum(cam[:, 2], 1.0)
    pix = camera.project_camera(cam)
    f = camera.focal
    parts = []
    light_cam = camera.R @ LIGHT
    for a, b, ra, rb, colour in LIMBS:
        axis = cam[b] - cam[a]
        axis = axis / max(np.linalg.norm(axis), 1e-9)
        lit = np.sqrt(max(0.0, 1.0 - float(axis @ light_cam) ** 2))
        discs = [(pix[a], f * ra * scale / depth[a]), (pix[b], f * rb * scale / depth[b])]
        parts.append((0.5 * (depth[a] + depth[b]), colour, 0.75 + 0.3 * lit, discs))
    torso = [(pix[j], f * r * scale / depth[j]) for j, r in TORSO]
    torso_depth = float(np.mean([depth[j] for j, _ in TORSO])) + 40.0 * scale
    parts.append((torso_depth, SHIRT, 1.0, torso))
    head_centre = cam[NECK] + 0.45 * (cam[HEAD] - cam[NECK])
    head_depth = max(float(head_centre[2]), 1.0)
    head_pix = camera.project_camera(head_centre[None])[0]
    r_head = f * HEAD_RADIUS * scale / head_depth
    parts.append((head_depth, SKIN, 1.0, [(head_pix, r_head)]))
    parts.append((head_depth + 30.0 * scale, HAIR, 1.0,
                  [(head_pix + np.array([0.0, -0.25 * r_head]), 0.95 * r_head)]))
    return parts


def render_frame(landmarks: np.ndarray, camera: Camera, background: np.ndarray,
                 rng: np.random.Generator, settings: RenderSettings = RenderSettings(),
                 scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """One frame: (image (H, W, 3) uint8 BGR, true silhouette (H, W) bool) for landmarks (20, 3)."""
    landmarks = np.asarray(landmarks, dtype=np.float64).reshape(20, 3)
    canvas = background.copy()
    silhouette = np.zeros((camera.height, camera.width), np.uint8)
    light_px = -(camera.R @ LIGHT)[:2]
    light_px /= max(np.linalg.norm(light_px), 1e-9)
    sub = 16  # 4 fractional bits for sub-pixel polygon vertices
    for _, colour, brightness, discs in sorted(_parts(landmarks, camera, scale),
                                               key=lambda part: -part[0]):
        mean_r = float(np.mean([r for _, r in discs]))
        centroid = np.mean([c for c, _ in discs], axis=0)
        for k, (fraction, shade) in enumerate(LAYERS):
            shift = (1.0 - fraction) * 0.35 * mean_r * light_px
            pts = np.concatenate([
                _disc_points(centroid + fraction * (c - centroid) + shift if len(discs) > 2
                             else c + shift, max(r * fraction, 0.5))
                for c, r in discs])
            hull = cv2.convexHull((pts * sub).round().astype(np.int32))
            tone = tuple(float(min(255.0, v * shade * brightness)) for v in colour)
            cv2.fillConvexPoly(canvas, hull, tone, lineType=cv2.LINE_AA, shift=4)
            if k == 0:
                cv2.fillConvexPoly(silhouette, hull, 1, lineType=cv2.LINE_8, shift=4)
    if settings.blur_sigma > 0:
        canvas = cv2.GaussianBlur(canvas, (0, 0), settings.blur_sigma)
    canvas += rng.normal(0.0, settings.noise_sigma, canvas.shape).astype(np.float32)
    return np.clip(canvas, 0, 255).round().astype(np.uint8), silhouette.astype(bool)


def render_capture(landmarks: np.ndarray, camera: Camera, out_dir: str | Path, seed: int = 0,
                   root: np.ndarray | None = None, frames: np.ndarray | None = None,
                   source: str = "", extra_truth: dict[str, np.ndarray] | None = None,
                   settings: RenderSettings = RenderSettings(),
                   progress: Callable[[int], None] | None = None) -> Path:
    """Render a capture bundle (ARCHITECTURE section 3) of landmarks (T, 20, 3) mm.

    Writes ``video.mp4``, ``background.png`` (an empty frame with its own sensor noise),
    ``camera.json``, ``truth.npz`` (markers (T, 15, 3), landmarks, root (T, 3), 1-based source
    ``frames`` (T,), plus ``extra_truth``) and ``meta.json``. The same seed gives the same
    frames. ``progress(n_done)`` is called after each frame. Returns the bundle folder.
    """
    landmarks = np.asarray(landmarks, dtype=np.float64)
    if landmarks.ndim != 3 or landmarks.shape[1:] != (20, 3) or len(landmarks) == 0:
        raise BundleError(f"landmarks must have shape (T, 20, 3), got {landmarks.shape}")
    n = len(landmarks)
    root = landmarks[:, PELVIS] if root is None else np.asarray(root, dtype=np.float64)
    frames = np.arange(1, n + 1) if frames is None else np.asarray(frames, dtype=np.int64)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    # A bundle appears whole or not at all: camera.json (which makes a folder a bundle for
    # CaptureBundle.open and the app's listing) goes first when re-rendering and is written
    # last, so a crash midway leaves a folder that is not a bundle, never a mixed one.
    (out / "camera.json").unlink(missing_ok=True)
    rng = np.random.default_rng(seed)
    scene_rng, empty_rng, frame_rng = rng.spawn(3)
    background = render_background(camera, scene_rng, settings)
    scale = body_scale(landmarks)
    size = (camera.width, camera.height)

    def write_video(tmp: Path) -> None:
        writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*settings.codec),
                                 camera.fps, size)
        if not writer.isOpened():
            raise BundleError(f"OpenCV cannot write {settings.codec!r} video", out / "video.mp4")
        try:
            for i in range(n):
                image, _ = render_frame(landmarks[i], camera, background, frame_rng, settings,
                                        scale)
                writer.write(image)
                if progress is not None:
                    progress(i + 1)
        finally:
            writer.release()

    with atomic_path(out / "video.mp4") as tmp:
        write_video(tmp)
    empty = background.copy()
    if settings.blur_sigma > 0:
        empty = cv2.GaussianBlur(empty, (0, 0), settings.blur_sigma)
    empty += empty_rng.normal(0.0, settings.noise_sigma, empty.shape).astype(np.float32)
    empty_u8 = np.clip(empty, 0, 255).round().astype(np.uint8)
    with atomic_path(out / "background.png") as tmp:
        _check(cv2.imwrite(str(tmp), empty_u8), out / "background.png")
    truth = {"markers": landmarks[:, :15], "landmarks": landmarks, "root": root,
             "frames": frames, **(extra_truth or {})}
    write_npz(out / "truth.npz", truth, compressed=True)
    meta = {"source": source, "frames": [int(frames[0]), int(frames[-1])], "n_frames": n,
            "fps": camera.fps, "seed": int(seed), "renderer": asdict(settings),
            "body_scale": scale}
    write_text(out / "meta.json", json.dumps(meta, indent=2) + "\n")
    camera.save(out / "camera.json")  # last: now the folder is a bundle
    return out


def _check(ok: bool, path: Path) -> None:
    if not ok:
        raise BundleError("OpenCV could not write the image", path)

