"""Step-through mode: the particle filter run live on a run's capture, one stage at a time.

The filter is rebuilt from the run's own model, capture bundle, method and settings, so each
stage (likelihood, resampling, inter-transition, intra-transition, mapping) can be watched
redrawing the particles in the latent islands.
"""

from __future__ import annotations

import threading

import numpy as np

from app.runs import RunData
from app.scene import SceneView
from gpdmgraph.errors import InputError


class LiveStepper:
    """One live filter at a time, over the scene's current run."""

    def __init__(self, scene: SceneView):
        self.scene = scene
        self.lock = threading.Lock()
        self.filter = None
        self.bundle = None
        self.run_id: str | None = None
        self.last: dict | None = None

    def start(self, run: RunData, seed: int = 0) -> dict:
        """A fresh filter initialised at frame 0 of the run's capture."""
        from gpdmgraph.track.filter import FilterSettings, ParticleFilter
        from gpdmgraph.track.session import make_dynamics
        from gpdmgraph.vision.bundle import CaptureBundle

        if run.bundle_path is None:
            raise InputError(f"run {run.id!r} has no capture bundle on disk to track live")
        with self.lock:
            self.close()
            bundle = CaptureBundle.open(run.bundle_path)
            try:
                method = str(run.header.get("method") or "graph")
                dynamics = make_dynamics(run.model_path, method, bundle)
                settings = FilterSettings.from_dict(run.header.get("settings") or {})
                self.filter = ParticleFilter(dynamics, bundle, bundle.camera, settings=settings,
                                             rng=np.random.default_rng(seed))
                state = self.filter.init()
            except BaseException:
                bundle.close()
                raise
            self.bundle = bundle
            self.run_id = run.id
            self.last = {"frame": 0, "stage": "init", "ms": 0.0}
        self.scene.show_live(0, state.space, state.z, state.weights, state.markers)
        return self.last

    def next_stage(self) -> dict:
        """Run the next stage and redraw; returns {frame, stage, ms}."""
        with self.lock:
            if self.filter is None:
                raise InputError("start the live filter first")
            if self.filter.done:
                raise InputError("the live filter has tracked every frame")
            result = self.filter.step_stage()
            self.last = {"frame": result.frame, "stage": result.stage,
                         "ms": 1000.0 * result.seconds}
            state = result.state
        self.scene.show_live(result.frame, state.space, state.z, state.weights, state.markers)
        return self.last

    def close(self) -> None:
        if self.bundle is not None:
            self.bundle.close()
        self.filter = None
        self.bundle = None
