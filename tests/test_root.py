"""The filter's root: the true velocity terms give the true path of a person who steps and
turns, and the sanity mode follows that person with the soles kept on the floor."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from vision_fixtures import protocol_start

from gpdmgraph.track.evaluate import error_split
from gpdmgraph.track.filter import ParticleFilter
from gpdmgraph.track.sanity import TruthReplay
from gpdmgraph.track.settings import FilterSettings
from gpdmgraph.vision.body import ANKLES, BodyModel
from gpdmgraph.vision.calibrate import calibrate_body

FRAMES = 48
"""The gesture v2 test's first 48 frames: the person turns by 3.3 rad and steps 0.44 m."""


@pytest.fixture(scope="module")
def turning(tmp_path_factory):
    """(motion, spec, observations, camera, truth) of the start of the gesture v2 test."""
    return protocol_start("gesture", FRAMES, tmp_path_factory.mktemp("turn"))[1:]


def test_soles_stop_at_the_floor():
    markers = np.zeros((2, 15, 3))
    markers[:, ANKLES, 1] = [[100.0, 30.0], [60.0, -5.0]]
    body = BodyModel(np.ones((10, 2)), sole_mm=60.0)
    np.testing.assert_allclose(body.cone_points(markers)[:, ANKLES, 1], [[40, 0], [0, 0]])
    np.testing.assert_allclose(body.scaled(2.0).cone_points(markers)[:, ANKLES, 1],
                               [[40, 0], [0, 0]])
    raised = replace(body, floor_mm=20.0)
    np.testing.assert_allclose(raised.cone_points(markers)[:, ANKLES, 1], [[40, 20], [20, 20]])
    below = replace(body, floor_mm=None)
    np.testing.assert_allclose(below.cone_points(markers, np.float32)[:, ANKLES, 1],
                               [[40, -30], [0, -65]])
    untouched = np.delete(np.arange(15), ANKLES)
    np.testing.assert_array_equal(body.cone_points(markers)[:, untouched],
                                  markers[:, untouched])


def test_true_velocity_terms_give_the_true_path_of_a_turning_step(turning):
    motion, spec, _, _, _ = turning
    ground, heading = spec.integrate_root(spec.encode(motion), spec.root_start(motion))
    np.testing.assert_allclose(ground, motion.root_positions[:, [0, 2]], atol=1e-6)
    assert np.ptp(heading) > 3.0                                    # it does turn
    assert np.linalg.norm(ground[-1] - ground[0]) > 400.0           # and step


def _replay(turning, floor: float | None, seed: int) -> tuple[float, float]:
    motion, spec, observations, camera, truth = turning
    poses = spec.encode(motion)
    first = truth.markers[0]
    body = calibrate_body(replace(BodyModel.from_markers(first), floor_mm=floor), first,
                          observations[0], camera)
    with ParticleFilter(TruthReplay(spec, poses), observations, camera, body,
                        FilterSettings(particles=300), np.random.default_rng(seed),
                        truth_markers=truth.markers, truth_poses=poses) as pf:
        pf.init()
        run = pf.run()
    return error_split(run["estimate_markers"], truth.markers)


def test_the_sanity_mode_follows_a_person_who_steps_and_turns(turning):
    """With the true poses the root is all that can go wrong. On the take as captured, soles
    that went below the floor when the person crouched pulled the body away from the camera
    through the ground-contact term (root 39 mm off on average; stopped at the floor, 26-27 mm).
    Levelled (``datasets.load``), the crouch stays above the floor: 24.4-25.8 mm stopped at the
    floor, 25.7-26.4 without (seeds 0-2)."""
    on_floor = np.array([_replay(turning, 0.0, seed) for seed in (0, 1, 2)])
    below = np.array([_replay(turning, None, seed) for seed in (0, 1, 2)])
    assert np.all(on_floor[:, 0] < 36.0), on_floor
    assert np.all(on_floor[:, 1] < 8.0), on_floor                  # the poses are the truth
    assert below[:, 0].mean() - on_floor[:, 0].mean() > 0.0, (on_floor, below)


def test_level_floor_takes_out_a_tilt_of_the_capture_floor():
    """CMU's walking take rises about 19 mm per metre along the walk; levelled, its foot
    contacts lie flat, and tilting the levelled take again by a known slope is undone."""
    from gpdmgraph import datasets
    from gpdmgraph.motion.level import floor_contacts, floor_gradient, level_floor
    from gpdmgraph.motion.rotations import matrix_to_quat, quat_multiply, rotvec_to_matrix

    raw = datasets.load("07_05", 60.0, level=False)
    assert 15.0 < 1000 * floor_gradient(floor_contacts(raw))[1] < 25.0
    flat = level_floor(raw)
    contacts = floor_contacts(flat)
    assert np.abs(1000 * floor_gradient(contacts)).max() < 2.0
    assert contacts[:, 1].std() < 0.25 * floor_contacts(raw)[:, 1].std()
    bones = np.linalg.norm(np.diff(raw.joint_positions()[:, :3], axis=1), axis=-1)
    assert np.allclose(np.linalg.norm(np.diff(flat.joint_positions()[:, :3], axis=1), axis=-1),
                       bones)

    tilt = rotvec_to_matrix(np.array([-0.03, 0.0, 0.0]))       # z rises 30 mm per metre
    frame = flat.skeleton.axes[0]
    turn = matrix_to_quat(frame.T @ tilt @ frame)
    rotations = flat.rotations.copy()
    rotations[:, 0] = quat_multiply(np.broadcast_to(turn, rotations[:, 0].shape),
                                    rotations[:, 0])
    tilted = replace(flat, root_positions=flat.root_positions @ tilt.T, rotations=rotations)
    assert 25.0 < 1000 * floor_gradient(floor_contacts(tilted))[1] < 35.0
    back = level_floor(tilted)
    assert np.abs(back.joint_positions() - flat.joint_positions()).max() < 5.0


def test_level_floor_keeps_what_measures_no_floor():
    """Contacts within a metre measure no slope, and a plane that explains little of the
    contacts' heights (HDM05's jogging clips run in circles) is not a floor's: both motions
    are returned as they are."""
    from gpdmgraph import datasets
    from gpdmgraph.motion.level import MIN_EXPLAINED, floor_contacts, floor_plane, level_floor

    still = datasets.load("135_06", 60.0, level=False).select(1, 60)
    assert np.ptp(floor_contacts(still)[:, [0, 2]], axis=0).max() < 1000.0
    assert level_floor(still) is still
    jog = datasets.load("jog_014", 60.0, level=False)
    assert floor_plane(floor_contacts(jog))[1] < MIN_EXPLAINED
    assert level_floor(jog) is jog


AWAY = (81, 127)
"""The jogging test's frames (60 Hz, 1-based) in which the runner runs away from the camera at
about 2 m/s: the direction a single camera sees worst."""


@pytest.fixture(scope="module")
def running_away(tmp_path_factory):
    """(spec, true poses, observations, camera, truth) of the jogging test's run away."""
    from gpdmgraph import datasets
    from gpdmgraph.motion.features import FeatureSpec
    from gpdmgraph.track.capture import render_motion
    from gpdmgraph.vision.bundle import CaptureBundle

    motion = datasets.protocol("jogging").test_motion().select(*AWAY)
    spec = FeatureSpec.fit([motion])
    path = render_motion(motion, tmp_path_factory.mktemp("away") / "bundle", seed=3, spec=spec)
    with CaptureBundle.open(path) as bundle:
        observations = [bundle.observation(i) for i in range(bundle.n_frames)]
        return spec, spec.encode(motion), observations, bundle.camera, bundle.truth


def test_the_speed_scales_step_back_towards_one_by_their_reversion(running_away):
    """One intra-transition multiplies each log speed scale by ``1 - speed_reversion`` before
    the random step; 0 is the plain random walk of the runs before it, to the bit."""
    from gpdmgraph.track.stages import STAGES

    spec, poses, observations, camera, truth = running_away
    for reversion in (0.0, 0.01, 0.5):
        settings = FilterSettings(particles=50, speed_noise=0.0, speed_reversion=reversion)
        with ParticleFilter(TruthReplay(spec, poses), observations, camera,
                            settings=settings, rng=np.random.default_rng(0),
                            truth_markers=truth.markers, truth_poses=poses) as pf:
            pf.init()
            for _ in range(STAGES.index("intra_transition")):
                pf.step_stage()
            before = np.log(pf.state.speed)
            assert before.std() > 0.1                     # the initial spread, 0.2
            pf.step_stage()
            after = np.log(pf.state.speed)
        np.testing.assert_allclose(after, (1.0 - reversion) * before, rtol=1e-12, atol=0)
    with pytest.raises(ValueError, match="speed_reversion"):
        ParticleFilter(TruthReplay(spec, poses), observations, camera,
                       settings=FilterSettings(speed_reversion=1.5))


def _lag(running_away, reversion: float, seed: int) -> tuple[float, float]:
    """The particles' mean speed scale at the end and the pelvis's mean error along the line
    of sight over the last 20 frames (mm, + = too far), the true poses replayed with every
    particle's speed scale started at 0.75."""
    spec, poses, observations, camera, truth = running_away
    settings = FilterSettings(particles=300, init_speed_spread=0.0, speed_reversion=reversion)
    with ParticleFilter(TruthReplay(spec, poses), observations, camera, settings=settings,
                        rng=np.random.default_rng(seed), truth_markers=truth.markers,
                        truth_poses=poses) as pf:
        pf.init()
        pf._state["log_speed"][:] = np.log(0.75)
        run = pf.run()
    estimate, true = run["estimate_markers"][-20:, 0], truth.markers[-20:, 0]
    sight = true[:, [0, 2]] - camera.center[[0, 2]]
    sight /= np.linalg.norm(sight, axis=1, keepdims=True)
    return float(pf.state.speed.mean()), float(((estimate - true)[:, [0, 2]] * sight).sum(1).mean())


def test_a_runner_running_away_is_not_left_behind_by_a_wandering_speed_scale(running_away):
    """Running away from the camera, the likelihood hardly sees how fast the body goes: the true
    poses replayed with speed scales of 0.75 (what Table 3's failed jogging runs had drifted to,
    a plain random walk that resampling carries away) stay slow and fall behind. Returning
    towards 1 (``speed_reversion`` 0.01), the scales recover and the lag shrinks (seeds 0-2,
    47 frames: scales 0.77-0.82 -> 0.86-0.88, lag over the last 20 frames 18-26 -> 14-20 mm;
    started at frame 61, 67 frames, the lag reaches 76-89 mm, 71-73 with the reversion)."""
    plain = np.array([_lag(running_away, 0.0, seed) for seed in (0, 1, 2)])
    back = np.array([_lag(running_away, 0.01, seed) for seed in (0, 1, 2)])
    assert np.all(plain[:, 0] < 0.9), plain                         # the video does not say
    assert np.all(back[:, 0] > plain[:, 0] + 0.02), (plain, back)
    assert np.all(back[:, 0] < 1.0), back
    assert back[:, 1].mean() > plain[:, 1].mean(), (plain, back)   # less far behind
    assert plain[:, 1].mean() < -15.0, plain
