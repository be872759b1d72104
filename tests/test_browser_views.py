"""The View buttons (body, latent, camera) show at once what the frame shows in that view, in
Chromium's pixels. Before, a view change only moved the camera and the video background: in the
camera view the frustum's picture plane, a few centimetres in front of the eye, hid both bodies
(the tracked one also stayed filled instead of an outline), and back in the body view the
frustum stayed hidden, until the frame next changed."""

from __future__ import annotations

import numpy as np
import pytest
from scene_pixels import arrived, scene_page, settled

pytestmark = pytest.mark.browser



def _changed(a: np.ndarray, b: np.ndarray) -> float:
    """The share of pixels that differ by more than a little."""
    return float((np.abs(a - b).max(axis=2) > 24).mean())



def test_a_view_button_shows_that_views_frame_at_once(demo_data) -> None:
    with scene_page(demo_data.data_dir, f"run={demo_data.run_id}&view=body&frame=5", 1400, 1000,
                    shows="5 / 29") as (_, page, scene):
        handles = scene._handles
        for name, frustum in (("camera", False), ("body", True), ("latent", True),
                              ("camera", False)):
            page.get_by_role("button", name=name, exact=True).click()
            arrived(scene, name)
            shown = settled(page)
            # right after the click, before anything else moves the frame
            assert handles["camera"].visible is frustum, name
            assert handles["tracked"].wireframe is (name == "camera"), name
            scene.show_frame(scene.frame)  # what a frame change would draw
            redrawn = settled(page)
            # 5.8 % in the camera view before (the frustum's picture over the bodies); a
            # loaded renderer's last frame can differ by 0.5 %
            assert _changed(shown, redrawn) < 0.02, (
                f"{name} view: {100 * _changed(shown, redrawn):.1f} % of the picture "
                "changed when the same frame was drawn again")
            assert scene.frame == 5
