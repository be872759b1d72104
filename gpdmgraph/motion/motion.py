"""The Motion type: one capture (skeleton, root path, local joint rotations) at a frame rate."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from gpdmgraph.errors import InputError, MocapFormatError
from gpdmgraph.motion.rotations import continuous_quats
from gpdmgraph.motion.skeleton import Skeleton, forward_kinematics, marker_indices


@dataclass(frozen=True)
class Motion:
    """A motion capture sequence.

    Attributes:
        skeleton: the joint tree.
        root_positions: (T, 3) root (pelvis) position per frame, mm, Y up.
        rotations: (T, J, 4) unit quaternions (w, x, y, z), each joint's rotation in its DOF frame,
            sign-continuous over time.
        fps: frames per second.
        source: where it came from (file path), for messages and provenance.
        frame_numbers: (T,) 1-based frame numbers in the source file (kept through resampling).
    """

    skeleton: Skeleton
    root_positions: np.ndarray
    rotations: np.ndarray
    fps: float
    source: str
    frame_numbers: np.ndarray

    @property
    def n_frames(self) -> int:
        return int(self.root_positions.shape[0])

    @property
    def duration_s(self) -> float:
        return self.n_frames / self.fps

    def joint_positions(self) -> np.ndarray:
        """(T, J, 3) joint positions in mm by forward kinematics."""
        return forward_kinematics(self.skeleton, self.root_positions, self.rotations)

    def markers(self) -> np.ndarray:
        """(T, 15, 3) HumanEva evaluation markers in mm."""
        return self.joint_positions()[:, marker_indices(self.skeleton), :]

    def resample(self, fps: float) -> Motion:
        """The motion at a lower rate that divides this one (120 -> 60 keeps every 2nd frame)."""
        step = self.fps / fps if np.isfinite(fps) and fps > 0 else float("nan")
        if not np.isfinite(step) or abs(step - round(step)) > 1e-6 or round(step) < 1:
            raise InputError(
                f"cannot resample {self.fps:g} fps to {fps:g} fps: the target must divide the "
                "source rate (e.g. 120 -> 60 or 30)", path=self.source)
        return self._take(np.arange(0, self.n_frames, int(round(step))), fps)

    def select(self, first: int, last: int) -> Motion:
        """Frames first..last, 1-based and inclusive, counted at the current frame rate."""
        if first > last:
            raise InputError(f"frames {first}:{last}: the first frame is after the last",
                             path=self.source)
        if not 1 <= first <= last <= self.n_frames:
            raise InputError(
                f"frames {first}:{last} are outside 1:{self.n_frames}", path=self.source)
        return self._take(np.arange(first - 1, last), self.fps)

    def _take(self, index: np.ndarray, fps: float) -> Motion:
        return replace(
            self,
            root_positions=self.root_positions[index],
            rotations=continuous_quats(self.rotations[index]),
            fps=float(fps),
            frame_numbers=self.frame_numbers[index],
        )


FPS_RANGE = (0.1, 10000.0)
"""Accepted frame rates of a motion (frames per second)."""


def checked_motion(motion: Motion, frame_lines: list[int] | np.ndarray) -> Motion:
    """``motion`` if it is usable (at least one frame, finite positions and rotations, a frame
    rate in :data:`FPS_RANGE`), else a MocapFormatError naming its file and the line of the
    first bad frame (``frame_lines[t]`` is frame t's line)."""
    path = motion.source
    low, high = FPS_RANGE
    if not (np.isfinite(motion.fps) and low <= motion.fps <= high):
        raise MocapFormatError(f"frame rate {motion.fps:g} fps is outside {low:g}..{high:g}",
                               path, int(frame_lines[0]) if len(frame_lines) else None)
    if motion.n_frames < 1:
        raise MocapFormatError("no frames", path)
    if not np.all(np.isfinite(motion.skeleton.offsets)):
        raise MocapFormatError("the skeleton's bone offsets are not finite", path)
    bad = ~(np.isfinite(motion.root_positions).all(axis=1)
            & np.isfinite(motion.rotations).all(axis=(1, 2)))
    if bad.any():
        t = int(np.argmax(bad))
        raise MocapFormatError(f"frame {t + 1} gives a non-finite pose", path,
                               int(frame_lines[t]))
    return motion


def parse_frames(text: str | None, motion: Motion) -> Motion:
    """Apply a ``A:B`` (1-based, inclusive) frame range from the command line; None keeps all."""
    if text is None:
        return motion
    try:
        first_text, last_text = text.split(":")
        first = int(first_text) if first_text else 1
        last = int(last_text) if last_text else motion.n_frames
    except ValueError:
        raise InputError(f"--frames must look like A:B (1-based, inclusive), not {text!r}") \
            from None
    return motion.select(first, last)
