"""``skysentry render``: synthetic sequences in the dataset layout."""

from __future__ import annotations

import argparse

__all__ = ["register"]


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    from .._args import nonneg_int, positive_int, probability, seed, size_wxh

    p = subparsers.add_parser(
        "render",
        help="render synthetic sky encounters with ground truth (dataset layout)",
        description=(
            "Render synthetic sequences. WHAT is 'paper15' (15 head-on encounters of a Cessna 172-sized "
            "intruder with a ScanEagle-like camera aircraft, plus clutter-only sequences), 'single' (one "
            "default encounter) or a JSON file with a SequenceConfig (as saved in render.json)."
        ),
    )
    p.add_argument("what", metavar="WHAT", help="'paper15', 'single' or CONFIG.json")
    p.add_argument(
        "--out", required=True, help="output folder (a data set for paper15, a sequence otherwise)"
    )
    p.add_argument(
        "--seed", type=seed, default=None, help="random seed (default 0; overrides the JSON's seed)"
    )
    p.add_argument(
        "--size",
        type=size_wxh(minimum=16, maximum=8192, max_pixels=2**25),
        default=None,
        help="image size WIDTHxHEIGHT (paper15 default 640x480)",
    )
    p.add_argument(
        "--frames", type=positive_int(100_000), default=None, help="frames per sequence (paper15 default 300)"
    )
    p.add_argument(
        "--encounters", type=nonneg_int(1000), default=15, help="paper15: number of encounters (default 15)"
    )
    p.add_argument(
        "--clutter",
        type=nonneg_int(1000),
        default=3,
        help="paper15: number of clutter-only sequences (default 3)",
    )
    p.add_argument(
        "--onset-fraction",
        type=probability,
        default=0.6,
        help="paper15: fraction of frames before the intruder appears",
    )
    p.add_argument(
        "--format",
        choices=("png", "mkv"),
        default="png",
        help="lossless output: PNG frames or FFV1 video.mkv",
    )
    p.add_argument("--overwrite", action="store_true", help="replace existing output")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    import dataclasses

    from ..errors import InvalidValueError
    from .config import SequenceConfig
    from .encounter import render_sequence, scene_from_json
    from .paper15 import Paper15Config, render_paper15

    if args.frames is not None and args.frames < 1:
        raise InvalidValueError(f"--frames must be >= 1, got {args.frames}")
    if args.what == "paper15":
        kw: dict[str, object] = {
            "n_encounters": args.encounters,
            "n_clutter": args.clutter,
            "onset_fraction": args.onset_fraction,
            "fmt": args.format,
        }
        if args.seed is not None:
            kw["seed"] = args.seed
        if args.size is not None:
            kw["width"], kw["height"] = args.size
        if args.frames is not None:
            kw["n_frames"] = args.frames
        paths = render_paper15(args.out, Paper15Config(**kw), overwrite=args.overwrite)  # type: ignore[arg-type]
        print(f"wrote {len(paths)} sequences to {args.out}")
        return 0
    if args.what == "single":
        seq = SequenceConfig()
    else:
        seq = scene_from_json(args.what)
    scene = seq.scene
    if args.size is not None:
        scene = dataclasses.replace(
            scene, camera=dataclasses.replace(scene.camera, width=args.size[0], height=args.size[1])
        )
    if args.seed is not None:
        scene = dataclasses.replace(scene, seed=args.seed)
    seq = dataclasses.replace(seq, scene=scene, fmt=args.format)
    if args.frames is not None:
        seq = dataclasses.replace(seq, n_frames=args.frames)
    render_sequence(seq, args.out, overwrite=args.overwrite)
    print(f"wrote {seq.n_frames} frames to {args.out}")
    return 0
