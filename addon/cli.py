"""Headless entry: run the add-on's steps from a command line, without the UI.

One shot, from two walk videos to a walking character (``make``)::

    python -m addon.cli make --side side.mp4 --front front.mp4 [--camera camera.json |
        --side-distance-m 3.5 --focal-px 560 ...] --out DIR [--name NAME] [--cycles N] [--force]

writes ``DIR/features.json``, ``sheet.png``, ``blend_rates.json``, ``character.blend`` and
``preview.mp4`` (see :func:`addon.pipeline.make`).  Without camera options the virtual
studio's camera is assumed (3.5 m, 560 px).  Nothing existing is replaced unless ``--force``
(checked before any work starts), and a ``make`` that fails leaves nothing of its own in DIR
(the outputs are moved into place together at the end; earlier results stay as they were).

Step by step, through the same :mod:`addon.pipeline` steps (the panel's buttons call the same
services; no add-on registration is needed)::

    python -m addon.cli --side walk_side.mp4 --front walk_front.mp4 --output-dir out/ \
        --solve --build --preview --export GLB --save-blend out/person.blend

While rendering and saving, Blender's own output goes to ``make.log`` in the output folder
(``blender.log`` for the step-by-step run); the terminal shows one progress line.

With a Blender binary instead of the bpy module (Blender passes what follows ``--`` to the
script; ``--python-exit-code 1`` turns a crash into exit code 1)::

    blender -b --python-exit-code 1 --python addon/cli.py -- make --side S --front F --out DIR

(run it from the repository root, or give the full path of ``addon/cli.py``; the script puts
the repository on ``sys.path`` itself).  Blender's own Python has numpy but not SciPy, OpenCV
or cvxpy: either install the extension (``python3 build.py extension``, then *Install from
Disk*; its wheels are then on Blender's path, and its own copy runs as
``blender -b --python <user extensions>/user_default/gait_character/cli.py -- make ...``), or
let a repository run find the venv's packages with
``PYTHONPATH=.venv/lib/python3.11/site-packages`` (Blender 5.0 runs Python 3.11 too).  There, write ``--walk-cycles N`` instead of
``--cycles N``: Blender's Cycles add-on reads the arguments after ``--`` too, and takes
``--cycles`` for an ambiguous abbreviation of its ``--cycles-device`` (it exits with
"ambiguous option" before the script runs).

Exit codes: 0 done, 2 bad input (one line on stderr naming the file or parameter, and what to
do), 130 cancelled with Ctrl-C; anything else is a bug (traceback on stderr).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["main", "build_parser", "build_make_parser", "run_make"]


def _cli_common():
    """``gait_core._cli_common``: the parser, camera options and progress both CLIs share."""
    from .services import core

    return core.gait_core_module("_cli_common")


def _studio():
    """``gait_core.defaults`` (the studio's camera and image size)."""
    from .services import core

    return core.gait_core_module("defaults")


def build_make_parser() -> argparse.ArgumentParser:
    common = _cli_common()
    parser = common.OneLineParser(prog="python -m addon.cli make",
                            description="From a side and a front walk video to a walking character: "
                                        "features.json, sheet.png, blend_rates.json, character.blend, preview.mp4.")
    parser.add_argument("--side", type=Path, required=True, help="side-view walk video")
    parser.add_argument("--front", type=Path, help="front-view walk video (without it, width is not measured)")
    parser.add_argument("--side-background", type=Path, help="empty-scene clip of the side camera")
    parser.add_argument("--front-background", type=Path, help="empty-scene clip of the front camera")
    parser.add_argument("--key", default="auto", metavar="green|blue|none|B,G,R|auto", help="segmentation")
    parser.add_argument("--key-tolerance", type=float, help="chroma-key tolerance")
    cam = common.add_camera_options(parser, studio_default=True)
    cam.add_argument("--calibration", type=Path,
                     help="the camera's calibration (python3 build.py calibrate --camera camera.json ...)")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument("--name", default=None, help="character name (default: the video's folder name)")
    parser.add_argument("--cycles", "--walk-cycles", dest="cycles", type=int, default=4,
                        help="gait cycles of the walk (default 4); with a Blender binary write --walk-cycles")
    parser.add_argument("--preview-size", type=int, nargs=2, metavar=("W", "H"),
                        default=(_studio().STUDIO_WIDTH_PX, _studio().STUDIO_HEIGHT_PX),
                        help="preview video size, pixels (default: the studio's, "
                             f"{_studio().STUDIO_WIDTH_PX} {_studio().STUDIO_HEIGHT_PX})")
    parser.add_argument("--no-asymmetry", action="store_true", help="do not apply left/right asymmetry")
    parser.add_argument("--no-match-stride", action="store_true",
                        help="keep the blend's own stride (speed may then differ from the measurement)")
    parser.add_argument("--force", action="store_true", help="replace existing results in --out")
    parser.add_argument("--onto", metavar="RIG.blend:ARMATURE",
                        help="also put the walk on your own armature: writes <out>/<RIG>.gait.blend")
    parser.add_argument("--quiet", action="store_true", help="print nothing but errors")
    return parser


def _parse_key(text: str):
    """The same ``--key`` rules as ``python -m gait_core measure``."""
    from .services import core

    return core.gait_core_module("cli").parse_key(text)


def run_make(args) -> int:
    from . import pipeline
    from .services import core

    errors = core.gait_core().errors
    if args.cycles < 1 or args.cycles > 200:
        raise errors.GaitInputError(f"--cycles {args.cycles} is outside 1..200.", source="command line",
                                    hint="Give the number of gait cycles (two steps each) to animate, e.g. 4.")
    if min(args.preview_size) < 16 or max(args.preview_size) > 8192:
        raise errors.GaitInputError(f"--preview-size {args.preview_size[0]} {args.preview_size[1]} is outside "
                                    "16..8192 pixels.", source="command line")
    for path, what in ((args.side, "side video"), (args.front, "front video"),
                       (args.side_background, "side background clip"),
                       (args.front_background, "front background clip")):
        if path is not None and not path.exists():
            raise errors.InputFileError(f"{what} not found.", source=str(path), hint="Check the path.")
    if args.onto and (":" not in args.onto or not Path(args.onto.rpartition(":")[0]).is_file()):
        raise errors.InputFileError("--onto wants an existing .blend and an armature name, FILE.blend:ARMATURE.",
                                    source=args.onto, hint="e.g. --onto hero.blend:Armature")
    camera = _cli_common().camera_from_args(args, studio_default=True)
    options = {"key": _parse_key(args.key), "key_tolerance": args.key_tolerance, "fps": args.fps}
    if args.side_background is not None:
        options["side_background"] = args.side_background
    if args.front_background is not None:
        options["front_background"] = args.front_background
    from .services.console import ProgressLine

    with ProgressLine(prefix="make: ", quiet=args.quiet) as progress:
        result = pipeline.make(args.side, args.front, out_dir=args.out, camera=camera, name=args.name,
                               calibration=args.calibration,
                               cycles=args.cycles, force=args.force, preview_size=tuple(args.preview_size),
                               asymmetry=not args.no_asymmetry, match_stride=not args.no_match_stride,
                               log=progress.say, progress=progress, **options)
    if not args.quiet:
        print(result.summary())
    if args.onto:  # the user's own rig (services.retarget): a new file beside the outputs
        blend, _colon, armature = args.onto.rpartition(":")
        out, applied = pipeline.apply_gait_to_file(blend, armature, args.out / "features.json",
                                                   out=args.out / f"{Path(blend).stem}.gait.blend",
                                                   overwrite=args.force, name=args.name, cycles=args.cycles)
        if not args.quiet:
            print(f"{applied.summary()}; saved {out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    common = _cli_common()
    parser = common.OneLineParser(prog="python -m addon.cli",
                                  description="Gait Character without the UI: measure, solve, build, render, export.")
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--side", type=Path, help="side-view walk video (measured first)")
    source.add_argument("--features", type=Path, help="features JSON to start from instead of measuring")
    parser.add_argument("--front", type=Path, help="front-view walk video")
    parser.add_argument("--side-background", type=Path, help="empty-scene clip of the side camera")
    parser.add_argument("--front-background", type=Path, help="empty-scene clip of the front camera")
    parser.add_argument("--key", choices=["auto", "green", "blue", "none"], default="auto", help="segmentation")
    cam = common.add_camera_options(parser, studio_default=True)
    cam.add_argument("--calibration", type=Path, help="the camera's calibration file, for --solve")
    parser.add_argument("--output-dir", type=Path, required=True, help="folder for every output")
    parser.add_argument("--name", default="", help="file-name stem of the outputs (default: the video's)")
    parser.add_argument("--solve", action="store_true", help="solve the blend rates")
    parser.add_argument("--build", action="store_true", help="build the character")
    parser.add_argument("--cycles", "--walk-cycles", dest="cycles", type=int,
                        help="gait cycles of the walk animation (with a Blender binary: --walk-cycles)")
    parser.add_argument("--no-asymmetry", action="store_true", help="do not apply left/right asymmetry")
    parser.add_argument("--preview", action="store_true", help="Workbench preview render (PNG)")
    parser.add_argument("--preview-size", type=int, nargs=2, metavar=("W", "H"),
                        default=(_studio().STUDIO_WIDTH_PX, _studio().STUDIO_HEIGHT_PX))
    parser.add_argument("--export", action="append", choices=["GLB", "GLTF", "FBX"], default=[],
                        help="export format (repeatable)")
    parser.add_argument("--save-blend", type=Path, help="save the resulting .blend here")
    parser.add_argument("--force", action="store_true", help="replace existing output files")
    return parser


def _output_stem(args) -> str:
    """The outputs' file-name stem: --name, else the person the inputs name."""
    from . import pipeline
    from .services import paths

    if args.name:
        return paths.safe_stem(args.name)
    if args.side is not None:
        return pipeline._default_name(args.side, args.front)
    return pipeline._name_from(str(args.features))


def run(args) -> int:
    """The step-by-step run: each step one :mod:`addon.pipeline` call, in order."""
    from . import pipeline
    from .services import console, core, export

    errors = core.gait_core().errors
    out = args.output_dir
    stem = _output_stem(args)
    say = lambda line: print(f"gait_character: {line}", file=sys.stderr, flush=True)   # noqa: E731
    if args.cycles is not None and not 1 <= args.cycles <= 200:
        raise errors.GaitInputError(f"--cycles {args.cycles} is outside 1..200.", source="command line",
                                    hint="Give the number of gait cycles (two steps each) to animate, e.g. 4.")
    features_path = sheet_path = None
    if args.features is not None:
        say("load features")
        from .services import results

        features, features_path = args.features, args.features.absolute()
        sheet_path = results.sheet_next_to(features_path)   # <stem>.sheet.png beside it, if measured so
    else:
        say("measure")
        camera = _cli_common().camera_from_args(args, studio_default=True)
        options = {"key": _parse_key(args.key), "fps": args.fps}
        for name in ("side_background", "front_background"):
            if getattr(args, name) is not None:
                options[name] = getattr(args, name)
        features_path, sheet_path = (out / f"{stem}.features.json").absolute(), (out / f"{stem}.sheet.png").absolute()
        out.mkdir(parents=True, exist_ok=True)
        features = pipeline.measure(args.side, args.front, camera=camera, features_path=features_path,
                                    sheet_path=sheet_path, force=args.force, **options).features
    rates = None
    if args.solve:
        say("solve blend rates")
        rates = pipeline.solve(features, calibration=args.calibration)
    if args.build:
        say("build character")
        pipeline.build(features, rates if rates is not None else {}, name=stem,
                       cycles=args.cycles or 4, asymmetry=not args.no_asymmetry, features_path=features_path,
                       sheet_path=sheet_path)
    blender_log = out / "blender.log"
    if args.preview:
        say("preview render")
        out.mkdir(parents=True, exist_ok=True)
        with console.blender_output_to(blender_log):
            target = pipeline.render_preview(out / f"{stem}.preview.png", width_px=args.preview_size[0],
                                             height_px=args.preview_size[1], still=True, overwrite=args.force)
        say(f"wrote {target}")
    for fmt in dict.fromkeys(args.export):
        say(f"export {fmt}")
        with console.blender_output_to(blender_log):
            target = pipeline.export(out / f"{stem}{export.FORMATS[fmt][0]}", fmt=fmt, overwrite=args.force)
        say(f"wrote {target}")
    if args.save_blend is not None:
        # Atomically, as a copy (a full disk leaves no half .blend), never over an existing file
        # unless --force.
        with console.blender_output_to(blender_log):
            target = pipeline.save_blend(args.save_blend.resolve(), overwrite=args.force)
        say(f"saved {target}")
    return 0


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    _cli_common().quiet_video_decoders()
    from .services import core

    try:
        if argv[:1] == ["make"]:
            args = build_make_parser().parse_args(argv[1:])
            try:
                return run_make(args)
            except core.user_errors() as error:
                # Anything else from make is a bug and keeps its traceback (exit 1).
                print(f"error: {core.error_message(error)}", file=sys.stderr)
                return 2
        return run(build_parser().parse_args(argv))
    except core.user_errors() as error:
        print(f"error: {core.error_message(error)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\ncancelled", file=sys.stderr)
        return 130


def _script_argv() -> list[str]:
    """Arguments after ``--`` (Blender's convention), else everything after the program name."""
    return sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]


def _package_of_this_file() -> str:
    """The package name this file belongs to, importable: an enabled extension's own
    (``bl_ext.<repo>.gait_character``, already imported by Blender), else the folder's name
    (``addon``) with its parent folder put on ``sys.path``."""
    here = Path(__file__).resolve().parent
    for name, module in list(sys.modules.items()):
        location = getattr(module, "__file__", None)
        if location and name.count(".") >= 1 and Path(location).resolve() == here / "__init__.py":
            return name
    sys.path.insert(0, str(here.parent))
    return here.name


if __name__ == "__main__":
    if not __package__:
        # ``blender --python addon/cli.py -- ...``: run as a plain file; import the package properly.
        import importlib

        sys.exit(importlib.import_module(f"{_package_of_this_file()}.cli").main(_script_argv()))
    sys.exit(main(_script_argv()))
