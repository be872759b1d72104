"""Step-through mode: the particle filter run live on a run's capture, one stage at a time.

The filter is rebuilt from the run's own model, capture bundle, method and settings, so each
stage (the filter's :data:`~gpdmgraph.track.filter.STAGES`: likelihood, resampling,
inter_transition, intra_transition, mapping) can be watched redrawing the particles in the
latent islands. It starts from the capture's true first pose, or, for a capture without truth,
from a pose the user picks: a training frame of the model or a clicked latent point. The root
(ground position, heading) of a picked pose is fitted to the first frame's true markers, or to
the run's own first estimate without truth.
"""

from __future__ import annotations

import threading

import numpy as np

from app.explain import StageExplanation, explain_frame, explain_stage, jump_arrows
from app.runs import RunData
from app.scene import SceneView
from gpdmgraph.errors import InputError
from gpdmgraph.track.filter import STAGES

MAX_ARROWS = 300
"""At most this many jump arrows are drawn (the first particles that jumped)."""


class LiveStepper:
    """One live filter at a time, over the scene's current run."""

    def __init__(self, scene: SceneView):
        self.scene = scene
        self.lock = threading.Lock()
        self.filter = None
        self.bundle = None
        self.run_id: str | None = None
        self.started_from = ""
        self.last: dict | None = None
        self.state = None
        """The particles after the last stage (the next stage's "before")."""

    def training_poses(self, run: RunData) -> tuple[np.ndarray, list[str]] | None:
        """Every training frame's pose vector (N, D) of the run's model with a label each
        ("space k, frame i"), or None without a readable model."""
        layout = self.scene.layout if self.scene.run is run else None
        model = None if layout is None else layout.model
        if model is None:
            return None
        labels = [f"space {k}, frame {i}" for k, n in enumerate(model.frames_per_space)
                  for i in range(n)]
        return np.asarray(model.training_poses(), dtype=np.float64), labels

    def start(self, run: RunData, seed: int = 0, pose: np.ndarray | None = None,
              training_frame: int | None = None) -> dict:
        """A fresh filter initialised at frame 0 of the run's capture, from the capture's true
        first pose, a given pose vector (D,), or the model's training frame (global index)."""
        from gpdmgraph.track.filter import ParticleFilter, fit_root
        from gpdmgraph.track.session import make_dynamics
        from gpdmgraph.track.settings import FilterSettings
        from gpdmgraph.vision.bundle import CaptureBundle

        if run.bundle_path is None:
            raise InputError(f"run {run.id!r} has no capture bundle on disk to track live")
        started_from = "the true first pose"
        if training_frame is not None:
            training = self.training_poses(run)
            if training is None:
                raise InputError(f"run {run.id!r} has no readable model to take a pose from")
            if not 0 <= training_frame < len(training[1]):
                raise InputError(f"training frame {training_frame} is outside "
                                 f"0..{len(training[1]) - 1}")
            pose = training[0][training_frame]
            started_from = f"training pose ({training[1][training_frame]})"
        elif pose is not None:
            started_from = "the picked pose"
        with self.lock:
            self.close()
            bundle = CaptureBundle.open(run.bundle_path)
            try:
                method = str(run.header.get("method") or "graph")
                dynamics = make_dynamics(run.model_path, method, bundle)
                settings = FilterSettings.from_dict(run.header.get("settings") or {})
                self.filter = ParticleFilter(dynamics, bundle, bundle.camera, settings=settings,
                                             rng=np.random.default_rng(seed))
                root = None
                if pose is not None:
                    pose = np.asarray(pose, dtype=np.float64)
                    at_origin = dynamics.spec.markers(pose[None], np.zeros((1, 2)),
                                                      np.zeros(1))[0]
                    first = run.truth[0] if run.truth is not None else \
                        run.arrays["estimate_markers"][0]
                    root = fit_root(at_origin, first)
                state = self.filter.init(pose=pose, root=root)
            except BaseException:
                if self.filter is not None:
                    self.filter.close()
                bundle.close()
                self.filter = None
                raise
            self.bundle = bundle
            self.run_id = run.id
            self.started_from = started_from
            self.last = self._info(0, "init", 0.0, state)
            self.state = state
        self.scene.show_live(0, state.space, state.z, state.weights, state.markers)
        return self.last

    def _at_space_end(self, state) -> np.ndarray | None:
        """Which particles sit at their space's last frame, before the inter-transition (they
        go on through a link); None for the other stages, or a model that has no spaces (the
        truth replay)."""
        if STAGES[self.filter.stage] != "inter_transition":
            return None
        at_end = getattr(self.filter.model, "at_space_end", None)
        return None if at_end is None else at_end(state.space, state.z)

    def _info(self, frame: int, stage: str, seconds: float, state,
              explanation: StageExplanation | None = None) -> dict:
        w = state.weights
        speed = np.sum(w * state.speed)
        spread = np.sqrt(np.sum(w * (state.speed - speed) ** 2))
        return {"frame": frame, "stage": stage, "ms": 1000.0 * seconds,
                "start": self.started_from, "ess": float(1.0 / np.sum(w * w)),
                "speed": float(speed), "speed_spread": float(spread),
                "explain": explanation or StageExplanation(stage, lines=[
                    f"{len(w)} particles around the start pose"]),
                "state": state}

    def next_stage(self) -> dict:
        """Run the next stage and redraw; returns {frame, stage, ms, start, ess, speed,
        speed_spread, explain, state}: the weighted mean and spread of the particles' speed
        scales, what the stage did (:func:`~app.explain.explain_stage`) and the particles."""
        with self.lock:
            if self.filter is None:
                raise InputError("start the live filter first")
            if self.filter.done:
                raise InputError("the live filter has tracked every frame")
            before = self.state
            at_end = self._at_space_end(before)
            result = self.filter.step_stage()
            state = result.state
            relocated = self.filter.relocated if result.stage == "intra_transition" else None
            explanation = explain_stage(result.stage, before, state, at_end, relocated,
                                        self.filter.settings.relocate_search)
            self.last = self._info(result.frame, result.stage, result.seconds, state,
                                   explanation)
            self.state = state
        arrows = None
        if explanation.jumped is not None and len(explanation.jumped):
            j = explanation.jumped[:MAX_ARROWS]
            islands = self.scene.islands
            arrows = jump_arrows(islands.to_scene(before.space[j], before.z[j]),
                                 islands.to_scene(state.space[j], state.z[j]))
        self.scene.show_live(result.frame, state.space, state.z, state.weights, state.markers,
                             arrows=arrows)
        return self.last

    def finish_frame(self) -> dict:
        """Run the stages left in the current frame (all five from a frame's start) and draw
        the particles once, after the last (``ms``: the stages' total)."""
        with self.lock:
            if self.filter is None:
                raise InputError("start the live filter first")
            if self.filter.done:
                raise InputError("the live filter has tracked every frame")
            first, frame = self.filter.stage, self.filter.frame
            record = self.filter.step()
            state = self.filter.state
            explanation = explain_frame(frame, STAGES[first:], record.ess, record.jumps,
                                        len(state.weights))
            self.last = self._info(frame, "mapping", float(record.stage_seconds[first:].sum()),
                                   state, explanation)
            self.state = state  # the next stage's "before"
        self.scene.show_live(frame, state.space, state.z, state.weights, state.markers)
        return self.last

    def close(self) -> None:
        if self.filter is not None:
            self.filter.close()
        if self.bundle is not None:
            self.bundle.close()
        self.filter = None
        self.bundle = None
