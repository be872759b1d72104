"""Likelihood: the true pose beats perturbed ones on a rendered walk; smooth in the root."""

from __future__ import annotations

import numpy as np
import pytest
from vision_fixtures import walk_body, walk_bundle

from gpdmgraph.errors import InputError
from gpdmgraph.motion.rotations import turn_limbs
from gpdmgraph.vision.bundle import CaptureBundle
from gpdmgraph.vision.likelihood import LikelihoodSettings, likelihood_terms, log_likelihood

# limb: (joint it turns about, marker indices that move with it)
LIMBS = {"lupperarm": (3, [4, 5]), "llowerarm": (4, [5]), "rupperarm": (6, [7, 8]),
         "rlowerarm": (7, [8]), "lthigh": (9, [10, 11]), "lcalf": (10, [11]),
         "rthigh": (12, [13, 14]), "rcalf": (13, [14])}


def _limb_variants(markers: np.ndarray, eye: np.ndarray) -> np.ndarray:
    """Each limb turned by +-20 degrees about its joint, across the line of sight."""
    return turn_limbs(markers, LIMBS.values(), eye)


def _turn_wins(azimuth_deg: float, seed: int = 0) -> np.ndarray:
    """(frames, 16) whether the true pose out-scores each turned limb, every third frame of the
    walk rendered from ``azimuth_deg`` with ``seed``."""
    bundle = CaptureBundle.open(walk_bundle(seed=seed, azimuth_deg=azimuth_deg))
    body, camera = walk_body(), bundle.camera
    wins = []
    for t in range(0, 150, 3):
        truth = bundle.truth.markers[t]
        poses = np.concatenate([truth[None], _limb_variants(truth, camera.center)])
        ll = log_likelihood(poses, bundle.observation(t), camera, body)
        wins.append(ll[0] > ll[1:])
    return np.array(wins)


def test_true_pose_beats_every_turned_limb_seen_along_the_walk():
    # looking along the path (as each of HumanEva's cameras sees a subject walking its circle at
    # some point) every one of the 16 turns changes the image: the truth beats all of them.
    # Three renders (their own background texture and sensor noise): 0.98, 0.96 and 0.94
    # measured; the misses are a swinging calf the ground term prefers turned, and lower arms
    # within 0.04 log units of the truth
    wins = np.concatenate([_turn_wins(90.0, seed) for seed in (0, 1, 2)])
    assert wins.all(axis=1).mean() >= 0.95     # 0.96 measured over the 150 frames
    assert wins.mean() >= 0.99


def test_true_pose_beats_turned_limbs_from_the_default_camera():
    wins = _turn_wins(30.0)
    assert wins.mean() >= 0.95                 # per (frame, limb, direction): 0.968 measured
    # every limb at once: 0.72 measured. From this diagonal view the far forearm passes behind
    # the torso, where a 20 degree turn changes a few dozen pixels of the image or none
    # (benchmarks/limb_turns.py counts them), so no image likelihood can rank those turns
    assert wins.all(axis=1).mean() >= 0.68
    # the near-side (right) limbs: 0.995 measured
    near = [2 * i + k for i, name in enumerate(LIMBS) for k in (0, 1) if name[0] == "r"]
    assert wins[:, near].mean() >= 0.98


def test_score_falls_off_smoothly_with_the_root_offset():
    bundle = CaptureBundle.open(walk_bundle())
    body, camera = walk_body(), bundle.camera
    offsets = np.arange(-400.0, 401.0, 20.0)
    for t in (20, 75, 130):
        obs = bundle.observation(t)
        truth = bundle.truth.markers[t]
        for axis in (0, 2):
            shift = np.zeros((len(offsets), 1, 3))
            shift[:, 0, axis] = offsets
            ll = log_likelihood(truth[None] + shift, obs, camera, body)
            best = offsets[np.argmax(ll)]
            assert abs(best) <= 40.0
            near, far = np.abs(offsets) <= 60, np.abs(offsets) >= 300
            assert ll[near].min() > ll[far].max()
            # smooth: no step between neighbouring offsets is a large part of the whole range
            assert np.abs(np.diff(ll)).max() < 0.25 * (ll.max() - ll.min())
            # monotone on each side, up to small wiggles, out to 300 mm (beyond, the body has
            # left the silhouette and the score is a plateau: the test above bounds it)
            inner = np.abs(offsets) <= 300
            left = np.diff(ll[inner & (offsets <= best)])
            right = np.diff(ll[inner & (offsets >= best)])
            assert (left > -0.05 * np.ptp(ll)).all() and (right < 0.05 * np.ptp(ll)).all()


def test_batch_equals_one_by_one_and_stays_finite():
    bundle = CaptureBundle.open(walk_bundle())
    body, camera = walk_body(), bundle.camera
    obs = bundle.observation(40)
    rng = np.random.default_rng(0)
    poses = bundle.truth.markers[40][None] + rng.normal(0, 40, (70, 15, 3))
    poses[5] = camera.center            # a pose collapsed onto the camera
    poses[6] += 1e5                      # and one far out of view
    batch = log_likelihood(poses, obs, camera, body)
    assert batch.shape == (70,) and np.isfinite(batch).all()
    single = np.array([log_likelihood(p[None], obs, camera, body)[0] for p in poses[:10]])
    np.testing.assert_allclose(batch[:10], single, rtol=1e-5, atol=1e-5)
    terms = likelihood_terms(poses, obs, camera, body)
    for value in terms.values():
        assert value.shape == (70,) and (value >= -1e-6).all() and (value <= 1 + 1e-6).all()
    assert terms["uncovered"][6] == 1.0 and terms["outside"][6] > 0.99



@pytest.mark.filterwarnings("ignore:invalid value encountered in cast")  # the reference
def test_compiled_costs_equal_the_numpy_reference():
    # the kernel scores pose by pose what the numpy reference computes over all poses at once,
    # in the same float32 operations: the sample points, pixel reads and occlusions agree, the
    # sums differ in order only
    from dataclasses import replace

    from reference_likelihood import reference_terms

    from gpdmgraph.vision.observe import Observation

    bundle = CaptureBundle.open(walk_bundle())
    body, camera = walk_body(), bundle.camera
    rng = np.random.default_rng(4)
    other = replace(LikelihoodSettings(), edge_samples=5, fill_along=4, fill_across=2,
                    coverage_margin_px=3.5, ground_cap_px=11.0)
    blank = Observation.from_maps(np.zeros((480, 640), bool), np.zeros((480, 640), np.float32))
    for frame, settings in ((10, LikelihoodSettings()), (75, other), (140, LikelihoodSettings())):
        obs = bundle.observation(frame)
        poses = bundle.truth.markers[frame][None] + rng.normal(0, 50, (400, 15, 3))
        poses[0] = bundle.truth.markers[frame]
        poses[5] = camera.center            # collapsed onto the camera
        poses[6] += 1e5                      # far out of view
        poses[7] -= np.array([0.0, 0.0, 4e4])  # behind the camera
        for observation in (obs, blank):
            fast = likelihood_terms(poses, observation, camera, body, settings)
            slow = reference_terms(poses, observation, camera, body, settings)
            for name in slow:
                assert fast[name].dtype == np.float32 and fast[name].shape == (400,)
                np.testing.assert_allclose(fast[name], slow[name], rtol=0, atol=2e-6,
                                           err_msg=f"{name}, frame {frame}")


@pytest.mark.parametrize(("change", "field"), [
    ({"fill_along": 0}, "likelihood.fill_along"),
    ({"edge_samples": True}, "likelihood.edge_samples"),
    ({"fill_across": 2.5}, "likelihood.fill_across"),
    ({"coverage_margin_px": 0.0}, "likelihood.coverage_margin_px"),
    ({"edge_weight": float("nan")}, "likelihood.edge_weight"),
    ({"ground_weight": -1.0}, "likelihood.ground_weight"),
])
def test_settings_the_kernels_cannot_take_are_refused_by_name(change, field):
    """A run file's settings reach the compiled kernels: a zero count would divide by zero."""
    with pytest.raises(InputError, match=field):
        LikelihoodSettings(**change)
    assert LikelihoodSettings(ground_weight=0.0).ground_weight == 0.0
