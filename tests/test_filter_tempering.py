"""The likelihood's temperature: flattened while the body looks tracked, sharp while it is lost."""

from __future__ import annotations

import numpy as np
import pytest
from vision_fixtures import protocol_start

from gpdmgraph.track.filter import ParticleFilter
from gpdmgraph.track.resample import effective_sample_size, normalise_log_weights
from gpdmgraph.track.sanity import TruthReplay
from gpdmgraph.track.settings import FilterSettings
from gpdmgraph.vision.likelihood import log_likelihood

FRAMES = 16


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    """(bundle path, motion, spec, observations, camera, truth) of 16 walking test frames."""
    return protocol_start("walking", FRAMES, tmp_path_factory.mktemp("walk"))


def replay_filter(capture, settings: FilterSettings, seed: int = 0) -> ParticleFilter:
    _, motion, spec, observations, camera, truth = capture
    poses = spec.encode(motion)
    return ParticleFilter(TruthReplay(spec, poses), observations, camera, settings=settings,
                          rng=np.random.default_rng(seed), truth_markers=truth.markers,
                          truth_poses=poses)


def untempered(pf: ParticleFilter) -> np.ndarray:
    """The particles' log-likelihood of the current frame at temperature 1."""
    observation = pf.observations[pf.frame]
    return log_likelihood(pf.state.markers, observation, pf.camera, pf.body,
                          pf.settings.likelihood)


def weigh_one_frame(pf: ParticleFilter, scale: float) -> str:
    """Run the next frame's five stages; say whether its likelihood stage weighed the
    particles at temperature 1 ("sharp") or at ``scale`` ("tempered")."""
    log_prior = np.log(pf.state.weights)
    raw = untempered(pf)
    pf.step_stage()
    weights = pf.state.weights
    for _ in range(4):
        pf.step_stage()
    for name, factor in (("sharp", 1.0), ("tempered", scale)):
        if np.allclose(weights, normalise_log_weights(log_prior + factor * raw),
                       rtol=1e-7, atol=1e-12):
            return name
    return "neither"


def test_the_scale_raises_the_likelihood_to_its_power_while_tracked(capture):
    pf = replay_filter(capture, FilterSettings(particles=300, likelihood_scale=0.5))
    pf.init()
    raw = untempered(pf)
    pf.step_stage()
    sharp = normalise_log_weights(raw)
    np.testing.assert_allclose(pf.state.weights, normalise_log_weights(0.5 * raw),
                               rtol=1e-9, atol=1e-15)
    assert effective_sample_size(pf.state.weights) > 1.2 * effective_sample_size(sharp)


def test_a_lost_body_is_weighed_by_the_sharp_likelihood_and_found_again(capture):
    """Tracked for 3 frames, then every heading turned 0.8 rad: once the detector relocates,
    the next frames weigh at ``lost_likelihood_scale``; the tracked frames before weighed at
    ``likelihood_scale``."""
    settings = FilterSettings(particles=1000, likelihood_scale=0.5, lost_likelihood_scale=1.0)
    pf = replay_filter(capture, settings, seed=1)
    pf.init()
    kinds = [weigh_one_frame(pf, 0.5) for _ in range(3)]
    pf._state["heading"] = pf._state["heading"] + 0.8   # the knock (no public setter)
    pf._map()
    while not pf.done:
        lost = pf._relocate_now > 0.0
        kind = weigh_one_frame(pf, 0.5)
        assert kind == ("sharp" if lost else "tempered")
        kinds.append(kind)
    errors = np.array([np.linalg.norm(r.estimate_markers - m, axis=1).mean()
                       for r, m in zip(pf.records, pf.truth_markers, strict=True)])
    assert kinds[:4] == ["tempered"] * 4
    assert kinds.count("sharp") >= 3
    assert errors[:3].max() < 40.0 and errors[-1] < 60.0


@pytest.mark.parametrize("field", ["likelihood_scale", "lost_likelihood_scale"])
@pytest.mark.parametrize("value", [0.0, -1.0, float("nan")])
def test_a_scale_that_is_not_positive_is_refused(capture, field, value):
    with pytest.raises(ValueError, match=field):
        replay_filter(capture, FilterSettings(**{field: value}))


def test_run_files_from_before_tempering_read_back_untempered():
    assert FilterSettings.from_dict({"particles": 300}).likelihood_scale == 1.0
    assert FilterSettings.from_dict(FilterSettings().to_dict()) == FilterSettings()
