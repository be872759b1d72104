"""Annotation marks under the frame slider stay legible: marks whose labels would overlap are
merged into one saying how many annotations it holds (they were drawn on top of each other)."""

from __future__ import annotations

from app.panels.playback import label_px, legible_marks


def test_marks_far_apart_are_kept_as_they_are() -> None:
    marks = ((4, "heel strike"), (10, "turn ▸"), (15, "◂"))
    assert legible_marks(marks, 29) == [(0, "0"), *marks, (29, "29")]


def test_marks_that_would_overlap_become_one_with_a_count() -> None:
    marks = ((10, "foot strike"), (11, "lost"), (12, "turn"), (14, "heel strike left"),
             (60, "range ▸"), (63, "◂"))
    # 120 frames on 190 px: 1.6 px a frame, "foot strike" alone is 40 px wide
    assert legible_marks(marks, 119) == [(10, "4 notes"), (60, "range ▸"), (119, "119")]
    # 64 px a frame: they all fit
    assert legible_marks(marks, 119, width_px=40 * 190) == [(0, "0"), *marks, (119, "119")]


def test_a_range_end_is_not_counted_and_long_labels_are_cut() -> None:
    assert legible_marks(((50, "a ▸"), (51, "◂")), 119) == [(0, "0"), (50, "a ▸"),
                                                             (119, "119")]
    assert legible_marks(((50, "◂"), (51, "◂")), 119) == [(0, "0"), (50, "◂"), (119, "119")]
    shown = legible_marks(((60, "the arm is occluded by the torso"),), 119)
    assert shown == [(0, "0"), (60, "the arm is occl…"), (119, "119")]


def test_the_end_labels_give_way_to_a_mark() -> None:
    assert legible_marks(((1, "start"), (118, "end")), 119) == [(1, "start"), (118, "end")]
    assert legible_marks(((0, "start"),), 119) == [(0, "start"), (119, "119")]


def test_label_widths_are_those_chromium_draws() -> None:
    # measured under the slider in Debian's Chromium: "foot strike" 38.5 px, "lost" 13.8,
    # "heel strike left" 54.8, "range ▸" 29.6 (8.9 px sans-serif); the estimate is a little over
    for label, measured in (("foot strike", 38.5), ("lost", 13.8), ("heel strike left", 54.8),
                            ("range ▸", 29.6)):
        assert measured <= label_px(label) <= 1.2 * measured, label
