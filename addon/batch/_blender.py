"""One person's Blender work, run as its own process by the batch (``python -m addon.batch._blender``).

``python -m addon.batch._blender [--gltf] make ARGS...`` runs ``python -m addon.cli make ARGS``
in this process (the batch's one interface to the chain), then, with ``--gltf``, opens the
saved ``.blend`` and exports the character beside it as GLB, unless make wrote one itself.
The exit code is make's (0 done, 2 bad input with one ``error:`` line), or 2 for an export
that fails.  Only this process imports bpy; the batch that starts it never does.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path


def _export_gltf(out: Path) -> Path:
    import bpy

    from .. import pipeline
    from ..services import export

    blends = sorted(out.glob("*.blend"))
    if not blends:
        raise FileNotFoundError(f"{out}: make wrote no .blend to export from.")
    target = blends[0].with_suffix(".glb")
    # The saved file, not the scene make left behind: the GLB is what the .blend holds.
    bpy.ops.wm.open_mainfile(filepath=str(blends[0]), load_ui=False)
    pipeline.ensure_registered()
    return export.export_character(bpy.context, fmt='GLB', path=target)


def main(argv: list[str]) -> int:
    # No ``--`` on this command line: Blender's Cycles add-on parses what follows one (and
    # takes make's --cycles for an ambiguous --cycles-device); make is given --walk-cycles.
    start = argv.index("make") if "make" in argv else len(argv)
    gltf, make_argv = "--gltf" in argv[:start], argv[start:]
    from .. import cli

    code = cli.main(make_argv)
    if code != 0 or not gltf:
        return code
    out = Path(make_argv[make_argv.index("--out") + 1])
    if any(out.glob("*.glb")) or any(out.glob("*.gltf")):
        return 0
    started = time.perf_counter()
    from ..services import core

    try:
        written = _export_gltf(out)
    except core.user_errors() as error:
        print(f"error: {core.error_message(error)}", file=sys.stderr)
        return 2
    print(f"times: gltf {time.perf_counter() - started:.2f} s", flush=True)
    print(f"wrote {written}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
