"""``gpdmgraph render MOCAP --out BUNDLE``: a synthetic monocular capture of real mocap."""

from __future__ import annotations

import argparse

from gpdmgraph.cli.common import add_mocap_options, load_mocap
from gpdmgraph.cli.output import add_json_flag, add_overwrite_flag, progress_callback
from gpdmgraph.track.capture import render_motion
from gpdmgraph.vision.camera import Camera


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "render", help="render a capture bundle (video, background, camera, truth) from mocap",
        description="Render a monocular capture of a motion: a shaded body with hands, feet and "
                    "neck in front of a textured background, with sensor noise, seen by a "
                    "HumanEva-like camera (640 x 480, about 4.5 m away, 1.5 m high) that keeps "
                    "the path in view. Writes video.mp4, background.png, camera.json, truth.npz "
                    "and meta.json into BUNDLE. The same seed gives the same video.")
    parser.add_argument("mocap", metavar="MOCAP", help="an .amc or .bvh file, or a bundled name")
    add_mocap_options(parser, fps_default=60.0)
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--azimuth", type=float, default=30.0, metavar="DEG",
                        help="camera direction against the path: 0 a side view, 90 looking along "
                             "the path (default 30, the subject crossing the view diagonally)")
    parser.add_argument("--out", metavar="BUNDLE", required=True,
                        help="bundle folder to write; missing folders above it are made (and "
                             "said so)")
    add_overwrite_flag(parser, "a bundle")
    add_json_flag(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> dict:
    motion = load_mocap(args.mocap, args)
    update, close = progress_callback(motion.n_frames, "render")
    try:
        bundle = render_motion(motion, args.out, seed=args.seed, progress=update,
                               azimuth_deg=args.azimuth)
    finally:
        close()
    camera = Camera.load(bundle / "camera.json")
    return {"frames": motion.n_frames, "width": camera.width, "height": camera.height,
            "fps": camera.fps, "bundle": str(bundle)}
