"""One tracking job end to end: open a bundle, load a model, run the filter, save the run.

Shared by ``gpdmgraph track``, the tracking experiment and the app's background jobs, so that
all of them track the same way.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gpdmgraph.errors import BundleError, InputError
from gpdmgraph.motion.features import RootStart
from gpdmgraph.track.filter import ParticleFilter, true_poses
from gpdmgraph.track.run import TrackingRun
from gpdmgraph.track.sanity import TruthReplay
from gpdmgraph.track.settings import FilterSettings
from gpdmgraph.validate import check_number, load_json
from gpdmgraph.vision.bundle import CaptureBundle

METHODS = ("graph", "gpdm", "switching", "truth")
"""``truth`` is the sanity mode: the capture's true poses replayed as the only dynamics."""


@dataclass(frozen=True)
class InitialPose:
    """A user's first-frame pose vector (D,) and root, for a capture without truth."""

    pose: np.ndarray
    root: RootStart

    @classmethod
    def load(cls, path: str | Path) -> InitialPose:
        """From JSON ``{"pose": [D numbers], "ground": [x, z], "heading": rad}``."""
        path = Path(path)
        data = load_json(path, max_bytes=1 << 20)
        if not isinstance(data, dict) or not {"pose", "ground", "heading"} <= set(data):
            raise InputError("initial pose must be a JSON object with 'pose', 'ground' [x, z] "
                             "and 'heading'", path)
        pose, ground = data["pose"], data["ground"]
        if not isinstance(pose, list) or not pose:
            raise InputError("field 'pose' must be a non-empty list of numbers", path)
        if not isinstance(ground, list) or len(ground) != 2:
            raise InputError("field 'ground' must be [x, z] in mm", path)
        values = [check_number(v, f"field 'pose[{i}]'", path=path) for i, v in enumerate(pose)]
        x, z = (check_number(v, "field 'ground'", path=path) for v in ground)
        heading = check_number(data["heading"], "field 'heading'", path=path)
        return cls(np.array(values), RootStart(x, z, heading))


def make_dynamics(model_path: str | Path | None, method: str, bundle: CaptureBundle):
    """The DynamicsModel for a method: a loaded model (graph, gpdm, switching) or the sanity
    replay of the bundle's true poses (truth, in the model's pose layout when one is given)."""
    if method not in METHODS:
        raise InputError(f"unknown method {method!r}; known: {', '.join(METHODS)}")
    if method == "truth":
        if bundle.truth is None:
            raise BundleError("the sanity method 'truth' needs truth.npz", bundle.path)
        if model_path is not None:
            spec = _load(model_path).spec
        else:
            from gpdmgraph.motion.features import FeatureSpec

            if "features_keep" not in bundle.truth.extra:
                raise BundleError("truth.npz has no feature spec; give --model", bundle.path)
            spec = FeatureSpec.from_arrays(bundle.truth.extra)
        poses = true_poses(bundle.truth, spec)
        if poses is None:
            raise BundleError("truth.npz has no pose vectors for the sanity method", bundle.path)
        return TruthReplay(spec, poses)
    if model_path is None:
        raise InputError(f"method {method!r} needs --model")
    from gpdmgraph.graph import dynamics_for

    return dynamics_for(_load(model_path), method)


def _load(path: str | Path):
    from gpdmgraph.graph.io import load_model

    return load_model(path)


def track_bundle(bundle_path: str | Path, model_path: str | Path | None, method: str,
                 settings: FilterSettings, seed: int, out: str | Path | None = None,
                 initial: InitialPose | None = None,
                 progress: Callable[[int], None] | None = None) -> TrackingRun:
    """Track a capture bundle and (when ``out`` is given) save the run files."""
    with CaptureBundle.open(bundle_path) as bundle:
        dynamics = make_dynamics(model_path, method, bundle)
        if initial is None and bundle.truth is None:
            raise BundleError("the capture has no truth.npz: give an initial pose "
                              "(--init-pose)", bundle.path)
        with ParticleFilter(dynamics, bundle, bundle.camera, settings=settings,
                            rng=np.random.default_rng(seed)) as pf:
            if initial is not None:
                pf.init(initial.pose, initial.root)
            else:
                pf.init()
            run = pf.run(progress=progress, method=method, seed=seed, bundle=str(bundle_path),
                         model_path="" if model_path is None else str(model_path))
    if out is not None:
        run.save(out)
    return run


def track_result(run: TrackingRun) -> dict[str, Any]:
    """The ``gpdmgraph track`` JSON result of a run."""
    result: dict[str, Any] = {"method": run.header["method"], "frames": run.n_frames,
                              "particles": run.header["particles"],
                              "seconds": round(run.seconds, 3), "fps": round(run.fps, 2)}
    if run.has_truth:
        result["mean_error_mm"] = float(run["error_mm"].mean())
    return result
