"""The latent-space particle filter: resampling, the five stages, the sanity mode, determinism."""

from __future__ import annotations

import numpy as np
import pytest
from vision_fixtures import protocol_start

from gpdmgraph.errors import BundleError
from gpdmgraph.motion.features import RootStart
from gpdmgraph.track.filter import STAGES, ParticleFilter, fit_root, move_roots
from gpdmgraph.track.resample import (
    effective_sample_size,
    log_sum_exp,
    normalise_log_weights,
    systematic_resample,
)
from gpdmgraph.track.sanity import TruthReplay
from gpdmgraph.track.settings import FilterSettings
from gpdmgraph.vision.bundle import CaptureBundle

FRAMES = 24
STILL = FilterSettings(particles=200, ground_noise_mm=0.0, heading_noise_rad=0.0,
                       init_ground_noise_mm=0.0, init_heading_noise_rad=0.0, speed_noise=0.0,
                       init_speed_spread=0.0, relocate_share=0.0)


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    """(bundle path, motion, spec, observations) of the first 24 walking test frames."""
    return protocol_start("walking", FRAMES, tmp_path_factory.mktemp("walk"))


PLAIN = FilterSettings(particles=200)


def replay_filter(capture, settings=PLAIN, seed=0) -> ParticleFilter:
    _, motion, spec, observations, camera, truth = capture
    poses = spec.encode(motion)
    return ParticleFilter(TruthReplay(spec, poses), observations, camera, settings=settings,
                          rng=np.random.default_rng(seed), truth_markers=truth.markers,
                          truth_poses=poses)


def test_systematic_resampling_copies_each_particle_floor_or_ceil_of_p_w():
    rng = np.random.default_rng(1)
    weights = normalise_log_weights(rng.normal(0, 2, 500))
    index = systematic_resample(weights, rng)
    counts = np.bincount(index, minlength=500)
    assert counts.sum() == 500
    assert np.all(counts >= np.floor(500 * weights) - 1e-9)
    assert np.all(counts <= np.ceil(500 * weights) + 1e-9)


def test_log_weights_normalise_without_overflow_and_ess():
    w = normalise_log_weights(np.array([-1e4, -1e4 + np.log(3.0), -np.inf]))
    np.testing.assert_allclose(w, [0.25, 0.75, 0.0])
    assert effective_sample_size(np.full(8, 1 / 8)) == pytest.approx(8.0)
    assert effective_sample_size(np.array([1.0, 0, 0])) == pytest.approx(1.0)


def test_root_fit_and_root_motion_agree_with_the_feature_spec(capture):
    _, motion, spec, _, _, truth = capture
    X = spec.encode(motion)
    start = spec.root_start(motion)
    fitted = fit_root(spec.markers(X[:1], np.zeros((1, 2)), np.zeros(1))[0], truth.markers[0])
    assert (fitted.x, fitted.z, fitted.heading) == pytest.approx((start.x, start.z,
                                                                  start.heading), abs=1e-6)
    ground, heading = spec.integrate_root(X, start)
    g, h = move_roots(X[:-1], ground[:-1], heading[:-1], spec.fps)
    np.testing.assert_allclose(g, ground[1:], atol=1e-9)
    np.testing.assert_allclose(h, heading[1:], atol=1e-12)


def test_sanity_mode_without_diffusion_tracks_with_near_zero_error(capture):
    run = replay_filter(capture, STILL).run(method="truth")
    assert run.n_frames == FRAMES
    assert run["error_mm"].max() < 1e-3
    assert run["ess"].min() == pytest.approx(200.0, rel=1e-6)


def test_sanity_mode_with_diffusion_stays_on_the_person(capture):
    run = replay_filter(capture).run(method="truth")
    assert run["error_mm"].mean() < 40.0
    assert np.all(run["ess"] > 5)


def test_stages_run_one_at_a_time_in_order(capture):
    pf = replay_filter(capture)
    pf.init()
    results = [pf.step_stage() for _ in range(2 * len(STAGES))]
    assert [r.stage for r in results] == list(STAGES) * 2
    assert [r.frame for r in results] == [0] * 5 + [1] * 5
    assert results[4].record is not None and results[3].record is None
    after_likelihood, after_resampling = results[0].state, results[1].state
    assert after_likelihood.weights.std() > 0
    np.testing.assert_allclose(after_resampling.weights, 1 / 200)
    # intra-transition advanced every replayed frame index by one
    np.testing.assert_array_equal(results[3].state.z, results[2].state.z + 1)
    assert len(pf.records) == 2 and pf.records[0].stage_seconds.shape == (5,)


def test_same_seed_gives_an_identical_run_and_another_seed_does_not(capture):
    a = replay_filter(capture, seed=7).run()
    b = replay_filter(capture, seed=7).run()
    c = replay_filter(capture, seed=8).run()
    for key in ("estimate_markers", "particles_weight", "particles_z"):
        np.testing.assert_array_equal(a[key], b[key])
    assert not np.array_equal(a["estimate_markers"], c["estimate_markers"])


def test_annealing_layers_run_and_keep_the_person(capture):
    plain = replay_filter(capture).run()
    annealed = replay_filter(capture, FilterSettings(particles=200, annealing_layers=3)).run()
    assert not np.array_equal(annealed["estimate_markers"], plain["estimate_markers"])
    assert annealed["error_mm"].mean() < 100.0


def test_a_capture_without_truth_tracks_from_a_given_pose(capture):
    _, motion, spec, observations, camera, _ = capture
    poses = spec.encode(motion)
    pf = ParticleFilter(TruthReplay(spec, poses), observations, camera, settings=STILL,
                        rng=np.random.default_rng(0))
    with pytest.raises(BundleError, match="initial pose"):
        pf.init()
    pf.init(poses[0], spec.root_start(motion))
    run = pf.run()
    assert not run.has_truth and "error_mm" not in run.summary()
    true = spec.markers(poses, *spec.integrate_root(poses, spec.root_start(motion)))
    assert np.abs(run["estimate_markers"] - true).max() < 0.05


def test_bundle_input_reads_truth_and_frames(capture):
    path, motion, spec, _, _, _ = capture
    with CaptureBundle.open(path) as bundle:
        model = TruthReplay(spec, bundle.truth.extra["poses"])
        run = ParticleFilter(model, bundle, bundle.camera, settings=STILL,
                             rng=np.random.default_rng(0)).run()
    np.testing.assert_array_equal(run["frame_numbers"], motion.frame_numbers)
    assert run["error_mm"].max() < 1e-3


def test_a_root_given_by_the_user_is_used(capture):
    pf = replay_filter(capture, STILL)
    pf.init(root=RootStart(1000.0, -500.0, 0.5))
    assert np.allclose(pf.state.ground, [1000.0, -500.0])
    assert np.allclose(pf.state.heading, 0.5)


def test_height_calibration_puts_a_floating_model_back_on_the_floor(capture):
    _, motion, spec, observations, camera, truth = capture
    poses = spec.encode(motion)
    floating = poses.copy()
    floating[:, spec.dim - 6] += 25.0      # a model whose training trials stood 25 mm higher

    def first_markers(calibrate: bool) -> np.ndarray:
        settings = FilterSettings(particles=50, calibrate_height=calibrate, speed_noise=0.0,
                                  init_speed_spread=0.0, init_ground_noise_mm=0.0,
                                  init_heading_noise_rad=0.0)
        pf = ParticleFilter(TruthReplay(spec, floating), observations, camera,
                            settings=settings, rng=np.random.default_rng(0),
                            truth_markers=truth.markers, truth_poses=poses)
        pf.init()
        return pf.state.markers[0]

    raised = first_markers(False) - truth.markers[0]
    np.testing.assert_allclose(raised[:, 1], 25.0, atol=1e-6)
    np.testing.assert_allclose(first_markers(True), truth.markers[0], atol=1e-6)


def test_speed_scales_multiply_the_ground_step_and_start_at_one_without_spread(capture):
    _, motion, spec, _, _, _ = capture
    X = spec.encode(motion)[:5]
    ground, heading = np.zeros((5, 2)), np.full(5, 0.3)
    g1, h1 = move_roots(X, ground, heading, spec.fps)
    g2, h2 = move_roots(X, ground, heading, spec.fps, np.full(5, 0.5))
    np.testing.assert_allclose(g2, 0.5 * g1)
    np.testing.assert_allclose(h2, h1)
    pf = replay_filter(capture, STILL)
    pf.init()
    assert np.all(pf.state.speed == 1.0)
    walk = replay_filter(capture, FilterSettings(particles=400, speed_noise=0.05,
                                                  init_speed_spread=0.0, relocate_share=0.0))
    walk.init()
    assert np.all(walk.state.speed == 1.0)
    for _ in STAGES:
        walk.step_stage()
    # one frame of the random walk on the log scale
    assert np.log(walk.state.speed).std() == pytest.approx(0.05, rel=0.15)


def test_a_video_observed_a_frame_ahead_tracks_as_the_frames_themselves(capture):
    path, motion, spec, observations, camera, truth = capture
    poses = spec.encode(motion)

    def run(source):
        pf = ParticleFilter(TruthReplay(spec, poses), source, camera, settings=PLAIN,
                            rng=np.random.default_rng(5), truth_markers=truth.markers,
                            truth_poses=poses)
        return pf.run()["estimate_markers"]

    with CaptureBundle.open(path) as bundle:
        from_video = run(bundle)
    np.testing.assert_array_equal(from_video, run(observations))


def _observer_threads() -> list[str]:
    import threading

    return [t.name for t in threading.enumerate() if t.name.startswith("gpdmgraph-observe")]


def test_the_filter_owns_its_observer_thread_and_blas_limits_and_closing_ends_them(capture):
    from threadpoolctl import threadpool_info

    path, motion, spec, _, _, _ = capture
    before = _observer_threads()
    blas_before = [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]
    with CaptureBundle.open(path) as bundle:
        with ParticleFilter(TruthReplay(spec, bundle.truth.extra["poses"]), bundle,
                            bundle.camera, settings=STILL, rng=np.random.default_rng(0)) as pf:
            pf.step()
            assert len(_observer_threads()) == len(before) + 1   # the next frame, ahead
            second = ParticleFilter(TruthReplay(spec, bundle.truth.extra["poses"]), bundle,
                                    bundle.camera, settings=STILL, rng=np.random.default_rng(0))
            assert second._observer is None and second._blas is None   # nothing shared
            second.close()
        assert _observer_threads() == before
        with pytest.raises(RuntimeError, match="closed"):
            pf.step()
        pf.close()                                       # closing twice is harmless
    assert len(pf.records) == 1
    blas_after = [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]
    assert blas_after == blas_before                     # the stage limits are undone


def test_the_compiled_kernels_are_ready_after_init_and_no_frame_compiles_more(capture):
    # init loads (or compiles) the likelihood and kinematics kernels; the frames then reuse the
    # one specialisation each (a new dtype or memory layout would compile inside a timed frame)
    from gpdmgraph.motion.fk_kernel import planned_positions
    from gpdmgraph.vision.cone_costs import cone_costs

    pf = replay_filter(capture)
    pf.init()
    ready = (len(cone_costs.signatures), len(planned_positions.signatures))
    assert ready[0] >= 1 and ready[1] >= 1
    for _ in range(3):
        pf.step()
    assert (len(cone_costs.signatures), len(planned_positions.signatures)) == ready


def test_relocation_turns_and_shifts_only_its_share_of_the_roots(capture):
    """Without the search, relocation re-proposes the roots alone."""
    settings = FilterSettings(particles=2000, ground_noise_mm=0.0, heading_noise_rad=0.0,
                              speed_noise=0.0, relocate_share=0.1, relocate_ground_mm=200.0,
                              relocate_adaptive=False, relocate_search=0)
    pf = replay_filter(capture, settings)
    pf.init()
    for _ in range(3):     # likelihood, resampling, inter-transition
        pf.step_stage()
    before = pf.state
    pf.step_stage()        # intra-transition: the decoded root move, then the relocation
    after = pf.state
    moved, turned = move_roots(before.poses, before.ground, before.heading, pf.spec.fps,
                               before.speed)
    turn = after.heading - turned
    shift = np.linalg.norm(after.ground - moved, axis=1)
    relocated = np.abs(turn) > 1e-12
    assert relocated.mean() == pytest.approx(0.1, abs=0.02)
    assert np.all(shift[~relocated] < 1e-9) and np.median(shift[relocated]) > 100.0
    assert np.abs(turn).max() <= np.pi and np.abs(turn[relocated]).mean() > 1.2
    with pytest.raises(ValueError, match="relocate_share"):
        replay_filter(capture, FilterSettings(relocate_share=1.5))


@pytest.mark.parametrize("seed", [0, 1])
def test_a_body_started_at_a_wrong_heading_is_found_again_only_with_relocation(capture, seed):
    """The true poses replayed from a start 0.8 rad off: the diffusion alone never turns the
    root back (the body walks off the wrong way), the relocated particles find it."""
    _, motion, spec, _, _, truth = capture
    poses = spec.encode(motion)
    start = fit_root(spec.markers(poses[:1], np.zeros((1, 2)), np.zeros(1))[0], truth.markers[0])
    wrong = RootStart(start.x, start.z, start.heading + 0.8)
    errors = {}
    for share in (0.0, 0.05):
        settings = FilterSettings(particles=200, relocate_share=share, relocate_adaptive=False)
        pf = replay_filter(capture, settings, seed)
        pf.init(poses[0], wrong)
        errors[share] = pf.run()["error_mm"]
    assert errors[0.0][0] > 100.0 and errors[0.05][0] > 100.0
    assert errors[0.0][-5:].min() > 200.0
    assert errors[0.05][-5:].mean() < 60.0


@pytest.mark.parametrize("search", [0, 300])
def test_adaptive_relocation_leaves_a_tracked_body_alone(capture, search):
    """The true poses from the true start: the likelihood never falls, so no particle is
    relocated (or searched for) and the run is the one without relocation, draw for draw."""
    runs = [replay_filter(capture, FilterSettings(particles=200, relocate_share=share,
                                                  relocate_search=search)).run()
            for share in (0.05, 0.0)]
    assert np.array_equal(runs[0]["error_mm"], runs[1]["error_mm"])
    assert runs[0]["error_mm"].mean() < 30.0


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("scale", [1.0, 0.5])
def test_adaptive_relocation_finds_a_body_knocked_off_its_heading(capture, seed, scale):
    """Tracked well for 3 frames, then every particle's heading turned 0.8 rad (as a spin the
    model cannot decode leaves them): the mean likelihood falls, relocation starts, and the
    body is found again by the last frame; without relocation it stays lost. The tempered
    filter (the default 0.5) sees the fall in tempered units, so it starts later and ends
    further off (63 and 95 mm at the last frame, against under 60 untempered)."""
    ends = {}
    for share in (0.0, 0.05):
        settings = FilterSettings(particles=1000, relocate_share=share, likelihood_scale=scale)
        pf = replay_filter(capture, settings, seed)
        pf.init()
        for _ in range(3):
            pf.step()
        pf._state["heading"] = pf._state["heading"] + 0.8   # the knock (no public setter)
        pf._map()
        while not pf.done:
            pf.step()
        errors = np.array([np.linalg.norm(r.estimate_markers - m, axis=1).mean()
                           for r, m in zip(pf.records, pf.truth_markers, strict=True)])
        ends[share] = errors[-5:]
    assert ends[0.0].min() > 150.0
    assert ends[0.05][-1] < (60.0 if scale == 1.0 else 100.0)
    assert ends[0.05].mean() < 0.5 * ends[0.0].mean()


@pytest.mark.parametrize("seed", [0, 1])
def test_the_search_finds_a_body_whose_pose_and_heading_were_both_lost(capture, seed):
    """Tracked for 3 frames, then every particle knocked 0.8 rad off its heading and 10 frames
    back in the motion: re-proposing the root alone cannot mend the pose, so the body stays
    lost; the search (``relocate_search``, the default 2000) scores training frames at new
    roots on the frame just seen, and its particles take the weight and track the last
    frames."""
    ends = {}
    for search in (0, FilterSettings().relocate_search):
        pf = replay_filter(capture, FilterSettings(particles=500, relocate_search=search), seed)
        pf.init()
        for _ in range(3):
            pf.step()
        pf._state["heading"] = pf._state["heading"] + 0.8   # the knock (no public setter)
        pf._state["z"] = pf._state["z"] - 10.0
        pf._map()
        relocated = []
        while not pf.done:
            pf.step()
            relocated.append(len(pf.relocated))
        errors = np.array([np.linalg.norm(r.estimate_markers - m, axis=1).mean()
                           for r, m in zip(pf.records, pf.truth_markers, strict=True)])
        ends[search] = errors[-5:].mean()
        # the knock is seen as a loss: some particles are relocated, at most the largest share
        assert 0 < max(relocated) <= 0.3 * 500
    assert ends[0] > 70.0
    assert ends[FilterSettings().relocate_search] < 30.0
    with pytest.raises(ValueError, match="relocate_search"):
        replay_filter(capture, FilterSettings(relocate_search=-1))


def test_settings_of_older_run_files_read_back_as_they_were_tracked():
    """A run file from before relocation, from when its share was constant, or from before the
    search does not gain today's defaults; today's settings survive the round trip."""
    assert FilterSettings.from_dict({"particles": 300}).relocate_share == 0.0
    constant = FilterSettings.from_dict({"relocate_share": 0.05})
    assert (constant.relocate_share, constant.relocate_adaptive) == (0.05, False)
    before_search = FilterSettings.from_dict({"relocate_share": 0.05, "relocate_adaptive": True})
    assert (before_search.relocate_share, before_search.relocate_search) == (0.05, 0)
    assert FilterSettings.from_dict(FilterSettings().to_dict()) == FilterSettings()


def test_log_sum_exp_matches_scipy_and_survives_minus_infinity():
    from scipy.special import logsumexp

    rng = np.random.default_rng(4)
    values = rng.normal(-500.0, 30.0, 1000)
    assert log_sum_exp(values) == pytest.approx(logsumexp(values), rel=1e-12)
    assert log_sum_exp(np.array([-np.inf, 0.0, np.log(3.0)])) == pytest.approx(np.log(4.0))
    assert log_sum_exp(np.array([-np.inf, -np.inf])) == -np.inf
