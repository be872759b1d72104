"""The latent islands' names ("space 0", "space 1", ...) never overlap on screen.

They were sized on the screen (viser's 12 px labels) and started at each island's centre, so in
the default body view, which sees the row of islands from 35 degrees aside, "space 0" lay over
"space 1" (the latent view, facing the row, had room). Now each name stands centred above its
island, sized in the scene so it shrinks with the island it names, at a height chosen per view
(app.layout.label_height): the latent view keeps the old size, the body view a smaller one that
leaves a gap between neighbours. Checked on the geometry (a pinhole projection of the labels'
boxes, for 2 to 12 islands) and on the pixels Chromium draws for the demo."""

from __future__ import annotations

import time

import numpy as np
import pytest
from scene_pixels import arrived, scene_page

from app.geometry import Islands
from app.layout import (
    LABEL_EM_PER_CHAR,
    LABEL_HEIGHT_M,
    LABEL_PADDING_EM,
    camera_views,
    frame_axes,
    island_labels,
    label_height,
)
from gpdmgraph.vision.camera import Camera

WIDTH, HEIGHT, FOV = 1400, 1000, np.radians(75.0)  # viser's default field of view


def _islands(k: int, with_camera: bool = True) -> tuple[Islands, dict]:
    """Islands of k spaces placed as the scene places them for a 2.5 m walk seen by the
    renderer's default camera (or none), and the scene's views."""
    rng = np.random.default_rng(k)
    path = np.stack([np.linspace(-1500.0, 1000.0, 50), np.full(50, 900.0),
                     np.linspace(200.0, 500.0, 50)], axis=1)
    camera = Camera.default_for(path) if with_camera else None
    mid = 0.5 * (path[:, [0, 2]].min(axis=0) + path[:, [0, 2]].max(axis=0)) * 1e-3
    body, forward, right = frame_axes(mid, camera)
    islands = Islands.fit([rng.normal(size=(40, 3)) for _ in range(k)],
                          anchor=tuple(body + forward * 1.2 + (0.0, 1.7, 0.0)),
                          axis=tuple(right))
    return islands, camera_views(islands, body, forward, camera)


def _boxes(labels, view, height_m: float | None, screen_px: float | None = None) -> np.ndarray:
    """(K, 4) left, top, right, bottom pixels of each label's box as a pinhole camera of
    WIDTH x HEIGHT and vertical field of view FOV sees it from ``view``: labels of font height
    ``height_m`` metres, or of ``screen_px`` pixels whatever their depth (viser's screen-sized
    labels), anchored at the bottom centre (or, for the old labels, the top left)."""
    eye = np.asarray(view.position)
    sight = np.asarray(view.look_at) - eye
    sight /= np.linalg.norm(sight)
    right = np.cross(sight, (0.0, 1.0, 0.0))
    right /= np.linalg.norm(right)
    up = np.cross(right, sight)
    f = 0.5 * HEIGHT / np.tan(0.5 * FOV)
    rel = labels.positions - eye
    depth = rel @ sight
    u = WIDTH / 2 + f * (rel @ right) / depth
    v = HEIGHT / 2 - f * (rel @ up) / depth
    em = f * height_m / depth if screen_px is None else np.full(len(u), screen_px)
    width = (LABEL_EM_PER_CHAR * np.array([len(t) for t in labels.texts])
             + LABEL_PADDING_EM) * em
    tall = 1.2 * em
    if screen_px is None:  # bottom-centre
        return np.stack([u - width / 2, v - tall, u + width / 2, v], axis=1)
    return np.stack([u, v, u + width, v + tall], axis=1)  # the old top-left anchor


def _overlapping(boxes: np.ndarray) -> list[tuple[int, int]]:
    return [(i, j) for i in range(len(boxes)) for j in range(i + 1, len(boxes))
            if boxes[i, 0] < boxes[j, 2] and boxes[j, 0] < boxes[i, 2]
            and boxes[i, 1] < boxes[j, 3] and boxes[j, 1] < boxes[i, 3]]


@pytest.mark.parametrize("with_camera", [True, False])
@pytest.mark.parametrize("k", [2, 3, 5, 7, 8, 10, 12])
def test_island_labels_leave_a_gap_in_every_view(k: int, with_camera: bool) -> None:
    islands, views = _islands(k, with_camera)
    labels = island_labels(islands)
    assert labels.texts == [f"space {i}" for i in range(k)]
    assert np.allclose(labels.positions[:, [0, 2]], islands.origins[:, [0, 2]])  # centred
    assert np.all(labels.positions[:, 1] > islands.origins[:, 1] + 0.45)  # above the box
    heights = {name: label_height(labels, view) for name, view in views.items()}
    assert heights["latent"] == LABEL_HEIGHT_M  # the latent view keeps its size
    assert 0 < heights["body"] < LABEL_HEIGHT_M
    for name, view in views.items():
        boxes = _boxes(labels, view, heights[name])
        assert _overlapping(boxes) == [], (name, heights[name])
        # and at a fifth larger they would still not touch: the gap is real, not rounding
        order = np.argsort(boxes[:, 0])
        gaps = boxes[order][1:, 0] - boxes[order][:-1, 2]
        assert gaps.min() > 0.15 * np.diff((boxes[order][:, 0] + boxes[order][:, 2]) / 2).min()


def test_the_old_screen_sized_labels_overlapped_in_the_body_view() -> None:
    """What the user saw: 12 px labels (15 px in a 1000 px tall window: viser keeps them
    12 px of an 800 px reference height) starting at each island's centre."""
    islands, views = _islands(7)
    labels = island_labels(islands)
    assert (0, 1) in _overlapping(_boxes(labels, views["body"], None, screen_px=15.0))
    assert _overlapping(_boxes(labels, views["latent"], None, screen_px=15.0)) == []


# -- the pixels -------------------------------------------------------------------------------

def _canvas(page) -> np.ndarray:
    import cv2

    png = page.screenshot(clip=page.locator("canvas").first.bounding_box())
    return cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR).astype(np.int16)


def _settled(page, before: np.ndarray | None = None, timeout_s: float = 30.0) -> np.ndarray:
    """The canvas once two pictures 0.5 s apart are the same (and differ from ``before``)."""
    deadline = time.monotonic() + timeout_s
    last = _canvas(page)
    while time.monotonic() < deadline:
        time.sleep(0.5)
        now = _canvas(page)
        if np.array_equal(now, last) and (before is None or not np.array_equal(now, before)):
            return now
        last = now
    raise AssertionError("the 3D canvas did not settle")


def _with_and_without_labels(page, scene, attempts: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """The settled canvas with the labels and without them, taken until the picture with them
    comes back the same after they are shown again: a view change can still move the camera
    after two equal pictures (on a loaded machine), and a moved camera is not a label."""
    for _ in range(attempts):
        shown = _settled(page)
        for label in scene._labels:
            label.visible = False
        hidden = _settled(page, before=shown)
        scene._show_labels()
        again = _settled(page, before=hidden)
        if np.array_equal(again, shown):
            return shown, hidden
    raise AssertionError(f"the canvas did not come back the same in {attempts} tries")


def _label_blobs(with_labels: np.ndarray, without: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Bounding boxes (x, y, w, h) of the regions the labels changed, letters of one label
    joined (a horizontal closing of 3 px), labels apart kept apart."""
    import cv2

    changed = (np.abs(with_labels - without).max(axis=2) > 40).astype(np.uint8)
    joined = cv2.morphologyEx(changed, cv2.MORPH_CLOSE, np.ones((3, 7), np.uint8))
    count, _, stats, _ = cv2.connectedComponentsWithStats(joined)
    return [tuple(int(v) for v in stats[i, :4]) for i in range(1, count) if stats[i, 4] > 15]


@pytest.mark.browser
def test_the_demos_island_labels_are_apart_on_screen(demo_data) -> None:
    with scene_page(demo_data.data_dir, f"run={demo_data.run_id}&view=body", WIDTH, HEIGHT,
                    shows="0 / 29") as (_, page, scene):
        k = len(scene.layout.trajectories)
        for view in ("body", "latent"):
            scene.set_view(view)
            arrived(scene, view)  # the browser's camera is there (it moves smoothly)
            shown, hidden = _with_and_without_labels(page, scene)
            blobs = _label_blobs(shown, hidden)
            assert len(blobs) == k, f"{view} view: {len(blobs)} label regions for {k} " \
                                    f"islands (labels overlapping merge): {blobs}"
            heights = sorted(b[3] for b in blobs)
            assert heights[0] >= 5, f"{view} view: a label is {heights[0]} px tall"
