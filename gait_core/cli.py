"""Command line: ``python -m gait_core measure ...``.

Exit codes: 0 success, 2 bad input (one line on stderr naming the file or parameter, what is
wrong and what to do), 130 cancelled with Ctrl-C.  Anything else is a bug: please report it.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .errors import CameraParameterError, GaitInputError, OutputFileError

__all__ = ["main", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m gait_core",
        description="Measure a person's gait personality from side and front walk videos.")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    m = commands.add_parser(
        "measure", help="measure features from a side (and front) walk video",
        description="Measure height, width, thickness, period, cadence, speed, step length, arm "
                    "swing, leg-phase asymmetry and stoop from the silhouettes of a walk.")
    views = m.add_argument_group("videos (mp4/avi/mov, or a folder of frames or of silhouettes)")
    views.add_argument("--side", type=Path, help="side-view video (walker passes left↔right)")
    views.add_argument("--front", type=Path, help="front-view video (walker approaches the camera)")
    views.add_argument("--side-background", type=Path, metavar="BG",
                       help="empty-scene clip or image of the side camera (background subtraction)")
    views.add_argument("--front-background", type=Path, metavar="BG",
                       help="empty-scene clip or image of the front camera")
    seg = m.add_argument_group("segmentation")
    seg.add_argument("--key", default="auto", metavar="green|blue|none|B,G,R|auto",
                     help="chroma-key colour; 'none' = background subtraction; 'auto' (default) picks "
                          "chroma key when the frames are dominated by green")
    seg.add_argument("--key-tolerance", type=float, default=None,
                     help="chroma-key tolerance (larger keys out more; default suits an evenly lit backdrop)")
    cam = m.add_argument_group("camera (or --camera camera.json from the virtual studio)")
    cam.add_argument("--camera", type=Path, help="camera.json (schema gait-camera/1)")
    cam.add_argument("--side-distance-m", type=float, help="side camera to walking line, metres")
    cam.add_argument("--front-distance-m", type=float,
                     help="front camera to the middle of the capture section, metres (informational)")
    cam.add_argument("--focal-px", type=float, help="focal length in pixels (both cameras)")
    cam.add_argument("--focal-mm", type=float, help="focal length in millimetres (with --sensor-width-mm)")
    cam.add_argument("--sensor-width-mm", type=float, help="sensor width in millimetres")
    cam.add_argument("--fps", type=float, help="frame rate; required for frame folders, overrides videos'")
    out = m.add_argument_group("output")
    out.add_argument("--out", type=Path, required=True, help="features JSON to write")
    out.add_argument("--sheet", type=Path, help="measurement sheet PNG to write")
    out.add_argument("--force", action="store_true", help="replace existing output files")
    out.add_argument("--quiet", action="store_true", help="print nothing but errors")
    return parser


def _camera_from_args(args, side_width_px=None):
    """Build the CameraSetup from --camera or the individual options."""
    from .camera import CameraSetup, ViewCamera, focal_px_from_mm

    if args.camera is not None:
        setup = CameraSetup.load(args.camera)
        if args.side_distance_m is not None or args.focal_px is not None or args.focal_mm is not None:
            raise CameraParameterError("give either --camera or the individual camera options, not both.",
                                       source="command line")
        return setup
    if args.side is not None and args.side_distance_m is None:
        raise CameraParameterError("--side-distance-m is required with --side (distance from the side "
                                   "camera to the walking line, metres).", source="command line",
                                   hint="Or pass --camera camera.json.")
    if args.focal_px is not None and args.focal_mm is not None:
        raise CameraParameterError("give --focal-px or --focal-mm with --sensor-width-mm, not both.",
                                   source="command line")
    focal_px = args.focal_px
    if focal_px is None:
        if args.focal_mm is None or args.sensor_width_mm is None:
            raise CameraParameterError("the focal length is missing.", source="command line",
                                       hint="Pass --focal-px F, or --focal-mm M with --sensor-width-mm S.")
        if side_width_px is None:
            raise CameraParameterError("cannot convert --focal-mm without the image width.", source="command line")
        focal_px = focal_px_from_mm(args.focal_mm, args.sensor_width_mm, side_width_px)
    side = ViewCamera(distance_m=args.side_distance_m, focal_px=focal_px, fps=args.fps) \
        if args.side is not None else None
    front = None
    if args.front is not None:
        front = ViewCamera(distance_m=args.front_distance_m or args.side_distance_m or 5.0,
                           focal_px=focal_px, fps=args.fps)
    return CameraSetup(side=side, front=front)


def _parse_key(text: str):
    text = text.strip().lower()
    if text in ("auto", "green", "blue", "none"):
        return text
    try:
        parts = tuple(int(p) for p in text.split(","))
    except ValueError:
        parts = ()
    if len(parts) != 3 or not all(0 <= p <= 255 for p in parts):
        raise GaitInputError(f"--key {text!r} is not a colour.", source="command line",
                             hint="Use green, blue, none, auto or B,G,R with values 0–255.")
    return parts


def _probe_width(path):
    """Image width of a video (for --focal-mm); cheap, opens the first frame only."""
    from .sources import open_frames

    with open_frames(path, fps=1.0) as frames:
        return frames.info.width_px


def run_measure(args) -> int:
    from .pipeline import measure_walk
    from .sheet import save_sheet

    if args.side is None and args.front is None:
        raise GaitInputError("nothing to measure.", source="command line", hint="Pass --side and/or --front.")
    for target in (args.out, args.sheet):
        if target is not None and target.exists() and not args.force:
            raise OutputFileError("exists already; not overwritten.", source=str(target),
                                  hint="Choose another name, or pass --force to replace it.")
    width = None
    if args.focal_px is None and args.focal_mm is not None and args.side is not None:
        width = _probe_width(args.side)
    camera = _camera_from_args(args, side_width_px=width)

    interactive = sys.stderr.isatty() and not args.quiet
    last = {"stage": None}

    def progress(fraction: float, stage: str) -> None:
        if interactive:
            print(f"\r  {stage:<28s} {100 * fraction:5.1f} %", end="", file=sys.stderr, flush=True)
        elif not args.quiet and stage != last["stage"]:  # logs get one line per stage
            print(f"  {stage} ...", file=sys.stderr, flush=True)
        last["stage"] = stage

    result = measure_walk(side=args.side, front=args.front, camera=camera,
                          side_background=args.side_background, front_background=args.front_background,
                          key=_parse_key(args.key), key_tolerance=args.key_tolerance, fps=args.fps,
                          progress=progress)
    if interactive:
        print(file=sys.stderr)
    result.features.save(args.out, force=args.force)
    if args.sheet is not None:
        save_sheet(result, args.sheet, force=args.force)
    if not args.quiet:
        print(result.summary())
        print(f"wrote {args.out}" + (f" and {args.sheet}" if args.sheet else ""))
    return 0


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if args.command == "measure":
            return run_measure(args)
        parser.error(f"unknown command {args.command!r}")
    except GaitInputError as error:
        print(f"error: {error.message}", file=sys.stderr)
        return error.exit_code
    except KeyboardInterrupt:
        print("\ncancelled", file=sys.stderr)
        return 130
    return 0
