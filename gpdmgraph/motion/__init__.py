"""Motion capture in, poses out: parsers, skeleton and forward kinematics, pose vectors, Eq. 8."""

from gpdmgraph.motion.io import load_motion
from gpdmgraph.motion.motion import Motion
from gpdmgraph.motion.skeleton import (
    LANDMARK_NAMES,
    MARKER_NAMES,
    Skeleton,
    forward_kinematics,
    landmark_indices,
    marker_indices,
)

__all__ = [
    "LANDMARK_NAMES", "MARKER_NAMES", "Motion", "Skeleton", "forward_kinematics",
    "landmark_indices", "load_motion", "marker_indices",
]
