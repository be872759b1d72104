"""Where things go in the 3D scene, computed without viser (so it can be tested on its own).

* :func:`model_layout`: what the latent islands show (learned trajectories, candidates, links);
* :func:`frame_axes` and :func:`camera_views`: the body's place, and the three framings
  (body, latent, camera) of :data:`VIEWS`;
* :func:`link_segments`: the graph's links drawn as arches between the islands;
* :func:`island_labels` and :func:`label_height`: each island's name, sized for each view so
  that neighbours' names never overlap;
* :func:`best_particles` and :func:`trail_segments`: the estimate's recent trail in latent space.

Scene units are metres (the library's millimetres / 1000), Y up, ground y = 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from app.geometry import Islands
from app.runs import RunData
from gpdmgraph.errors import InputError
from gpdmgraph.vision.camera import Camera

MM = 1e-3
TRAIL_FRAMES = 20
VIEWS = ("body", "latent", "camera")
LABEL_HEIGHT_M = 0.2
"""An island label's font height where there is room (the latent view): about the size the
screen-sized labels had there before (12 px at 7 m)."""
LABEL_MIN_M = 0.06
"""Below this font height (about 4 px in the body view) a view hides the labels."""
LABEL_EM_PER_CHAR = 0.52
"""A label's width per character in font heights ("space 0" measured 0.48 in Chromium's
sans-serif, rounded up), plus :data:`LABEL_PADDING_EM` of viser's background."""
LABEL_PADDING_EM = 0.2
LABEL_GAP = 0.8
"""Neighbouring labels fill at most this share of the distance between their centres on
screen, so a gap of at least a fifth is left between them."""


@dataclass
class ModelLayout:
    """What the latent islands show: per space its learned latent trajectory (N_k, d), the
    candidates as (space, latent point), and the graph's links as (from space, to space)."""

    trajectories: list[np.ndarray]
    candidates: list[tuple[int, np.ndarray]]
    links: list[tuple[int, int]]
    from_model: bool
    model: object | None = None
    """The loaded model (decodes latent points to poses), when it could be read."""


@dataclass(frozen=True)
class CameraView:
    """Where the 3D view looks from (scene metres): ``position`` looking at ``look_at``."""

    position: tuple[float, float, float]
    look_at: tuple[float, float, float]


def model_layout(run: RunData) -> ModelLayout:
    """The layout from the run's model file; without a readable model, from the run itself
    (each space's particles over all frames; links = the jumps the run made)."""
    if run.model_path is not None:
        try:
            return _layout_from_model(run)
        except (InputError, ImportError):
            pass
    space = run.arrays["particles_space"].reshape(-1).astype(np.intp)
    z = run.arrays["particles_z"].reshape(-1, run.arrays["particles_z"].shape[-1])
    trajectories = [z[space == k] if np.any(space == k) else np.zeros((1, z.shape[1]))
                    for k in range(run.n_spaces)]
    total = run.arrays["jumps"].sum(axis=0)
    links = [(int(i), int(j)) for i, j in zip(*np.nonzero(total), strict=True) if i != j]
    return ModelLayout(trajectories, [], links, from_model=False)


def _layout_from_model(run: RunData) -> ModelLayout:
    from gpdmgraph.graph.io import load_model

    model = load_model(run.model_path)
    trajectories = [np.asarray(g.Z_) for g in model.gpdms]
    links = {(int(a), int(b)) for a, b in getattr(model, "links", np.zeros((0, 2)))}
    candidates = []
    found = getattr(model, "candidates", None)
    if found is not None:
        for k, z in zip(found.space, found.latent, strict=True):
            candidates.append((int(k), np.asarray(z)))
            links.update((int(j), int(k)) for j in range(model.n_spaces) if j != k)
    return ModelLayout(trajectories, candidates, sorted(links), from_model=True, model=model)


def best_particles(run: RunData) -> tuple[np.ndarray, np.ndarray]:
    """Per frame the highest-weight particle's space (T,) and latent point (T, d): the
    estimate's place in latent space (its pose is the run's estimate pose)."""
    a = run.arrays
    best = np.argmax(a["particles_weight"], axis=1)
    rows = np.arange(run.n_frames)
    return a["particles_space"][rows, best].astype(np.intp), a["particles_z"][rows, best]


def shifted_view(eye: np.ndarray, target: np.ndarray, fraction: float = 0.2) -> CameraView:
    """A view from ``eye`` with ``target`` moved left of the middle of the picture, out from
    under the GUI panel on the right: eye and look-at slide right by ``fraction`` of the
    viewing distance."""
    sight = target - eye
    right = np.cross(sight, (0.0, 1.0, 0.0))
    right = right / max(np.linalg.norm(right), 1e-9)
    shift = right * fraction * float(np.linalg.norm(sight))
    return CameraView(tuple(eye + shift), tuple(target + shift))


def ground_extent(estimate_markers: np.ndarray) -> tuple[np.ndarray, float]:
    """The middle (x, z) metres of the walked path and the side of a ground grid holding it."""
    ground = estimate_markers[:, 0, [0, 2]] * MM
    mid = 0.5 * (ground.min(axis=0) + ground.max(axis=0))
    return mid, float(max(8.0, np.ptp(ground, axis=0).max() + 6.0))


def frame_axes(mid: np.ndarray, camera: Camera | None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The body's middle (scene metres) and the video camera's horizontal forward and
    right directions (-z and +x without a camera)."""
    body = np.array([mid[0], 0.9, mid[1]])
    if camera is None:
        return body, np.array([0.0, 0.0, -1.0]), np.array([1.0, 0.0, 0.0])
    forward = body - camera.center * MM
    forward[1] = 0.0
    forward /= max(np.linalg.norm(forward), 1e-9)
    right = np.cross(forward, (0.0, 1.0, 0.0))
    return body, forward, right


def camera_views(islands: Islands, body: np.ndarray, forward: np.ndarray,
                 camera: Camera | None) -> dict[str, CameraView]:
    """The three framings: the body in front of its latent islands from 35 degrees off the
    video camera's axis (so the frustum stands aside instead of hiding the body), the
    islands close up from the front, and the video camera's own view."""
    middle = islands.origins.mean(axis=0)
    width = float(np.linalg.norm(islands.origins[-1] - islands.origins[0])) + 0.9
    angle = np.radians(35.0)
    c, s = np.cos(angle), np.sin(angle)
    back = -np.array([c * forward[0] + s * forward[2], 0.0, -s * forward[0] + c * forward[2]])
    target = body + 0.45 * (middle - body)
    body_view = shifted_view(target + back * (1.6 + 0.9 * width) + (0.0, 0.8, 0.0), target)
    latent_view = shifted_view(middle - forward * (0.5 + 0.8 * width) + (0.0, 0.35, 0.0),
                               middle)
    views = {"body": body_view, "latent": latent_view}
    if camera is not None:
        eye = camera.center * MM
        views["camera"] = CameraView(tuple(eye), tuple(eye + camera.R[2] * 4.0))
    return views


def link_segments(islands: Islands, links: list[tuple[int, int]]) -> np.ndarray:
    """(2L, 2, 3) segments drawing each link a -> b as an arch from the top of island a to
    the top of island b (the islands stand in a row, so straight lines would overlap);
    a -> b and b -> a arch on opposite sides of the row."""
    if not links:
        links = [(0, 0)]
    a = np.array([i for i, _ in links])
    b = np.array([j for _, j in links])
    top = np.array([0.0, 0.45, 0.0])
    src = islands.origins[a] + top
    dst = islands.origins[b] + top
    span = np.linalg.norm(dst - src, axis=1, keepdims=True)
    row = islands.origins[-1] - islands.origins[0]
    depth = np.cross(row, (0.0, 1.0, 0.0))
    depth = depth / max(np.linalg.norm(depth), 1e-9)
    side = np.where(a < b, 1.0, -1.0)[:, None] * 0.12 * depth
    mid = 0.5 * (src + dst) + (0.0, 1.0, 0.0) * (0.15 + 0.2 * span) + side
    return np.concatenate([np.stack([src, mid], 1), np.stack([mid, dst], 1)]
                          ).astype(np.float32)


@dataclass(frozen=True)
class IslandLabels:
    """Each island's name (``space k``) and where it stands: centred above its box (viser's
    ``anchor="bottom-center"``), sized in scene metres so it shrinks with its island."""

    texts: list[str]
    positions: np.ndarray  # (K, 3) scene metres

    def widths_em(self) -> np.ndarray:
        """(K,) each label's width in font heights (an upper bound)."""
        return np.array([LABEL_EM_PER_CHAR * len(t) + LABEL_PADDING_EM for t in self.texts])


def island_labels(islands: Islands, box: float = 0.9) -> IslandLabels:
    """The islands' labels, each just above its ``box``-sized wireframe."""
    k = len(islands.origins)
    return IslandLabels([f"space {i}" for i in range(k)],
                        islands.origins + (0.0, 0.5 * box + 0.05, 0.0))


def label_height(labels: IslandLabels, view: CameraView) -> float:
    """The font height (scene metres) of the labels seen from ``view``: the largest, up to
    :data:`LABEL_HEIGHT_M`, at which every two labels next to each other on screen leave a
    gap (:data:`LABEL_GAP`); 0 when that is under :data:`LABEL_MIN_M` (the view hides them).

    Labels sized in the scene have a width on screen of (height x width in em) / depth in the
    picture's normalised coordinates, as the distance between their centres is, so the answer
    holds for every window size and field of view. The views differ: the latent view faces the
    row of islands; the body view sees it from 35 degrees aside, foreshortened, so its labels
    are smaller (screen-sized labels overlapped there: "space 0" over "space 1")."""
    eye = np.asarray(view.position, dtype=np.float64)
    sight = np.asarray(view.look_at, dtype=np.float64) - eye
    sight /= max(np.linalg.norm(sight), 1e-12)
    right = np.cross(sight, (0.0, 1.0, 0.0))
    right /= max(np.linalg.norm(right), 1e-12)
    rel = labels.positions - eye
    depth = rel @ sight
    front = depth > 0.05
    if front.sum() < 2:
        return LABEL_HEIGHT_M
    x = (rel[front] @ right) / depth[front]
    half = 0.5 * labels.widths_em()[front] / depth[front]  # half width per metre of height
    order = np.argsort(x)
    gaps = np.diff(x[order])
    need = half[order][:-1] + half[order][1:]
    height = min(LABEL_HEIGHT_M, float(np.min(LABEL_GAP * gaps / need)))
    return height if height >= LABEL_MIN_M else 0.0


def trail_segments(points: np.ndarray, spaces: np.ndarray, t: int,
                   frames: int = TRAIL_FRAMES) -> np.ndarray:
    """(S, 2, 3) segments joining the estimate's scene points (T, 3) over the last ``frames``
    frames up to t, within a space (spaces (T,); a jump breaks the trail)."""
    lo = max(0, t - frames)
    pts = points[lo:t + 1]
    same = spaces[lo:t] == spaces[lo + 1:t + 1]
    return np.stack([pts[:-1][same], pts[1:][same]], axis=1)
