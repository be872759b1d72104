"""The viser 3D scene of one run at one frame, for one browser tab (or for every tab).

A :class:`SceneView` draws into one *target*: a connected client (``viser.ClientHandle``, the
app's normal case, so every tab has its own time cursor, run and layers) or the whole server
(``viser.ViserServer``, for scripts and benchmarks). Both offer ``scene``, ``atomic()`` and
``flush()``.

Built once per run (:meth:`SceneView.set_run`): ground grid, the two bodies, the camera frustum,
one island per latent space with its learned trajectory (a spline) and candidates (markers), the
graph's links between islands. Per frame (:meth:`SceneView.show_frame`) only what changes is
sent: the bodies' vertices, the frustum's video frame, the particle cloud, the lit links, the
estimate's recent trail in latent space and the 2D overlay. Clicking an island picks the latent
point or particle nearest the click ray and shows its decoded pose as a third body
(:meth:`SceneView.pick_ray`). viser calls back on a thread pool, so every change goes through
one lock.

Scene units are metres (the library's millimetres / 1000), Y up, ground y = 0.
"""

from __future__ import annotations

import threading

import cv2
import numpy as np
import viser
import viser.transforms as vtf

from app.colors import (
    CANDIDATE_RGB,
    COMPARE_RGB,
    LINK_RGB,
    LIT_RGB,
    PICKED_RGB,
    TRACKED_RGB,
    TRAJECTORY_RGB,
    TRUTH_RGB,
    trail_colors,
    weight_colors,
)
from app.geometry import Islands, cones_mesh, draw_bodies, fit_to_aspect
from app.layout import (
    LABEL_HEIGHT_M,
    MM,
    TRAIL_FRAMES,
    CameraView,
    ModelLayout,
    best_particles,
    camera_views,
    frame_axes,
    ground_extent,
    island_labels,
    label_height,
    link_segments,
    model_layout,
    trail_segments,
)
from app.picking import Pick, pick_in_island, side_offset_mm
from app.runs import Registry, RunData, VideoFrames
from gpdmgraph.errors import InputError
from gpdmgraph.vision.body import BodyModel
from gpdmgraph.vision.camera import Camera

PREVIEW_WIDTH = 320
OVERLAY_WIDTH = 640
"""The 2D overlay's width (px): the coach reads it, so it is drawn larger than the frustum's."""
LAYERS = ("tracked", "truth", "camera", "latent", "particles", "links", "trail")


class SceneView:
    """The scene for the selected run; ``show_frame(t)`` moves everything to frame t."""

    def __init__(self, target: viser.ViserServer | viser.ClientHandle, registry: Registry):
        self.target = target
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
        self.views: dict[str, CameraView] = {}
        self.picked: Pick | None = None
        self._pending_view: CameraView | None = None
        self._camera_hooked = False
        self._best_points: np.ndarray | None = None
        self._best_space: np.ndarray | None = None
        self._handles: dict[str, object] = {}
        self._latent_static: list = []
        self._labels: list = []
        """The islands' names (viser label handles), sized per view (:meth:`_show_labels`)."""
        self._label_heights: dict[str, float] = {}
        self._listeners: list = []
        self._pick_listeners: list = []
        self.compared: list[RunData] = []
        """Other runs of the same capture shown beside this one (bodies, latent islands)."""
        self._compare_nodes: list[dict] = []
        self.view_name = "body"
        self.full_window = False
        """The coach's full-window video: the camera view with only the bodies over the video."""
        self._default_fov: float | None = None
        self._background_on = False
        target.scene.set_up_direction("+y")

    def on_frame(self, callback) -> None:
        """Call ``callback(t)`` after every frame change (the GUI updates its numbers)."""
        self._listeners.append(callback)

    def on_pick(self, callback) -> None:
        """Call ``callback(pick)`` after the user picked a latent point (or cleared, None)."""
        self._pick_listeners.append(callback)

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
            self.picked = None
            self.compared = []
            self._compare_nodes = []
            self._build(run)
            self.frame = -1
            self.show_frame(0)
            return run

    def _build(self, run: RunData) -> None:
        scene = self.target.scene
        scene.reset()
        self._handles.clear()
        self._latent_static.clear()
        self._labels = []
        mid, extent = ground_extent(run.arrays["estimate_markers"])
        self._handles["ground"] = scene.add_grid(
            "/ground", width=extent, height=extent, plane="xz", cell_size=0.5,
            section_size=1.0, position=(mid[0], 0.0, mid[1]))
        faces = cones_mesh(self.body, run.arrays["estimate_markers"][0])[1]
        zero = np.zeros((faces.max() + 1, 3), np.float32)
        h = self._handles
        h["tracked"] = scene.add_mesh_simple("/tracked", zero, faces, color=TRACKED_RGB,
                                             flat_shading=False)
        h["truth"] = scene.add_mesh_simple("/truth", zero, faces, color=TRUTH_RGB, opacity=0.35,
                                           visible=run.truth is not None)
        h["picked"] = scene.add_mesh_simple("/picked", zero, faces, color=PICKED_RGB,
                                            opacity=0.8, visible=False)
        h["picked_label"] = scene.add_label("/picked/label", "", visible=False)
        if self.camera is not None:
            cam = self.camera
            fov = 2.0 * np.arctan2(cam.height / 2.0, cam.K[1, 1])
            h["camera"] = scene.add_camera_frustum(
                "/camera", fov=float(fov), aspect=cam.width / cam.height, scale=0.35,
                color=(60, 60, 60), wxyz=vtf.SO3.from_matrix(cam.R.T).wxyz,
                position=cam.center * MM, image=self._preview(0), format="jpeg")
        body, forward, right = frame_axes(mid, self.camera)
        self._latent_anchor, self._latent_row = body + forward * 1.2 + (0.0, 1.7, 0.0), right
        self._build_latent(run, self._latent_anchor, right)
        self.views = camera_views(self.islands, body, forward, self.camera)
        self._label_heights = {name: label_height(self._island_labels, view)
                               for name, view in self.views.items()}
        self.set_view("body", redraw=False)  # set_run shows frame 0 next

    def set_view(self, name: str, redraw: bool = True) -> CameraView | None:
        """Point this tab's 3D camera at one of :data:`VIEWS` (the whole server's initial
        camera when the target is the server) and redraw the frame for it (``redraw``): what
        the frame shows depends on the view (in the camera view the frustum's picture is
        hidden, the video is the background and the tracked body an outline); without the
        redraw the picture plane stood in front of the camera and hid the bodies, and back in
        the body view the frustum stayed hidden, until the frame next changed. Returns the
        view, None when not available."""
        view = self.views.get(name)
        if view is None:
            return None
        with self.lock:
            self.view_name = name
            self._show_video_background(self.frame)
            self._show_labels()
            showing = self.run is not None and self.frame >= 0
        if redraw and showing:
            self.show_frame(self.frame)
        if not isinstance(self.target, viser.ClientHandle):
            self.target.initial_camera.position = view.position
            self.target.initial_camera.look_at = view.look_at
            return view
        camera = self.target.camera
        if camera._state.update_timestamp == 0.0:  # the browser has not reported its camera yet
            self._pending_view = view
            if not self._camera_hooked:
                self._camera_hooked = True
                camera.on_update(lambda _: self._apply_pending_view())
            return view
        self._aim(view)
        return view

    def _aim(self, view: CameraView) -> None:
        """Move this tab's camera to a view; the camera view also takes the video camera's
        field of view (widened when the browser's window is narrower than the video)."""
        camera = self.target.camera
        if self._default_fov is None:
            self._default_fov = float(camera.fov)
        camera.position = view.position
        camera.look_at = view.look_at
        if self.view_name == "camera" and self.camera is not None:
            camera.fov = self._video_fov(float(camera.aspect))
        else:
            camera.fov = self._default_fov

    def _video_fov(self, aspect: float) -> float:
        """The vertical field of view that shows the video camera's picture, padded to the
        window's aspect (as :func:`fit_to_aspect` pads the background video)."""
        cam = self.camera
        half = np.arctan2(cam.height / 2.0, cam.K[1, 1])
        video_aspect = cam.width / cam.height
        if aspect >= video_aspect or aspect <= 0:
            return float(2.0 * half)
        return float(2.0 * np.arctan(np.tan(half) * video_aspect / aspect))

    def _apply_pending_view(self) -> None:
        view, self._pending_view = self._pending_view, None
        if view is not None:
            self._aim(view)

    def _build_latent(self, run: RunData, anchor: np.ndarray, row: np.ndarray) -> None:
        """The islands in a row along ``row`` centred on ``anchor`` (behind and above the body
        as the video camera sees it)."""
        scene = self.target.scene
        layout = self.layout
        self.islands = Islands.fit(layout.trajectories, anchor=tuple(anchor), axis=tuple(row))
        isl = self.islands
        h = self._handles
        static = self._latent_static
        self._island_labels = island_labels(isl)
        self._labels = [
            scene.add_label(f"/latent/space{k}/label", text, position=tuple(position),
                            font_size_mode="scene", font_scene_height=LABEL_HEIGHT_M,
                            anchor="bottom-center")
            for k, (text, position) in enumerate(zip(self._island_labels.texts,
                                                     self._island_labels.positions,
                                                     strict=True))]
        for k, traj in enumerate(layout.trajectories):
            pts = isl.to_scene(np.full(len(traj), k), traj)
            if layout.from_model and len(pts) >= 2:
                static.append(scene.add_spline_catmull_rom(
                    f"/latent/space{k}/trajectory", pts, color=TRAJECTORY_RGB, thickness=0.006))
            box = scene.add_box(f"/latent/space{k}/box", color=(180, 180, 200),
                                dimensions=(0.9,) * 3, position=tuple(isl.origins[k]),
                                wireframe=True)
            box.on_click(lambda event, k=k: self.pick_ray(k, event.ray_origin,
                                                          event.ray_direction))
            static.append(box)
        if layout.candidates:
            spaces = np.array([c[0] for c in layout.candidates])
            cz = np.stack([c[1] for c in layout.candidates])
            static.append(scene.add_point_cloud(
                "/latent/candidates", isl.to_scene(spaces, cz), colors=CANDIDATE_RGB,
                point_size=0.03, point_shape="diamond"))
        h["links"] = scene.add_line_segments("/links/all", self._link_points(layout.links),
                                             colors=LINK_RGB, thickness=0.006,
                                             visible=bool(layout.links))
        h["lit"] = scene.add_line_segments("/links/lit", self._link_points([(0, 0)]),
                                           colors=LIT_RGB, thickness=0.016, visible=False)
        p = run.n_particles
        h["particles"] = scene.add_point_cloud(
            "/latent/particles", np.zeros((p, 3), np.float32), colors=np.zeros((p, 3), np.uint8),
            point_size=0.026, point_shape="circle")
        self._best_space, best_z = best_particles(run)
        self._best_points = isl.to_scene(self._best_space, best_z)
        h["trail"] = scene.add_line_segments("/latent/trail", np.zeros((1, 2, 3), np.float32),
                                             colors=TRACKED_RGB, thickness=0.012, visible=False)
        h["jump_arrows"] = scene.add_line_segments(
            "/latent/jump_arrows", np.zeros((1, 2, 3), np.float32), colors=LIT_RGB,
            thickness=0.008, visible=False)
        h["picked_point"] = scene.add_icosphere("/latent/picked", radius=0.03, color=PICKED_RGB,
                                                visible=False)

    def _link_points(self, links: list[tuple[int, int]]) -> np.ndarray:
        return link_segments(self.islands, links)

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
            with self.target.atomic():
                h["tracked"].vertices = cones_mesh(self.body, estimate)[0]
                h["tracked"].visible = self.visible["tracked"]
                # over the video the tracked body is an outline, so the truth and the person
                # in the video show through it
                h["tracked"].wireframe = self.view_name == "camera"
                if run.truth is not None:
                    h["truth"].vertices = cones_mesh(self.body, run.truth[t])[0]
                    h["truth"].visible = self.visible["truth"]
                if "camera" in h:
                    # the frustum's picture, except in the camera view, where the video is the
                    # background behind the bodies instead of a plane in front of them
                    in_camera = self.view_name == "camera"
                    if not in_camera:
                        h["camera"].image = self._preview(t)
                    h["camera"].visible = self.visible["camera"] and not in_camera
                self._show_video_background(t)
                self.overlay_image = self._overlay(t)
                self._show_particles(run, t)
                self._show_trail(t)
                self._show_compared(t)
                if h["jump_arrows"].visible:   # a live stage's arrows, not this frame's
                    h["jump_arrows"].visible = False
            for callback in self._listeners:
                callback(t)
        self.target.flush()

    def _show_labels(self) -> None:
        """The islands' names at this view's size (:func:`app.layout.label_height`: they
        never overlap there), hidden with the islands or where they would be unreadable."""
        height = self._label_heights.get(self.view_name, LABEL_HEIGHT_M)
        for label in self._labels:
            if height > 0 and label.font_scene_height != height:
                label.font_scene_height = height
            label.visible = self._on("latent") and height > 0

    def _on(self, layer: str) -> bool:
        """Whether a layer is drawn: chosen by the user, and not hidden by the full-window
        video (which shows the bodies over the video only)."""
        if self.full_window and layer in ("latent", "particles", "links", "trail"):
            return False
        if layer in ("particles", "links", "trail"):
            return self.visible[layer] and self.visible["latent"]
        return self.visible[layer]

    def _show_video_background(self, t: int) -> None:
        """In the camera view, the video frame fills the window behind the scene (padded to the
        window's shape, so it lines up with the bodies seen through the same camera)."""
        on = self.view_name == "camera" and self.video is not None and self.visible["camera"]
        if on:
            aspect = (float(self.target.camera.aspect)
                      if isinstance(self.target, viser.ClientHandle) else 0.0)
            image = self.video.image(min(t, self.video.n_frames - 1))
            if aspect > 0:
                image = fit_to_aspect(image, aspect)
            self.target.scene.set_background_image(image, format="jpeg", jpeg_quality=85)
            self._background_on = True
        elif self._background_on:
            self.target.scene.set_background_image(None)
            self._background_on = False

    def set_full_window(self, on: bool) -> None:
        """The coach's full-window video: the camera view, with only the bodies over it."""
        with self.lock:
            self.full_window = on
            for node in self._latent_static:
                node.visible = self._on("latent")
            self._show_labels()
            if "ground" in self._handles:
                self._handles["ground"].visible = not on
        self.set_view("camera" if on else "body")

    def _overlay(self, t: int) -> np.ndarray:
        """The video frame with the bodies drawn over it: the truth filled, the tracked body
        and the compared runs' as outlines, so neither hides the other."""
        if self.video is None or self.camera is None:
            return self._preview(t)
        image = self.video.image(min(t, self.video.n_frames - 1))
        scale = OVERLAY_WIDTH / image.shape[1]
        image = cv2.resize(image, (OVERLAY_WIDTH, round(image.shape[0] * scale)),
                           interpolation=cv2.INTER_AREA)
        bodies = []
        if self.run.truth is not None and self.visible["truth"]:
            bodies.append((self.run.truth[t], TRUTH_RGB, 0.5, 1))
        for other, rgb in zip(self.compared, COMPARE_RGB, strict=False):
            bodies.append((other.arrays["estimate_markers"][min(t, other.n_frames - 1)], rgb,
                           0.0, 2))
        if self.visible["tracked"]:
            bodies.append((self.run.arrays["estimate_markers"][t], TRACKED_RGB, 0.0, 2))
        return draw_bodies(image, self.camera, self.body, bodies,
                           scale=image.shape[1] / self.camera.width)

    # -- compared runs ------------------------------------------------------------------------

    def set_compared(self, run_ids: list[str]) -> list[RunData]:
        """Show other runs (of the same capture) beside this one: each one's tracked body in
        its own colour (:data:`COMPARE_RGB`) and its particles in a row of islands of its own
        model above this run's. Returns the runs shown."""
        with self.lock:
            scene = self.target.scene
            for nodes in self._compare_nodes:
                for node in nodes["static"] + [nodes["body"], nodes["particles"]]:
                    node.remove()
            self._compare_nodes = []
            self.compared = [self.registry.run(rid) for rid in run_ids
                             if self.run is not None and rid != self.run.id]
            self.compared = self.compared[:len(COMPARE_RGB)]
            faces = self._handles["tracked"].faces
            zero = np.zeros((faces.max() + 1, 3), np.float32)
            for i, other in enumerate(self.compared):
                rgb = COMPARE_RGB[i]
                layout = model_layout(other)
                anchor = self._latent_anchor + np.array([0.0, 1.25 * (i + 1), 0.0])
                islands = Islands.fit(layout.trajectories, anchor=tuple(anchor),
                                      axis=tuple(self._latent_row))
                static = []
                for k, traj in enumerate(layout.trajectories):
                    pts = islands.to_scene(np.full(len(traj), k), traj)
                    if layout.from_model and len(pts) >= 2:
                        static.append(scene.add_spline_catmull_rom(
                            f"/compare/{i}/space{k}/trajectory", pts, color=TRAJECTORY_RGB,
                            thickness=0.004))
                    static.append(scene.add_box(
                        f"/compare/{i}/space{k}/box", color=rgb, dimensions=(0.9,) * 3,
                        position=tuple(islands.origins[k]), wireframe=True))
                static.append(scene.add_label(
                    f"/compare/{i}/label", f"{other.id} ({other.header.get('method')})",
                    position=tuple(islands.origins[0] + (-0.45, 0.55, 0.0))))
                p = other.n_particles
                particles = scene.add_point_cloud(
                    f"/compare/{i}/particles", np.zeros((p, 3), np.float32),
                    colors=np.zeros((p, 3), np.uint8), point_size=0.022, point_shape="circle")
                # see-through, so the selected run's body shows where the two differ
                body = scene.add_mesh_simple(f"/compare/{i}/body", zero, faces, color=rgb,
                                             opacity=0.5)
                self._compare_nodes.append({"static": static, "body": body,
                                            "particles": particles, "islands": islands})
            compared = list(self.compared)
        self.show_frame(self.frame)
        return compared

    def _show_compared(self, t: int) -> None:
        for other, nodes in zip(self.compared, self._compare_nodes, strict=True):
            u = min(t, other.n_frames - 1)
            a = other.arrays
            nodes["body"].vertices = cones_mesh(self.body, a["estimate_markers"][u])[0]
            nodes["body"].visible = self.visible["tracked"]
            nodes["body"].wireframe = self.view_name == "camera"
            nodes["particles"].points = nodes["islands"].to_scene(a["particles_space"][u],
                                                                  a["particles_z"][u])
            nodes["particles"].colors = weight_colors(a["particles_weight"][u])
            nodes["particles"].visible = self._on("particles")
            for node in nodes["static"]:
                node.visible = self._on("latent")

    def _show_particles(self, run: RunData, t: int) -> None:
        h = self._handles
        a = run.arrays
        space = a["particles_space"][t]
        h["particles"].points = self.islands.to_scene(space, a["particles_z"][t])
        h["particles"].colors = weight_colors(a["particles_weight"][t])
        h["particles"].visible = self._on("particles")
        h["links"].visible = self._on("links") and bool(self.layout.links)
        jumps = a["jumps"][t]
        src, dst = np.nonzero(jumps * (1 - np.eye(len(jumps), dtype=jumps.dtype)))
        if len(src) and self._on("links"):
            self._replace_lines("lit", self._link_points(list(zip(src.tolist(), dst.tolist(),
                                                                  strict=True))),
                                LIT_RGB, 0.016)
        else:
            h["lit"].visible = False

    def _replace_lines(self, key: str, points: np.ndarray, colors, thickness: float) -> None:
        """Redraw a line-segment node with new segments by replacing it: the viser client
        draws updated per-vertex colours of an existing node white."""
        node = self._handles[key]
        name = node.name
        node.remove()
        self._handles[key] = self.target.scene.add_line_segments(
            name, points, colors=colors, thickness=thickness)

    def trail_segments(self, t: int) -> np.ndarray:
        """(S, 2, 3) scene segments of the estimate's latent trail up to frame t."""
        return trail_segments(self._best_points, self._best_space, t, TRAIL_FRAMES)

    def _show_trail(self, t: int) -> None:
        trail = self._handles["trail"]
        segments = self.trail_segments(t)
        on = self._on("trail") and len(segments) > 0
        if on:
            self._replace_lines("trail", segments, trail_colors(len(segments)), 0.012)
        else:
            trail.visible = False

    def set_layer(self, layer: str, on: bool) -> None:
        """Show or hide one layer (names in :data:`LAYERS`) and redraw the frame."""
        if layer not in LAYERS:
            raise KeyError(f"unknown layer {layer!r}")
        with self.lock:
            self.visible[layer] = on
            for node in self._latent_static:
                node.visible = self._on("latent")
            self._show_labels()
            frame = self.frame
        self.show_frame(frame)

    # -- picking ----------------------------------------------------------------------------

    def pick_ray(self, space: int, origin, direction) -> Pick:
        """Pick, in island ``space``, the learned latent point or current particle nearest the
        click ray, and show its decoded pose beside the tracked body."""
        with self.lock:
            run, t = self.run, self.frame
            kind, index, z = pick_in_island(self.islands, space, self.layout.trajectories[space],
                                            run.arrays["particles_space"][t],
                                            run.arrays["particles_z"][t], origin, direction)
            return self.pick(space, z, kind, index)

    def pick(self, space: int, z: np.ndarray, kind: str = "latent point", index: int = -1) -> Pick:
        """Show the pose latent point z (d,) of ``space`` decodes to, as a third body placed
        one metre to the side of the tracked body at the current frame."""
        with self.lock:
            run, t = self.run, self.frame
            z = np.asarray(z, dtype=np.float64).reshape(-1)
            model = self.layout.model
            pose = markers = None
            if model is not None:
                pose = np.asarray(model.decode(np.array([space]), z[None]))[0]
                ground = run.arrays["estimate_ground"][t] + side_offset_mm(self.camera)
                markers = model.spec.markers(pose[None], ground[None],
                                             np.array([run.arrays["estimate_heading"][t]]))[0]
            self.picked = Pick(space, index, kind, z, pose, markers)
            h = self._handles
            with self.target.atomic():
                h["picked_point"].position = tuple(self.islands.to_scene(np.array([space]),
                                                                          z[None])[0])
                h["picked_point"].visible = True
                if markers is not None:
                    h["picked"].vertices = cones_mesh(self.body, markers)[0]
                    h["picked"].visible = True
                    h["picked_label"].text = "picked: " + self.picked.describe()
                    h["picked_label"].position = tuple(markers[2] * MM + (0.0, 0.35, 0.0))
                    h["picked_label"].visible = True
            picked = self.picked
        self.target.flush()
        for callback in self._pick_listeners:
            callback(picked)
        return picked

    def clear_pick(self) -> None:
        with self.lock:
            self.picked = None
            for name in ("picked", "picked_label", "picked_point"):
                self._handles[name].visible = False
        self.target.flush()
        for callback in self._pick_listeners:
            callback(None)

    # -- live filter ------------------------------------------------------------------------

    def show_live(self, frame: int, space: np.ndarray, z: np.ndarray, weights: np.ndarray,
                  markers: np.ndarray, arrows: np.ndarray | None = None) -> None:
        """Draw the live filter's particles after a stage, and its best particle's body, over
        the run's frame ``frame`` (video, truth); ``arrows`` (S, 2, 3) are the segments of the
        inter-transition's jumps (none: hidden)."""
        self.show_frame(frame)
        with self.lock:
            h = self._handles
            with self.target.atomic():
                h["particles"].points = self.islands.to_scene(space, z)
                h["particles"].colors = weight_colors(weights)
                h["tracked"].vertices = cones_mesh(self.body, markers[int(np.argmax(weights))])[0]
                h["lit"].visible = False   # the recorded run's jumps, not the live filter's
                if arrows is not None and len(arrows):
                    self._replace_lines("jump_arrows", arrows, LIT_RGB, 0.008)
                else:
                    h["jump_arrows"].visible = False
        self.target.flush()
