"""``python -m addon.batch SOURCE --out OUT``: a character for every person (see ``--help``)."""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from gait_core.defaults import STUDIO_HEIGHT_PX, STUDIO_WIDTH_PX


class _OneLineParser(argparse.ArgumentParser):
    """Usage errors as one line on stderr, exit code 2 (like every other bad input)."""

    def error(self, message):
        self.exit(2, f"error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _OneLineParser(
        prog="python -m addon.batch",
        description="A walking character for every person: features, sheet, blend rates, .blend, preview "
                    "and glTF in OUT/<person>/, and OUT/report.json / report.html. Re-runs make only "
                    "what is new, changed or failed.")
    parser.add_argument("source", type=Path,
                        help="folder of person folders (side.<video>, optional front.<video>, camera.json), "
                             "or a manifest .csv/.json (person, side, front, camera)")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument("--camera", type=Path, help="camera.json for people without their own (the booth's)")
    parser.add_argument("--calibration", type=Path, help="the camera's calibration (python3 build.py calibrate)")
    parser.add_argument("--jobs", type=int, help="people made at once on this machine (default: one per core)")
    parser.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                        help="run on this Dask scheduler's workers instead (shared paths; pip install "
                             "dask[distributed])")
    parser.add_argument("--python", help="interpreter with bpy for each person (default: this one)")
    chain = parser.add_argument_group("each character (as python -m addon.cli make)")
    chain.add_argument("--cycles", type=int, default=4, help="gait cycles of the walk (default 4)")
    chain.add_argument("--preview-size", type=int, nargs=2, metavar=("W", "H"),
                       default=(STUDIO_WIDTH_PX, STUDIO_HEIGHT_PX),
                       help=f"preview video size, pixels (default: the studio's, {STUDIO_WIDTH_PX} {STUDIO_HEIGHT_PX})")
    chain.add_argument("--no-gltf", action="store_true", help="no glTF (GLB) export")
    chain.add_argument("--key", default="auto", metavar="green|blue|none|B,G,R|auto", help="segmentation")
    chain.add_argument("--key-tolerance", type=float, help="chroma-key tolerance")
    chain.add_argument("--fps", type=float, help="frame rate (frame folders; overrides the videos')")
    chain.add_argument("--no-asymmetry", action="store_true", help="do not apply left/right asymmetry")
    chain.add_argument("--timeout-s", type=float, help="stop a person's Blender process after this long")
    parser.add_argument("--force", action="store_true", help="make everyone again, even where current")
    parser.add_argument("--watch", action="store_true", help="keep making new person folders as they arrive")
    parser.add_argument("--watch-timeout-s", type=float,
                        help="with --watch: stop after this long with nothing new (default: until Ctrl-C)")
    parser.add_argument("--settle-s", type=float, default=2.0,
                        help="with --watch: take a new folder once its files are unchanged this long (default 2)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar; error lines only")
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    os.environ.setdefault("OPENCV_LOG_LEVEL", "ERROR")
    from . import BatchInputError, ChainOptions, run_batch

    if not 1 <= args.cycles <= 200:
        print(f"error: --cycles {args.cycles} is outside 1..200.", file=sys.stderr)
        return 2
    if min(args.preview_size) < 16 or max(args.preview_size) > 8192:
        print(f"error: --preview-size {args.preview_size[0]} {args.preview_size[1]} is outside 16..8192 pixels.",
              file=sys.stderr)
        return 2
    options = ChainOptions(cycles=args.cycles, preview_size=tuple(args.preview_size), gltf=not args.no_gltf,
                           key=args.key, key_tolerance=args.key_tolerance, fps=args.fps,
                           asymmetry=not args.no_asymmetry)
    try:
        report = run_batch(args.source, args.out, camera=args.camera, calibration=args.calibration,
                           options=options, jobs=args.jobs, scheduler=args.scheduler, force=args.force,
                           watch=args.watch, watch_timeout_s=args.watch_timeout_s, settle_s=args.settle_s,
                           timeout_s=args.timeout_s, python=args.python, quiet=args.quiet)
    except BatchInputError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\ncancelled (the report lists who was made)", file=sys.stderr)
        return 130
    counts = report["counts"]
    if not args.quiet:
        print(f"made {counts['done']}, unchanged {counts['skipped']}, failed {counts['failed']} of "
              f"{len(report['people'])} in {report['wall_s']:.1f} s; report: {Path(report['out_dir']) / 'report.html'}")
    return 2 if counts["failed"] else 0


if __name__ == "__main__":
    sys.exit(main())
