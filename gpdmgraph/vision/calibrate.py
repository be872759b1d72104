"""Fit the body model to the person in the first frame, where the pose is known.

The 10 cones' radii come as fractions of the skeleton's segment lengths, but people (and their
clothes) differ in girth; a model that is too thin makes the silhouette terms pull the body
towards the camera, where it looks bigger. At initialisation the filter knows the first frame's
pose and root (from the truth, or the pose a user gives), so it fits there, as trackers calibrate
a subject's body before tracking: one scale for every radius (edge and silhouette terms), then the
sole height below the ankles (ground-contact term).
"""

from __future__ import annotations

import numpy as np

from gpdmgraph.vision.body import BodyModel
from gpdmgraph.vision.camera import Camera
from gpdmgraph.vision.likelihood import LikelihoodSettings, likelihood_terms
from gpdmgraph.vision.observe import Observation

RADIUS_SCALES = np.round(np.arange(0.8, 2.01, 0.05), 2)
"""Radius scales tried."""
SOLE_HEIGHTS_MM = np.arange(0.0, 161.0, 5.0)
"""Sole heights below the ankle markers tried (mm)."""


def calibrate_body(body: BodyModel, markers: np.ndarray, observation: Observation,
                   camera: Camera, settings: LikelihoodSettings = LikelihoodSettings()
                   ) -> BodyModel:
    """The body with the radius scale and sole height that best explain one frame of a known
    pose (markers (15, 3) mm, in place in the world)."""
    markers = np.asarray(markers, dtype=float).reshape(1, 15, 3)
    silhouette = []
    for scale in RADIUS_SCALES:
        terms = likelihood_terms(markers, observation, camera, body.scaled(scale), settings)
        silhouette.append(settings.edge_weight * terms["edge"][0]
                          + settings.outside_weight * terms["outside"][0]
                          + settings.uncovered_weight * terms["uncovered"][0])
    scale = float(RADIUS_SCALES[int(np.argmin(silhouette))])
    ground = [likelihood_terms(markers, observation, camera, body.scaled(scale, sole),
                               settings)["ground"][0] for sole in SOLE_HEIGHTS_MM]
    return body.scaled(scale, float(SOLE_HEIGHTS_MM[int(np.argmin(ground))]))
