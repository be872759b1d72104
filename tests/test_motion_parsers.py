"""All bundled files parse, with the frame counts, lengths and speeds the data README gives."""

from __future__ import annotations

import numpy as np
import pytest

from gpdmgraph import datasets
from gpdmgraph.motion import marker_indices


@pytest.mark.parametrize("name", sorted(datasets.FILES))
def test_every_bundled_file_parses_with_its_frame_count(name):
    motion = datasets.load(name)
    assert motion.n_frames == datasets.FRAME_COUNTS[name]
    assert motion.fps == pytest.approx(120.0, abs=0.01)
    q = motion.rotations
    assert np.allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-9)
    assert np.isfinite(motion.root_positions).all()


@pytest.mark.parametrize("name", ["07_01", "131_01", "135_06", "jog_017"])
def test_bone_lengths_stay_constant(name):
    motion = datasets.load(name)
    positions = motion.joint_positions()
    parents = motion.skeleton.parents
    lengths = np.linalg.norm(positions[:, 1:] - positions[:, parents[1:]], axis=-1)
    assert np.abs(lengths - lengths[0]).max() < 0.1
    rest = np.linalg.norm(motion.skeleton.offsets[1:], axis=-1)
    assert np.allclose(lengths[0], rest, atol=1e-6)


def test_cmu_walk_speed_and_pelvis_height():
    motion = datasets.load("07_01")
    ground = motion.root_positions[:, [0, 2]]
    speed = np.linalg.norm(ground[-1] - ground[0]) / motion.duration_s / 1000.0
    assert 1.2 < speed < 1.45
    assert 900.0 < motion.root_positions[:, 1].mean() < 1000.0


def test_feet_touch_the_ground_and_head_is_on_top():
    motion = datasets.load("07_01")
    markers = motion.markers()
    names_y = markers[..., 1].mean(axis=0)
    # head > thorax > pelvis > knees > ankles, and ankles near the floor
    assert names_y[2] > names_y[1] > names_y[0] > names_y[10] > names_y[11]
    assert 0.0 < markers[:, [11, 14], 1].min() < 150.0
    assert 1500.0 < markers[:, 2, 1].mean() < 1800.0


def test_resample_keeps_every_second_frame_and_frame_numbers():
    motion = datasets.load("07_01")
    half = motion.resample(60)
    assert half.n_frames == 158 and half.fps == 60
    assert np.array_equal(half.frame_numbers, motion.frame_numbers[::2])
    assert np.allclose(half.root_positions, motion.root_positions[::2])
    clip = half.select(11, 20)
    assert clip.n_frames == 10 and clip.frame_numbers[0] == motion.frame_numbers[20]


def test_hdm05_jog_is_faster_than_walk():
    jog = datasets.load("jog_014")
    ground = jog.root_positions[:, [0, 2]]
    speed = np.linalg.norm(np.diff(ground, axis=0), axis=1).sum() / jog.duration_s / 1000
    assert 1.4 < speed < 2.6


def test_bvh_markers_are_plausible():
    motion = datasets.load("131_01")
    markers = motion.joint_positions()[:, marker_indices(motion.skeleton)]
    assert 800 < markers[0, 0, 1] < 1000
    assert markers[:, [11, 14], 1].min() > -60


def test_protocols_give_60hz_training_and_test_motions():
    walking = datasets.protocol("walking")
    train = walking.training_motions()
    assert [m.n_frames for m in train] == [158, 165, 138]
    test = walking.test_motion()
    assert test.n_frames == 120 and test.fps == 60
    # The held-back end of the take: the test starts on the frame after training's last.
    step = train[2].frame_numbers[1] - train[2].frame_numbers[0]   # 2 source frames at 60 Hz
    assert test.frame_numbers[0] == train[2].frame_numbers[-1] + step
    gesture = datasets.protocol("gesture")
    assert gesture.training_motions()[0].n_frames == 720
    assert gesture.test_motion().n_frames == 150
    across = datasets.protocol("walking_across_takes")
    assert [m.n_frames for m in across.training_motions()] == [158, 165]
    assert across.test_motion().n_frames == 150
    moves = datasets.protocol("gesture_new_moves")
    assert moves.training_motions()[0].n_frames == 420 and moves.test_motion().n_frames == 150
    jogging = datasets.protocol("jogging")
    assert sum(m.n_frames for m in jogging.training_motions()) == 125 + 131 + 123


def test_a_frame_range_is_refused_with_what_is_wrong_with_it():
    """A reversed range is not "outside" the take (it was told so); one past the end is."""
    from gpdmgraph.errors import InputError

    walk = datasets.load("07_05")
    with pytest.raises(InputError, match="5:2: the first frame is after the last"):
        walk.select(5, 2)
    with pytest.raises(InputError, match=f"outside 1:{walk.n_frames}"):
        walk.select(2, walk.n_frames + 1)
    assert walk.select(2, 5).n_frames == 4
