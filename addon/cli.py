"""Headless entry: run the add-on's steps from a command line, without the UI.

With the bpy module (repository run)::

    python -m addon.cli --side walk_side.mp4 --front walk_front.mp4 --output-dir out/ \\
        --solve --build --preview --export GLB --save-blend out/person.blend

With Blender itself (after ``--`` Blender passes the rest to the script)::

    blender --background --python addon/cli.py -- --features out/walk.features.json --solve --build

Each step is the same operator the panel's button runs (``gait_character.*``), so the
results, the files written and the refusal to overwrite (without ``--force``) are the same.
Exit codes: 0 done, 2 bad input (one line on stderr naming the file or parameter), 130
cancelled with Ctrl-C.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["main", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m addon.cli",
                                     description="Gait Character without the UI: measure, solve, build, render, export.")
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--side", type=Path, help="side-view walk video (measured first)")
    source.add_argument("--features", type=Path, help="features JSON to start from instead of measuring")
    parser.add_argument("--front", type=Path, help="front-view walk video")
    parser.add_argument("--side-background", type=Path, help="empty-scene clip of the side camera")
    parser.add_argument("--front-background", type=Path, help="empty-scene clip of the front camera")
    parser.add_argument("--key", choices=["auto", "green", "blue", "none"], default="auto", help="segmentation")
    parser.add_argument("--camera", type=Path, help="camera.json of the virtual studio")
    parser.add_argument("--side-distance-m", type=float, help="side camera to walking line, metres (default 3.5)")
    parser.add_argument("--focal-px", type=float, help="focal length, pixels (default 560)")
    parser.add_argument("--fps", type=float, help="frame rate (default: the video's)")
    parser.add_argument("--output-dir", type=Path, required=True, help="folder for every output")
    parser.add_argument("--name", default="", help="file-name stem of the outputs (default: the video's)")
    parser.add_argument("--solve", action="store_true", help="solve the blend rates")
    parser.add_argument("--build", action="store_true", help="build the character")
    parser.add_argument("--cycles", type=int, help="gait cycles of the walk animation")
    parser.add_argument("--no-asymmetry", action="store_true", help="do not apply left/right asymmetry")
    parser.add_argument("--preview", action="store_true", help="Workbench preview render (PNG)")
    parser.add_argument("--preview-size", type=int, nargs=2, metavar=("W", "H"), default=(640, 480))
    parser.add_argument("--export", action="append", choices=["GLB", "GLTF", "FBX"], default=[],
                        help="export format (repeatable)")
    parser.add_argument("--save-blend", type=Path, help="save the resulting .blend here")
    parser.add_argument("--force", action="store_true", help="replace existing output files")
    return parser


def _addon_module():
    """The add-on package this file belongs to (``addon`` or ``bl_ext.<repo>.gait_character``)."""
    import importlib

    return importlib.import_module(__package__)


def _settings_from_args(settings, args) -> None:
    settings.output_dir = str(args.output_dir)
    settings.output_name = args.name
    settings.overwrite = bool(args.force)
    for name in ("front", "side_background", "front_background"):
        value = getattr(args, name)
        if value is not None:
            setattr(settings, {"front": "front_video"}.get(name, name), str(value))
    if args.side is not None:
        settings.side_video = str(args.side)
    settings.key_mode = args.key.upper()
    if args.camera is not None:
        settings.camera_file = str(args.camera)
    if args.side_distance_m is not None:
        settings.side_distance_m = args.side_distance_m
    if args.focal_px is not None:
        settings.focal_px = args.focal_px
    if args.fps is not None:
        settings.fps = args.fps
    if args.cycles is not None:
        settings.cycles = args.cycles
    settings.asymmetry = not args.no_asymmetry
    settings.preview_width_px, settings.preview_height_px = args.preview_size


def _error_line(error: RuntimeError) -> str:
    # bpy.ops raises RuntimeError("Error: <report>") for an operator's ERROR report.
    text = str(error).strip()
    return text[len("Error: "):] if text.startswith("Error: ") else text


def run(args) -> int:
    import bpy

    package = _addon_module()
    if not hasattr(bpy.types.Scene, "gait_character"):
        package.register()
    ops = bpy.ops.gait_character
    settings = bpy.context.scene.gait_character
    _settings_from_args(settings, args)
    steps = [("load features", lambda: ops.load_features(filepath=str(args.features)))] if args.features else \
        [("measure", lambda: ops.measure())]
    if args.solve:
        steps.append(("solve blend rates", lambda: ops.solve_blend_rates()))
    if args.build:
        steps.append(("build character", lambda: ops.build_character()))
    if args.preview:
        steps.append(("preview render", lambda: ops.preview_render()))
    for fmt in dict.fromkeys(args.export):
        steps.append((f"export {fmt}", lambda fmt=fmt: ops.export(format=fmt)))
    for label, step in steps:
        print(f"gait_character: {label}", file=sys.stderr, flush=True)
        if 'FINISHED' not in step():
            print(f"gait_character: {label} did not finish", file=sys.stderr)
            return 2
    if args.save_blend is not None:
        target = args.save_blend.resolve()
        if target.exists() and not args.force:
            print(f"error: {target}: exists already; not overwritten. Hint: pass --force to replace it.",
                  file=sys.stderr)
            return 2
        target.parent.mkdir(parents=True, exist_ok=True)
        bpy.ops.wm.save_as_mainfile(filepath=str(target), check_existing=False)
        print(f"gait_character: saved {target}", file=sys.stderr)
    return 0


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return run(args)
    except RuntimeError as error:
        print(f"error: {_error_line(error)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\ncancelled", file=sys.stderr)
        return 130


def _script_argv() -> list[str]:
    """Arguments after ``--`` (Blender's convention), else everything after the program name."""
    return sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]


if __name__ == "__main__":
    if not __package__:
        # ``blender --python addon/cli.py``: run as a plain file; import the package properly.
        sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
        import addon.cli

        sys.exit(addon.cli.main(_script_argv()))
    sys.exit(main(_script_argv()))
