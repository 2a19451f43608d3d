"""Command line: ``python -m gait_core measure ...``, ``combine ...`` and ``measure-many ...``.

Exit codes: 0 success, 2 bad input (one line on stderr naming the file or parameter, what is
wrong and what to do), 130 cancelled with Ctrl-C.  Anything else is a bug: please report it.
``measure-many`` goes on past a walk that fails (its error line names the walk) and exits with 2
at the end if any did; the features files of the others are written.

The outputs (``--out`` and ``--sheet``) are written all or nothing: both complete, or neither
changed (a full disk or Ctrl-C while writing leaves no half file and no lone features file).
The video decoders' own console chatter (FFmpeg's "moov atom not found", OpenCV's warnings)
is silenced so that the one error line stays one line; set ``OPENCV_LOG_LEVEL`` /
``OPENCV_FFMPEG_LOGLEVEL`` to see it again.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from ._cli_common import (OneLineParser, add_camera_options, camera_from_args, parse_key, quiet_video_decoders,
                          sheet_png, stage_progress)
from .errors import CameraParameterError, GaitInputError, OutputFileError
from .features import GaitFeatures

__all__ = ["main", "build_parser", "parse_key", "quiet_video_decoders", "sheet_png"]


def build_parser() -> argparse.ArgumentParser:
    """The ``python -m gait_core`` parser: ``measure``, ``combine``, ``measure-many``.

    Returns
    -------
    argparse.ArgumentParser
    """
    parser = OneLineParser(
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
    add_camera_options(m)
    out = m.add_argument_group("output")
    out.add_argument("--out", type=Path, required=True, help="features JSON to write")
    out.add_argument("--sheet", type=Path, help="measurement sheet PNG to write")
    out.add_argument("--force", action="store_true", help="replace existing output files")
    out.add_argument("--quiet", action="store_true", help="print nothing but errors")

    c = commands.add_parser(
        "combine", help="combine the features of several walks of one person",
        description="Average the features files of several walks of one person (same cameras and frame "
                    "rates) into one: a steadier measurement than any one walk.")
    c.add_argument("walks", type=Path, nargs="+", metavar="WALK.json", help="features files written by 'measure'")
    c.add_argument("--out", type=Path, required=True, help="combined features JSON to write")
    c.add_argument("--force", action="store_true", help="replace an existing output file")
    c.add_argument("--quiet", action="store_true", help="print nothing but errors")

    b = commands.add_parser(
        "measure-many", help="measure many walks, one folder each, one worker process per core",
        description="Measure every walk folder given (side.<video> and/or front.<video>, optional "
                    "side_background.<video>, front_background.<video> and camera.json) in parallel, "
                    "one worker process per CPU core, each kept to a core of its own. Writes "
                    "OUT_DIR/<folder name>.features.json per walk; a walk that fails is reported and "
                    "the others go on.")
    b.add_argument("folders", type=Path, nargs="+", metavar="FOLDER", help="walk folders")
    b.add_argument("--out-dir", type=Path, required=True, help="folder for the features files (created)")
    b.add_argument("--camera", type=Path, help="camera.json for the walks whose folder has none")
    b.add_argument("--jobs", type=int, default=None,
                   help="worker processes (default: one per CPU core this process may use)")
    b.add_argument("--key", default="auto", metavar="green|blue|none|B,G,R|auto", help="as for measure")
    b.add_argument("--key-tolerance", type=float, default=None, help="as for measure")
    b.add_argument("--fps", type=float, help="as for measure")
    b.add_argument("--force", action="store_true", help="measure again walks whose features file exists")
    b.add_argument("--quiet", action="store_true", help="print nothing but errors")
    return parser


def _check_options(args) -> None:
    """The cheap checks, before any video is opened: numbers in range, outputs writable."""
    _check_numbers(args)
    targets = [t for t in (args.out, args.sheet) if t is not None]
    if len(targets) == 2 and targets[0].absolute() == targets[1].absolute():
        raise OutputFileError("is given for both --out and --sheet.", source=str(args.out),
                              hint="Give the sheet its own name, e.g. sheet.png.")
    for option, target, example in (("--out", args.out, "features.json"), ("--sheet", args.sheet, "sheet.png")):
        if target is not None:
            _check_output(option, target, example=example, force=args.force)


def _check_numbers(args) -> None:
    """``--fps`` and ``--key-tolerance`` positive (and a plausible frame rate)."""
    for option, value in (("--fps", args.fps), ("--key-tolerance", args.key_tolerance)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise CameraParameterError(f"{option} {value:g} must be a positive number.", source="command line",
                                       hint="--fps is frames per second, e.g. 30; omit it to use the video's own."
                                       if option == "--fps" else "Omit it to use the default tolerance.")
    if args.fps is not None and args.fps > 1000:
        raise CameraParameterError(f"--fps {args.fps:g} is not a plausible frame rate (at most 1000).",
                                   source="command line", hint="Give frames per second, e.g. 30.")


def _check_output(option: str, target: Path, *, example: str, force: bool) -> None:
    """An output path that can be written: not a folder, not an existing file (unless
    ``force``), not under a file."""
    if target.is_dir():
        raise OutputFileError(f"is a folder; {option} needs a file name.", source=str(target),
                              hint=f"E.g. {option} {target / example}.")
    if target.exists() and not force:
        raise OutputFileError("exists already; not overwritten.", source=str(target),
                              hint="Choose another name, or pass --force to replace it.")
    folder = target.parent if str(target.parent) else Path(".")
    existing = next((p for p in (folder, *folder.parents) if p.exists()), None)
    if existing is not None and not existing.is_dir():
        raise OutputFileError(f"cannot be written: {existing} is a file, not a folder.", source=str(target),
                              hint=f"Choose another {option} path.")


def run_measure(args) -> int:
    """``measure``: the features file (and the sheet) of one walk.

    Parameters
    ----------
    args : argparse.Namespace
        As :func:`build_parser` parses it.

    Returns
    -------
    int
        The exit code (0).
    """
    from .features import write_files_atomic
    from .pipeline import measure_walk

    if args.side is None and args.front is None:
        raise GaitInputError("nothing to measure.", source="command line", hint="Pass --side and/or --front.")
    _check_options(args)
    camera = camera_from_args(args)
    progress, progress_done = stage_progress(quiet=args.quiet)
    result = measure_walk(side=args.side, front=args.front, camera=camera,
                          side_background=args.side_background, front_background=args.front_background,
                          key=parse_key(args.key), key_tolerance=args.key_tolerance, fps=args.fps,
                          progress=progress)
    progress_done()
    payloads = {args.out: result.features.to_json().encode("utf-8")}
    if args.sheet is not None:
        payloads[args.sheet] = sheet_png(result)
    write_files_atomic(payloads, force=args.force)
    if not args.quiet:
        print(result.summary())
        print(f"wrote {args.out}" + (f" and {args.sheet}" if args.sheet else ""))
    return 0


def run_combine(args) -> int:
    """``combine``: several walks' features files into one.

    Parameters
    ----------
    args : argparse.Namespace
        As :func:`build_parser` parses it.

    Returns
    -------
    int
        The exit code (0).
    """
    from .combine import combine_walks
    from .features import write_json_atomic

    if len(args.walks) < 2:
        raise GaitInputError("combine needs two or more walks.", source="command line",
                             hint="Pass the features files of several walks: combine a.json b.json --out person.json.")
    _check_output("--out", args.out, example="person.features.json", force=args.force)
    if any(args.out.absolute() == walk.absolute() for walk in args.walks):
        raise OutputFileError("is one of the walks; it would be replaced by the combination.", source=str(args.out),
                              hint="Give the combined features their own name.")
    walks = [GaitFeatures.load(path) for path in args.walks]
    combined = combine_walks(walks, names=[str(p) for p in args.walks])
    write_json_atomic(args.out, combined.to_json(), force=args.force)
    if not args.quiet:
        spread = combined.details.get("walk_spread", {})
        shown = ", ".join(f"{name} {100 * cv:.1f} %" for name, cv in spread.items()
                          if name in ("gait_period_s", "speed_m_per_s", "height_m", "arm_swing_front_left",
                                      "arm_swing_front_right"))
        print(f"combined {len(walks)} walks" + (f"; spread walk to walk: {shown}" if shown else ""))
        for warning in combined.warnings:
            if not warning.startswith(tuple(f"{p}: " for p in args.walks)):
                print(f"note: {warning}")
        print(f"wrote {args.out}")
    return 0


def run_measure_many(args) -> int:
    """``measure-many``: a features file per walk folder.

    Parameters
    ----------
    args : argparse.Namespace
        As :func:`build_parser` parses it.

    Returns
    -------
    int
        The exit code: 0, or 2 if any walk failed.
    """
    import time

    from .batch import measure_many, walk_from_folder
    from .camera import CameraSetup
    from .features import write_json_atomic

    _check_numbers(args)
    if args.jobs is not None and args.jobs < 1:
        raise GaitInputError(f"--jobs {args.jobs} must be 1 or more.", source="command line",
                             hint="Omit it for one worker per CPU core.")
    if args.out_dir.exists() and not args.out_dir.is_dir():
        raise OutputFileError("is a file; --out-dir needs a folder.", source=str(args.out_dir))
    names: dict = {}
    for folder in args.folders:
        other = names.setdefault(folder.name, folder)
        if other != folder:
            raise GaitInputError(f"{other} and {folder} have the same name; their features files would "
                                 "collide.", source="command line", hint="Rename one of the folders.")
    camera = CameraSetup.load(args.camera) if args.camera is not None else None
    key = parse_key(args.key)
    args.out_dir.mkdir(parents=True, exist_ok=True)
    total = len(args.folders)
    walks, failed, kept = [], [], 0
    for folder in args.folders:
        target = args.out_dir / f"{folder.name}.features.json"
        if target.exists() and not args.force:
            kept += 1
            if not args.quiet:
                print(f"{folder.name}: kept {target} (exists; --force measures again)")
            continue
        try:
            walks.append(walk_from_folder(folder, camera=camera))
        except GaitInputError as error:   # reported with the others' results; the batch goes on
            failed.append(folder.name)
            print(f"{folder.name}: error: {error.message}", file=sys.stderr)
    def fmt(value, unit, digits=2):
        return "—" if value is None else f"{value:.{digits}f} {unit}"

    started, done = time.perf_counter(), 0
    for result in measure_many(walks, camera=camera, workers=args.jobs, key=key,
                               key_tolerance=args.key_tolerance, fps=args.fps):
        name = result.walk.name
        if result.features is None:
            failed.append(name)
            message = result.error
            if result.details:   # a bug: its traceback goes to a file, for the report, not on screen
                report = args.out_dir / f"{name}.internal-error.txt"
                try:
                    report.write_text(f"{name}: {result.error}\n\n{result.details}", encoding="utf-8")
                    message += f" The details are in {report}."
                except OSError as error:
                    message += f" (Its details could not be written to {report}: {error.strerror}.)"
            print(f"{name}: error: {message}", file=sys.stderr)
            continue
        target = args.out_dir / f"{name}.features.json"
        write_json_atomic(target, result.features.to_json(), force=True)
        done += 1
        if not args.quiet:
            f = result.features
            print(f"{name}: height {fmt(f.height_m, 'm')}, speed {fmt(f.speed_m_per_s, 'm/s')}, period "
                  f"{fmt(f.gait_period_s, 's')} ({result.seconds:.2f} s) -> {target}"
                  + (f"; {len(f.warnings)} warning(s) in the file" if f.warnings else ""))
    wall = time.perf_counter() - started
    order = {folder.name: k for k, folder in enumerate(args.folders)}
    failed.sort(key=order.get)
    if not args.quiet:
        rate = f" in {wall:.1f} s ({60 * done / wall:.0f} a minute)" if done and wall > 0 else ""
        print(f"measured {done} of {total} walks{rate}" + (f"; kept {kept}" if kept else "")
              + (f"; {len(failed)} failed: {', '.join(failed)}" if failed else ""))
    return 2 if failed else 0


def main(argv=None) -> int:
    """``python -m gait_core``.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0 success, 2 bad input (one line on stderr), 130 cancelled.
    """
    quiet_video_decoders()
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if args.command == "measure":
            return run_measure(args)
        if args.command == "combine":
            return run_combine(args)
        if args.command == "measure-many":
            return run_measure_many(args)
        parser.error(f"unknown command {args.command!r}")
    except GaitInputError as error:
        print(f"error: {error.message}", file=sys.stderr)
        return error.exit_code
    except KeyboardInterrupt:
        print("\ncancelled", file=sys.stderr)
        return 130
    return 0
