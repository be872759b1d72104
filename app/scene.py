"""The viser 3D scene of one run at one frame.

Built once per run (:meth:`SceneView.set_run`): ground grid, the two bodies, the camera frustum,
one island per latent space with its learned trajectory (a spline) and candidates (markers), the
graph's links between islands. Per frame (:meth:`SceneView.show_frame`) only what changes is
sent: the bodies' vertices, the frustum's video frame, the particle cloud, the lit links and the
2D overlay. viser calls back on a thread pool, so every change goes through one lock.

Scene units are metres (the library's millimetres / 1000), Y up, ground y = 0.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import cv2
import numpy as np
import viser
import viser.transforms as vtf

from app.geometry import TRACKED_RGB, TRUTH_RGB, Islands, cones_mesh, draw_bodies, weight_colors
from app.runs import Registry, RunData, VideoFrames
from gpdmgraph.errors import InputError
from gpdmgraph.vision.body import BodyModel
from gpdmgraph.vision.camera import Camera

MM = 1e-3
PREVIEW_WIDTH = 320
LAYERS = ("tracked", "truth", "camera", "latent", "particles", "links")


@dataclass
class ModelLayout:
    """What the latent islands show: per space its learned latent trajectory (N_k, d), the
    candidates as (space, latent point), and the graph's links as (from space, to space)."""

    trajectories: list[np.ndarray]
    candidates: list[tuple[int, np.ndarray]]
    links: list[tuple[int, int]]
    from_model: bool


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
    return ModelLayout(trajectories, candidates, sorted(links), from_model=True)


class SceneView:
    """The scene for the selected run; ``show_frame(t)`` moves everything to frame t."""

    def __init__(self, server: viser.ViserServer, registry: Registry):
        self.server = server
        self.registry = registry
        self.lock = threading.RLock()
        self.run: RunData | None = None
        self.frame = 0
        self.visible = dict.fromkeys(LAYERS, True)
        self.body: BodyModel | None = None
        self.camera: Camera | None = None
        self.video: VideoFrames | None = None
        self.islands: Islands | None = None
        self.layout: ModelLayout | None = None
        self.overlay_image: np.ndarray | None = None
        self._handles: dict[str, object] = {}
        self._latent_static: list = []
        self._listeners: list = []
        server.scene.set_up_direction("+y")

    def on_frame(self, callback) -> None:
        """Call ``callback(t)`` after every frame change (the GUI updates its numbers)."""
        self._listeners.append(callback)

    # -- building -------------------------------------------------------------------------

    def set_run(self, run_id: str) -> RunData:
        """Build the scene for a run and show its frame 0."""
        with self.lock:
            run = self.registry.run(run_id)
            self.run = run
            reference = run.truth if run.truth is not None else run.arrays["estimate_markers"]
            self.body = BodyModel.from_markers(reference)
            self.video = None
            self.camera = None
            if run.bundle_path is not None:
                try:
                    self.video = self.registry.video(run.bundle_path)
                    self.camera = self.video.bundle.camera
                except InputError:
                    self.video = None
            self.layout = model_layout(run)
            self._build(run)
            self.frame = -1
            self.show_frame(0)
            return run

    def _build(self, run: RunData) -> None:
        scene = self.server.scene
        scene.reset()
        self._handles.clear()
        self._latent_static.clear()
        ground = run.arrays["estimate_markers"][:, 0, [0, 2]] * MM
        mid = 0.5 * (ground.min(axis=0) + ground.max(axis=0))
        extent = float(max(8.0, np.ptp(ground, axis=0).max() + 6.0))
        scene.add_grid("/ground", width=extent, height=extent, plane="xz", cell_size=0.5,
                       section_size=1.0, position=(mid[0], 0.0, mid[1]))
        faces = cones_mesh(self.body, run.arrays["estimate_markers"][0])[1]
        zero = np.zeros((faces.max() + 1, 3), np.float32)
        h = self._handles
        h["tracked"] = scene.add_mesh_simple("/tracked", zero, faces, color=TRACKED_RGB,
                                             flat_shading=False)
        h["truth"] = scene.add_mesh_simple("/truth", zero, faces, color=TRUTH_RGB, opacity=0.35,
                                           visible=run.truth is not None)
        if self.camera is not None:
            cam = self.camera
            fov = 2.0 * np.arctan2(cam.height / 2.0, cam.K[1, 1])
            h["camera"] = scene.add_camera_frustum(
                "/camera", fov=float(fov), aspect=cam.width / cam.height, scale=0.6,
                color=(60, 60, 60), wxyz=vtf.SO3.from_matrix(cam.R.T).wxyz,
                position=cam.center * MM, image=self._preview(0), format="jpeg")
        self._build_latent(run, mid)
        target = np.array([mid[0], 1.4, mid[1]])
        eye = (self.camera.center * MM if self.camera is not None
               else target + (4.0, 1.0, 4.0))
        eye = target + 1.3 * (eye - target) + (0.0, 1.2, 0.0)
        self.server.initial_camera.position = tuple(eye)
        self.server.initial_camera.look_at = tuple(target)
        for client in self.server.get_clients().values():
            client.camera.position = tuple(eye)
            client.camera.look_at = tuple(target)

    def _build_latent(self, run: RunData, mid: np.ndarray) -> None:
        scene = self.server.scene
        layout = self.layout
        self.islands = Islands.fit(layout.trajectories, anchor=(float(mid[0]), 2.6,
                                                                float(mid[1]) - 1.0))
        isl = self.islands
        h = self._handles
        static = self._latent_static
        for k, traj in enumerate(layout.trajectories):
            pts = isl.to_scene(np.full(len(traj), k), traj)
            if layout.from_model and len(pts) >= 2:
                static.append(scene.add_spline_catmull_rom(
                    f"/latent/space{k}/trajectory", pts, color=(90, 90, 160), thickness=0.006))
            static.append(scene.add_label(f"/latent/space{k}/label", f"space {k}",
                                          position=tuple(isl.origins[k] + (0.0, 0.5, 0.0))))
            static.append(scene.add_box(f"/latent/space{k}/box", color=(180, 180, 200),
                                        dimensions=(0.9,) * 3, position=tuple(isl.origins[k]),
                                        wireframe=True))
        if layout.candidates:
            spaces = np.array([c[0] for c in layout.candidates])
            cz = np.stack([c[1] for c in layout.candidates])
            static.append(scene.add_point_cloud(
                "/latent/candidates", isl.to_scene(spaces, cz), colors=(200, 40, 160),
                point_size=0.03, point_shape="diamond"))
        h["links"] = scene.add_line_segments("/links/all", self._link_points(layout.links),
                                             colors=(150, 150, 150), thickness=0.004,
                                             visible=bool(layout.links))
        h["lit"] = scene.add_line_segments("/links/lit", self._link_points([(0, 0)]),
                                           colors=(255, 90, 20), thickness=0.02, visible=False)
        p = run.n_particles
        h["particles"] = scene.add_point_cloud(
            "/latent/particles", np.zeros((p, 3), np.float32), colors=np.zeros((p, 3), np.uint8),
            point_size=0.018, point_shape="circle")

    def _link_points(self, links: list[tuple[int, int]]) -> np.ndarray:
        if not links:
            links = [(0, 0)]
        src = self.islands.origins[[a for a, _ in links]]
        dst = self.islands.origins[[b for _, b in links]]
        return np.stack([src, dst], axis=1).astype(np.float32)

    def _preview(self, t: int) -> np.ndarray:
        """The video frame t at preview size (RGB), or a grey frame without a video."""
        if self.video is None:
            return np.full((240, PREVIEW_WIDTH, 3), 128, np.uint8)
        image = self.video.image(min(t, self.video.n_frames - 1))
        scale = PREVIEW_WIDTH / image.shape[1]
        return cv2.resize(image, (PREVIEW_WIDTH, round(image.shape[0] * scale)),
                          interpolation=cv2.INTER_AREA)

    # -- per frame --------------------------------------------------------------------------

    def show_frame(self, t: int) -> None:
        """Move every view to frame t (clamped to the run) and send the changes."""
        with self.lock:
            run = self.run
            if run is None:
                return
            t = int(min(max(t, 0), run.n_frames - 1))
            self.frame = t
            h = self._handles
            a = run.arrays
            estimate = a["estimate_markers"][t]
            with self.server.atomic():
                h["tracked"].vertices = cones_mesh(self.body, estimate)[0]
                h["tracked"].visible = self.visible["tracked"]
                if run.truth is not None:
                    h["truth"].vertices = cones_mesh(self.body, run.truth[t])[0]
                    h["truth"].visible = self.visible["truth"]
                preview = self._preview(t)
                if "camera" in h:
                    h["camera"].image = preview
                    h["camera"].visible = self.visible["camera"]
                self.overlay_image = self._overlay(preview, t)
                self._show_particles(run, t)
            for callback in self._listeners:
                callback(t)
        self.server.flush()

    def _overlay(self, preview: np.ndarray, t: int) -> np.ndarray:
        if self.camera is None:
            return preview
        bodies = []
        if self.run.truth is not None and self.visible["truth"]:
            bodies.append((self.run.truth[t], TRUTH_RGB, 0.35))
        if self.visible["tracked"]:
            bodies.append((self.run.arrays["estimate_markers"][t], TRACKED_RGB, 0.45))
        return draw_bodies(preview, self.camera, self.body, bodies,
                           scale=preview.shape[1] / self.camera.width)

    def _show_particles(self, run: RunData, t: int) -> None:
        h = self._handles
        a = run.arrays
        space = a["particles_space"][t]
        h["particles"].points = self.islands.to_scene(space, a["particles_z"][t])
        h["particles"].colors = weight_colors(a["particles_weight"][t])
        h["particles"].visible = self.visible["particles"]
        latent_on = self.visible["latent"]
        h["links"].visible = latent_on and self.visible["links"] and bool(self.layout.links)
        jumps = a["jumps"][t]
        src, dst = np.nonzero(jumps * (1 - np.eye(len(jumps), dtype=jumps.dtype)))
        if len(src) and self.visible["links"]:
            h["lit"].points = self._link_points(list(zip(src.tolist(), dst.tolist(),
                                                         strict=True)))
            h["lit"].colors = np.broadcast_to(np.array([255, 90, 20], np.uint8),
                                              (len(src), 2, 3)).copy()
            h["lit"].visible = True
        else:
            h["lit"].visible = False

    def set_layer(self, layer: str, on: bool) -> None:
        """Show or hide one layer (names in :data:`LAYERS`) and redraw the frame."""
        if layer not in LAYERS:
            raise KeyError(f"unknown layer {layer!r}")
        with self.lock:
            self.visible[layer] = on
            for node in self._latent_static:
                node.visible = self.visible["latent"]
            frame = self.frame
        self.show_frame(frame)

    def show_live(self, frame: int, space: np.ndarray, z: np.ndarray, weights: np.ndarray,
                  markers: np.ndarray) -> None:
        """Draw the live filter's particles after a stage, and its best particle's body, over
        the run's frame ``frame`` (video, truth)."""
        self.show_frame(frame)
        with self.lock:
            h = self._handles
            with self.server.atomic():
                h["particles"].points = self.islands.to_scene(space, z)
                h["particles"].colors = weight_colors(weights)
                h["tracked"].vertices = cones_mesh(self.body, markers[int(np.argmax(weights))])[0]
        self.server.flush()
