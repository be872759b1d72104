"""``gpdmgraph track BUNDLE --model MODEL --method graph|gpdm|switching --out RUN``."""

from __future__ import annotations

import argparse
import sys

from gpdmgraph.cli.output import add_json_flag, add_overwrite_flag, progress_callback
from gpdmgraph.errors import InputError
from gpdmgraph.track.session import METHODS, InitialPose, track_bundle, track_result
from gpdmgraph.track.settings import FilterSettings
from gpdmgraph.vision.bundle import CaptureBundle


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "track", help="track a capture bundle with the latent-space particle filter",
        description="Track the person in a capture bundle with the particle filter of the "
                    "paper's section 3.3 (likelihood, resampling, inter-transition, "
                    "intra-transition, mapping) and write RUN.run.npz + RUN.run.json. "
                    "'graph' and 'switching' take a graph model, 'gpdm' a single-GPDM model; "
                    "'truth' (the sanity mode) replays the capture's true poses. The first "
                    "frame's truth seeds the particles, or --init-pose for a capture without "
                    "truth.")
    parser.add_argument("bundle", metavar="BUNDLE", help="capture bundle folder")
    parser.add_argument("--model", metavar="MODEL",
                        help="the .gpdmgraph.npz model file 'gpdmgraph train' wrote; needed by "
                             "every method but truth (graph and switching take a --method graph "
                             "model, gpdm a --method gpdm one)")
    parser.add_argument("--method", choices=METHODS, default="graph",
                        help="dynamics: graph (the GPDM graph), gpdm (one GPDM), switching "
                             "(switching GPDM) or truth (the true poses replayed, a sanity "
                             "check) (default graph)")
    parser.add_argument("--particles", type=int, default=1000, help="particles (default 1000)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--annealing", type=int, default=1, metavar="L",
                        help="annealing layers per frame (default 1: none)")
    defaults = FilterSettings()
    parser.add_argument("--speed-noise", type=float, default=defaults.speed_noise, metavar="S",
                        help="per-frame random walk of each particle's log speed scale, which "
                             "lets the root go faster or slower than the model's training "
                             f"motions (default {defaults.speed_noise}; 0 with "
                             "--speed-spread 0 keeps the decoded speed)")
    parser.add_argument("--speed-spread", type=float, default=defaults.init_speed_spread,
                        metavar="S", help="spread of the initial log speed scales "
                                          f"(default {defaults.init_speed_spread})")
    parser.add_argument("--speed-reversion", type=float, default=defaults.speed_reversion,
                        metavar="R", help="per-frame share by which each log speed scale "
                                          "returns towards the model's speed: 0.01 when the "
                                          "model was learnt from the person's own speed "
                                          "keeps a runner seen from behind from falling "
                                          "behind (default "
                                          f"{defaults.speed_reversion}: a plain random walk)")
    parser.add_argument("--ground-noise", type=float, default=defaults.ground_noise_mm,
                        metavar="MM", help="per-frame diffusion of each particle's position on "
                                           f"the ground (default {defaults.ground_noise_mm} mm)")
    parser.add_argument("--relocate-share", type=float, default=defaults.relocate_share,
                        metavar="S", help="largest share of the particles relocated each frame "
                                          "while the likelihood says the body is lost, so a "
                                          "body lost at a wrong pose or heading is found again "
                                          f"(default {defaults.relocate_share}; 0: off)")
    parser.add_argument("--relocate-search", type=int, default=defaults.relocate_search,
                        metavar="N", help="a relocated particle takes one of N candidates "
                                          "(training poses at headings drawn on the whole "
                                          "circle, within "
                                          f"{defaults.relocate_ground_mm:.0f} mm of the "
                                          "estimate) drawn by their likelihood in the frame "
                                          f"just seen (default {defaults.relocate_search}; 0: "
                                          "keep the particle's pose and re-propose its root "
                                          "alone)")
    parser.add_argument("--relocate-always", action="store_true",
                        help="relocate that share every frame, also while the body is tracked")
    parser.add_argument("--mixture", action="store_true",
                        help="resample the particles of each latent space on their own and "
                             "carry each space's weight (mixture tracking, Vermaak, Doucet and "
                             "Perez 2003), so that the weight does not collapse into one space "
                             "for good; a one-GPDM model tracks as without it. Measured on "
                             "Table 3's cells with --mixture-floor 0.02 --mixture-switch 0.05: "
                             "the graph 1.9 mm better on walking, 2.4 on jogging, 55 on gesture "
                             "(README, Tracking); off by default, as it costs the switching "
                             "GPDM on jogging")
    parser.add_argument("--mixture-floor", type=float, default=defaults.mixture_floor,
                        metavar="S", help="with --mixture: each space's particles follow its "
                                          "weight but are at least this share of all "
                                          f"(default {defaults.mixture_floor}: each space "
                                          "keeps its count)")
    parser.add_argument("--mixture-switch", type=float, default=defaults.mixture_switch,
                        metavar="S", help="with --mixture: the share of every space's weight "
                                          "spread evenly over the spaces at each resampling, "
                                          "so a space that lost for a while can win it back "
                                          f"(default {defaults.mixture_switch})")
    parser.add_argument("--likelihood-scale", type=float, default=defaults.likelihood_scale,
                        metavar="S", help="multiply the log-likelihood by S while the body is "
                                          "tracked (an inverse temperature: the outline "
                                          "likelihood counts pixels as independent and is "
                                          "over-confident); while the body looks lost it "
                                          "weighs sharp (default "
                                          f"{defaults.likelihood_scale}; 1 is the paper's "
                                          "filter)")
    parser.add_argument("--no-height-calibration", action="store_true",
                        help="keep the model's own floor level instead of matching its lowest "
                             "ankle to the initial pose's")
    parser.add_argument("--init-pose", metavar="JSON",
                        help='initial pose {"pose": [...], "ground": [x, z], "heading": rad}')
    parser.add_argument("--out", metavar="RUN", required=True,
                        help="run name: writes RUN.run.npz and RUN.run.json; missing folders "
                             "above it are made (and said so)")
    add_overwrite_flag(parser, "a run")
    add_json_flag(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> dict:
    if args.particles < 1 or args.annealing < 1:
        raise InputError("--particles and --annealing must be at least 1")
    for flag, value in (("--speed-noise", args.speed_noise), ("--speed-spread", args.speed_spread),
                        ("--ground-noise", args.ground_noise),
                        ("--relocate-share", args.relocate_share)):
        if not value >= 0:
            raise InputError(f"{flag} must be a number >= 0, got {value}")
    if not args.mixture and (args.mixture_floor or args.mixture_switch):
        raise InputError("--mixture-floor and --mixture-switch need --mixture")
    settings = FilterSettings(particles=args.particles, annealing_layers=args.annealing,
                              speed_noise=args.speed_noise, init_speed_spread=args.speed_spread,
                              speed_reversion=args.speed_reversion,
                              ground_noise_mm=args.ground_noise,
                              relocate_share=args.relocate_share,
                              relocate_search=args.relocate_search,
                              relocate_adaptive=not args.relocate_always,
                              mixture_resampling=args.mixture,
                              mixture_floor=args.mixture_floor,
                              mixture_switch=args.mixture_switch,
                              likelihood_scale=args.likelihood_scale,
                              calibrate_height=not args.no_height_calibration)
    initial = InitialPose.load(args.init_pose) if args.init_pose else None
    with CaptureBundle.open(args.bundle) as bundle:
        total = bundle.n_frames
    update, close = progress_callback(total, f"track {args.method}")
    try:
        result = track_result(track_bundle(args.bundle, args.model, args.method, settings,
                                           args.seed, args.out, initial, update))
    finally:
        close()
    print(f"{result['frames']} frames in {result['seconds']:.1f} s: {result['fps']:.1f} "
          "frames/s", file=sys.stderr)
    return result

