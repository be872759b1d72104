"""``gpdmgraph info MOCAP``: what a motion capture file holds."""

from __future__ import annotations

import argparse

import numpy as np

from gpdmgraph.cli.common import load_mocap
from gpdmgraph.cli.output import add_json_flag
from gpdmgraph.motion.features import FeatureSpec
from gpdmgraph.validate import about


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "info", help="print what a mocap file holds (frames, fps, bones, speed)",
        description="Parse an ASF/AMC or BVH file (or a bundled motion by short name, e.g. "
                    "07_01) and print its frames, frame rate, duration, bones, moving channels "
                    "and mean root speed on the ground.")
    parser.add_argument("mocap", metavar="MOCAP", help="an .amc or .bvh file, or a bundled name")
    parser.add_argument("--skeleton", metavar="ASF",
                        help="ASF of an AMC (default: found beside it)")
    add_json_flag(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> dict:
    motion = load_mocap(args.mocap, args)
    with about(motion.source):
        spec = FeatureSpec.fit([motion])
    ground = motion.root_positions[:, [0, 2]]
    speed = np.linalg.norm(np.diff(ground, axis=0), axis=1).sum() / max(motion.duration_s, 1e-9)
    bones = [n for n in motion.skeleton.names[1:] if not n.endswith("_end")]
    return {
        "source": motion.source,
        "frames": motion.n_frames,
        "fps": motion.fps,
        "duration_s": round(motion.duration_s, 4),
        "bones": len(bones),
        "channels": spec.dim,
        "mean_speed_m_s": round(float(speed) / 1000.0, 4),
        "mean_pelvis_height_mm": round(float(motion.root_positions[:, 1].mean()), 1),
    }
