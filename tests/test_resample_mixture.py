"""Mixture resampling (Vermaak, Doucet and Perez 2003): within each space, weights carried."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from vision_fixtures import protocol_start

from gpdmgraph.track.filter import ParticleFilter
from gpdmgraph.track.resample import (
    mixture_resample,
    normalise_log_weights,
    space_counts,
    systematic_resample,
)
from gpdmgraph.track.sanity import TruthReplay
from gpdmgraph.track.settings import FilterSettings


def test_space_counts_keep_heads_without_a_floor_and_raise_plausible_spaces_to_it():
    heads = np.array([600, 300, 100, 0])
    mass = np.array([0.97, 0.025, 0.005, 0.0])
    np.testing.assert_array_equal(space_counts(mass, heads), heads)
    counts = space_counts(mass, heads, floor=0.05)
    assert counts.sum() == 1000
    np.testing.assert_array_equal(counts, [900, 50, 50, 0])
    # Only space 1 is plausible: space 2 gets its share by mass (5 of 1000), space 1 the floor.
    counts = space_counts(mass, heads, floor=0.05, eligible=np.array([True, True, False, False]))
    np.testing.assert_array_equal(counts, [945, 50, 5, 0])
    # Floors that cannot all fit are capped at an equal share.
    np.testing.assert_array_equal(space_counts(mass, heads, floor=0.5), [334, 333, 333, 0])
    # Spaces above the floor keep their share by mass.
    np.testing.assert_array_equal(space_counts(np.array([0.5, 0.3, 0.2]),
                                              np.array([10, 10, 10]), floor=0.1), [15, 9, 6])


def test_mixture_resampling_draws_each_space_its_count_and_carries_its_weight():
    rng = np.random.default_rng(3)
    space = rng.integers(0, 3, 400)
    weights = normalise_log_weights(rng.normal(0, 2, 400) - 6.0 * space)
    counts = np.array([100, 200, 100])
    index, new = mixture_resample(weights, space, counts, rng)
    np.testing.assert_array_equal(np.bincount(space[index], minlength=3), counts)
    mass = np.bincount(space, weights, minlength=3)
    np.testing.assert_allclose(np.bincount(space[index], new, minlength=3), mass)
    assert new.sum() == pytest.approx(1.0)
    for k in range(3):   # systematic within the space: floor or ceil of N_k * w / mass_k copies
        own = np.flatnonzero(space == k)
        copies = np.bincount(index, minlength=400)[own]
        expected = counts[k] * weights[own] / mass[k]
        assert np.all(copies >= np.floor(expected) - 1e-9)
        assert np.all(copies <= np.ceil(expected) + 1e-9)
    # Given mixture weights (e.g. mixed with a switching prior) are carried instead of the sums.
    index, new = mixture_resample(weights, space, counts, rng, mass=np.array([0.5, 0.3, 0.2]))
    np.testing.assert_allclose(np.bincount(space[index], new, minlength=3), [0.5, 0.3, 0.2])
    with pytest.raises(ValueError):
        mixture_resample(weights, np.zeros(400, dtype=np.int64), counts, rng)


def test_one_space_draws_what_systematic_resampling_draws():
    weights = normalise_log_weights(np.random.default_rng(5).normal(0, 3, 300))
    index, new = mixture_resample(weights, np.zeros(300, dtype=np.int64), np.array([300]),
                                  np.random.default_rng(9))
    np.testing.assert_array_equal(index, systematic_resample(weights, np.random.default_rng(9)))
    np.testing.assert_allclose(new, 1 / 300)


class TwoReplays(TruthReplay):
    """Space 0 replays the truth; space 1 replays it 8 frames ahead (a wrong phase)."""

    @property
    def n_spaces(self) -> int:
        return 2

    def initial_particles(self, pose, n, rng):
        space, z = super().initial_particles(pose, n, rng)
        space[n // 2:] = 1
        return space, z

    def decode(self, space, z):
        index = np.clip(np.rint(z[:, 0]).astype(np.int64) + 8 * space, 0, len(self.poses) - 1)
        return self.poses[index]


FRAMES = 12


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    return protocol_start("walking", FRAMES, tmp_path_factory.mktemp("walk"))


def track(capture, model_kind, settings):
    """Track the capture untempered (``likelihood_scale`` 1), so that a space's weight is the
    plain product of its frames' likelihoods, as the numbers below say."""
    _, motion, spec, observations, camera, truth = capture
    poses = spec.encode(motion)
    settings = replace(settings, likelihood_scale=1.0)
    with ParticleFilter(model_kind(spec, poses), observations, camera, settings=settings,
                        rng=np.random.default_rng(0), truth_markers=truth.markers,
                        truth_poses=poses) as pf:
        return pf.run()


def error(run) -> float:
    return run.summary()["mean_error_mm"]


def test_mixture_resampling_keeps_a_losing_space_alive_and_its_weight_small(capture):
    plain = track(capture, TwoReplays, FilterSettings(particles=200))
    keep = track(capture, TwoReplays, FilterSettings(particles=200, mixture_resampling=True))
    floor = track(capture, TwoReplays, FilterSettings(particles=200, mixture_resampling=True,
                                                      mixture_floor=0.1))
    heads = {name: (run["particles_space"][-1] == 1).sum()
             for name, run in (("plain", plain), ("keep", keep), ("floor", floor))}
    assert heads["plain"] < 5
    assert heads["keep"] == 100   # no jumps: each space keeps its count
    assert 18 <= heads["floor"] <= 22
    for run in (keep, floor):
        weight = run["particles_weight"][-1]
        np.testing.assert_allclose(weight.sum(), 1.0, rtol=1e-5)
        assert weight[run["particles_space"][-1] == 1].sum() < 0.05
        assert error(run) < error(plain) + 5.0
    # Space 1 decodes the last frame's pose from frame 3 on, so it fits the truth again at
    # the end. Without a switch its weight, the product of 11 frames' likelihoods, is lost
    # for good (1e-35); a switch of 0.3 keeps 0.15 of it before each likelihood, and it takes
    # the weight back.
    switch = track(capture, TwoReplays, FilterSettings(particles=200, mixture_resampling=True,
                                                       mixture_switch=0.3))
    shares = [(run["particles_weight"][1:] * (run["particles_space"][1:] == 1)).sum(axis=1)
              for run in (keep, switch)]
    assert np.all(shares[1] > 1e4 * shares[0])
    assert shares[0][-1] < 1e-20 and shares[1][-1] > 0.1


def test_one_space_tracks_to_the_bit_as_without_mixture_resampling(capture):
    plain = track(capture, TruthReplay, FilterSettings(particles=200))
    mixed = track(capture, TruthReplay, FilterSettings(particles=200, mixture_resampling=True,
                                                       mixture_floor=0.1))
    np.testing.assert_array_equal(plain["estimate_markers"], mixed["estimate_markers"])
