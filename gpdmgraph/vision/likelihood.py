"""Edge + bidirectional silhouette log-likelihood of many poses at once (HumanEva baseline).

For P poses (markers (P, 15, 3) mm) the 10 cones are projected to image trapezoids: the cone's
axis between its two projected end points (markers, the calves ending at the soles), with
half-widths ``f * r / depth`` at each end (for the elliptical torso, ``r`` is its outline's
half-width seen from the camera). Three costs, each a mean in [0, 1] (Deutscher and
Reid; Sigal, Balan and Black 2010):

* edge: ``(1 - e)^2`` averaged over points on each trapezoid's two long sides, read off the
  blurred edge map;
* model outside the foreground: ``1 - fg`` averaged over points filling each trapezoid (area
  weighted), read off a blurred foreground;
* foreground not covered by the model: the share of a grid sample of foreground pixels that lie
  in no trapezoid, with a soft margin of ``coverage_margin_px`` so the cost changes smoothly.
  Here the lower arms reach on over the hands (``BodyModel.hand_fraction``): a hand explains the
  foreground it covers (from behind the torso it is often all the image shows of a far arm),
  but the wrist's bend is not modelled, so the hands' edges and overlap with the background are
  not scored.

A fourth, ground contact, pins the depth (:func:`likelihood_terms`). ``log p = -(edge_weight *
edge + outside_weight * outside + uncovered_weight * uncovered + ground_weight * ground)``.

The cones are projected with numpy for all poses at once (float32); the costs are then computed
pose by pose by a compiled kernel (:mod:`gpdmgraph.vision.cone_costs`), reading the
observation's precomputed maps: at 1000 poses that is about 5 times faster than the same
arithmetic over (P, 10, samples) arrays, whose temporaries did not fit the cache.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from gpdmgraph.validate import check_int, check_number
from gpdmgraph.vision.body import CONE_MARKERS, BodyModel
from gpdmgraph.vision.camera import Camera
from gpdmgraph.vision.observe import Observation


@dataclass(frozen=True)
class LikelihoodSettings:
    """Weights and sample counts of the likelihood; saved with every run."""

    edge_weight: float = 12.0
    """Log-likelihood per unit of edge cost (mean ``(1 - edge)^2`` on the cones' sides)."""
    outside_weight: float = 12.0
    """Log-likelihood per unit of model area lying outside the foreground."""
    uncovered_weight: float = 12.0
    """Log-likelihood per unit of foreground area the model leaves uncovered."""
    edge_samples: int = 8
    """Points sampled along each of a cone's two projected sides."""
    fill_along: int = 5
    """Rows of points filling each cone's projection, along its axis."""
    fill_across: int = 3
    """Points per row filling each cone's projection, across its axis."""
    ground_weight: float = 12.0
    """Log-likelihood per unit of ground-contact cost (how far, as a share of
    ``ground_cap_px``, the nearer sole lies from where the silhouette meets the floor)."""
    ground_cap_px: float = 20.0
    """Sole-to-floor-contact distance (px) at which the ground-contact cost saturates."""
    coverage_margin_px: float = 2.0
    """Width (px) of the soft boundary in the coverage test: a foreground point this far inside
    a cone counts fully covered, this far outside not at all."""

    def __post_init__(self) -> None:
        """Refuse settings the compiled kernels cannot take (they come from run files too)."""
        for f in fields(self):
            name, value = f"likelihood.{f.name}", getattr(self, f.name)
            if f.type == "int":
                check_int(value, name, low=1, high=64)
            elif f.name in ("ground_cap_px", "coverage_margin_px"):
                check_number(value, name, low=0.0, low_open=True, high=1e4)
            else:
                check_number(value, name, low=0.0, high=1e6)


@dataclass(frozen=True)
class ProjectedCones:
    """The 10 cones of P poses in the image (all float32, px)."""

    start: np.ndarray   # (P, 10, 2)
    end: np.ndarray     # (P, 10, 2) (the calves' ends are the soles)
    axis: np.ndarray    # (P, 10, 2) unit direction start -> end
    length: np.ndarray  # (P, 10)
    r0: np.ndarray      # (P, 10) half-width at the start
    r1: np.ndarray      # (P, 10) half-width at the end
    depth: np.ndarray   # (P, 10) mean camera depth (mm) of the cone's two ends
    hands: np.ndarray   # (P, 2, 2) the left and right hand tips

    @property
    def normal(self) -> np.ndarray:
        return np.stack([-self.axis[..., 1], self.axis[..., 0]], axis=-1)

    def corners(self) -> np.ndarray:
        """(P, 10, 4, 2) px corners of each cone's trapezoid, going round it."""
        n = self.normal
        side0, side1 = self.r0[..., None] * n, self.r1[..., None] * n
        return np.stack([self.start + side0, self.end + side1, self.end - side1,
                         self.start - side0], axis=-2)


def project_cones(markers: np.ndarray, camera: Camera, body: BodyModel) -> ProjectedCones:
    """Project the cones of markers (P, 15, 3) mm to image trapezoids.

    Compiled pose by pose (:mod:`gpdmgraph.vision.cone_projection`: the same bits as
    :func:`project_cones_numpy`, which a camera with lens distortion still takes)."""
    if np.any(camera.dist):
        return project_cones_numpy(markers, camera, body)
    from gpdmgraph.vision.cone_projection import (
        camera_points,
        project_cone_arrays,
        torso_half_widths,
    )

    m = body.cone_points(np.reshape(markers, (-1, 15, 3)), np.float32)
    cam = camera_points(m, camera.R, camera.t)   # camera.to_camera(m), bit for bit
    f = np.float32(camera.focal)
    torso = np.ascontiguousarray(torso_half_widths(body, cam), dtype=np.float32)
    focal_radii = np.ascontiguousarray(f * body.radii.astype(np.float32))
    n = len(cam)
    start, end, axis = (np.empty((n, 10, 2), np.float32) for _ in range(3))
    length, r0, r1, depth = (np.empty((n, 10), np.float32) for _ in range(4))
    hands = np.empty((n, 2, 2), np.float32)
    K = camera.K
    project_cone_arrays(cam, torso, focal_radii, f, np.float32(body.hand_fraction),
                        float(K[0, 0]), float(K[0, 2]), float(K[1, 1]), float(K[1, 2]),
                        start, end, axis, length, r0, r1, depth, hands)
    return ProjectedCones(start, end, axis, length, r0, r1, depth, hands)


def project_cones_numpy(markers: np.ndarray, camera: Camera, body: BodyModel) -> ProjectedCones:
    """:func:`project_cones` in numpy alone, for any camera (the compiled version's
    reference)."""
    m = body.cone_points(np.reshape(markers, (-1, 15, 3)), np.float32)
    cam = camera.to_camera(m)
    pix = camera.project_camera(cam)
    depth = np.maximum(cam[..., 2], np.float32(1.0))
    a = pix[:, CONE_MARKERS[:, 0]]
    b = pix[:, CONE_MARKERS[:, 1]]
    f = np.float32(camera.focal)
    r0 = f * body.radii[:, 0].astype(np.float32) / depth[:, CONE_MARKERS[:, 0]]
    r1 = f * body.radii[:, 1].astype(np.float32) / depth[:, CONE_MARKERS[:, 1]]
    torso = f * body.torso_half_widths(cam) / depth[:, CONE_MARKERS[0]]   # (P, 2) elliptical
    r0[:, 0], r1[:, 0] = torso[:, 0], torso[:, 1]
    d = b - a
    length = np.sqrt((d * d).sum(axis=-1))
    length = np.maximum(length, np.float32(1e-3))
    mean_depth = 0.5 * (depth[:, CONE_MARKERS[:, 0]] + depth[:, CONE_MARKERS[:, 1]])
    hands = camera.project_camera(body.hand_tips(cam))
    return ProjectedCones(a, b, d / length[..., None], length, r0, r1, mean_depth, hands)


def likelihood_terms(markers: np.ndarray, observation: Observation, camera: Camera,
                     body: BodyModel, settings: LikelihoodSettings = LikelihoodSettings()
                     ) -> dict[str, np.ndarray]:
    """The four costs (P,) float32 each in [0, 1]: ``edge``, ``outside``, ``uncovered``,
    ``ground`` (computed pose by pose by :func:`~gpdmgraph.vision.cone_costs.cone_costs`)."""
    from gpdmgraph.vision.cone_costs import cone_costs  # numba loads on first use

    cones = project_cones(markers, camera, body)
    k, na, nc = settings.edge_samples, settings.fill_along, settings.fill_across
    t_edge = ((np.arange(k) + 0.5) / k).astype(np.float32)
    t_fill = np.repeat((np.arange(na) + 0.5) / na, nc).astype(np.float32)
    s_fill = np.tile((np.arange(nc) + 0.5) / nc * 2.0 - 1.0, na).astype(np.float32)
    f32 = [np.ascontiguousarray(a, np.float32) for a in (
        cones.start, cones.end, cones.axis, cones.length, cones.r0, cones.r1, cones.depth,
        cones.hands, observation.edges_padded, observation.fg_soft, observation.floor_px,
        observation.fg_points[:, 0], observation.fg_points[:, 1])]
    costs = cone_costs(*f32, t_edge, t_fill, s_fill,
                       np.float32(0.5 / settings.coverage_margin_px),
                       np.float32(settings.ground_cap_px))
    return {"edge": costs[:, 0], "outside": costs[:, 1], "uncovered": costs[:, 2],
            "ground": costs[:, 3]}


def warm_up() -> None:
    """Load (or, the first time on a machine, compile) the cost kernel: call it before timing.
    Scores one pose on a blank 8 x 8 frame."""
    blank = Observation.from_maps(np.zeros((8, 8), bool), np.zeros((8, 8), np.float32))
    camera = Camera(8, 8, 30.0, np.array([[8.0, 0, 4], [0, 8.0, 4], [0, 0, 1]]), np.eye(3),
                    np.array([0.0, 0.0, 5000.0]))
    markers = np.random.default_rng(0).normal(0.0, 300.0, (1, 15, 3))
    likelihood_terms(markers, blank, camera, BodyModel.from_markers(markers))


def log_likelihood(markers: np.ndarray, observation: Observation, camera: Camera,
                   body: BodyModel, settings: LikelihoodSettings = LikelihoodSettings()
                   ) -> np.ndarray:
    """(P,) float64 log-likelihood (up to a constant) of poses given by markers (P, 15, 3) mm."""
    terms = likelihood_terms(markers, observation, camera, body, settings)
    total = (settings.edge_weight * terms["edge"].astype(np.float64)
             + settings.outside_weight * terms["outside"]
             + settings.uncovered_weight * terms["uncovered"]
             + settings.ground_weight * terms["ground"])
    return -total
