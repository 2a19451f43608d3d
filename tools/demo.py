"""``python3 build.py demo``: the main job on the bundled sample walk, from videos to a character.

Runs ``python -m addon.cli make`` (:func:`addon.pipeline.make`) on the sample's ``side.mp4``,
``front.mp4`` and ``camera.json`` and leaves in ``out/demo/``:

- ``features.json`` (schema gait-features/1) and ``sheet.png`` (the measurement sheet),
- ``blend_rates.json`` (body and motion blend rates, residuals, asymmetry controls),
- ``character.blend`` (the character walking, a side camera following it) and
  ``preview.mp4`` (Workbench render of the walk),
- ``make.log``: what Blender printed while rendering and saving (the terminal shows one
  progress line instead of a line per frame).

``out/demo/`` belongs to the demo: its previous results are replaced, and it says so.  When
the sample folder has a ``truth.json`` (the studio's or the synthetic walker's ground truth),
the measured height, speed and period are printed next to it.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "samples" / "studio_walk"
OUT = ROOT / "out" / "demo"


def _truth_line(sample: Path, features) -> str | None:
    truth_path = sample / "truth.json"
    if not truth_path.exists():
        return None
    truth = json.loads(truth_path.read_text(encoding="utf-8"))
    f = features
    parts = []
    for label, key, measured, unit in (("height", "height_m", f.height_m, "m"),
                                       ("speed", "speed_m_per_s", f.speed_m_per_s, "m/s"),
                                       ("period", "period_s", f.gait_period_s, "s")):
        if truth.get(key) is not None and measured is not None:
            parts.append(f"{label} {truth[key]:.3f} {unit} (measured {measured:.3f})")
    return "truth: " + ", ".join(parts) if parts else None


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="build.py demo", description=__doc__.splitlines()[0])
    parser.add_argument("--sample", type=Path, default=SAMPLE,
                        help="folder with side.mp4, front.mp4 and camera.json (default samples/studio_walk)")
    parser.add_argument("--out", type=Path, default=OUT, help="output folder (default out/demo)")
    parser.add_argument("--cycles", type=int, default=2, help="gait cycles of the walk (default 2)")
    parser.add_argument("--preview-size", type=int, nargs=2, metavar=("W", "H"),
                        help="preview video size, pixels (default: the studio's 640 480)")
    args = parser.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    from addon import pipeline
    from addon.services import core
    from addon.services.console import ProgressLine

    sample = args.sample
    missing = [name for name in ("side.mp4", "front.mp4", "camera.json") if not (sample / name).is_file()]
    if missing:
        print(f"demo: error: {sample / missing[0]}: not found. Hint: give --sample a folder with side.mp4, "
              "front.mp4 and camera.json.", file=sys.stderr)
        return 2
    replaced = [name for name in pipeline.MAKE_OUTPUTS.values() if (args.out / name).exists()]
    if replaced:
        print(f"demo: replacing the previous demo results in {args.out}: {', '.join(replaced)}")
    started = time.perf_counter()
    try:
        with ProgressLine(prefix="demo: ") as progress:
            result = pipeline.make(sample / "side.mp4", sample / "front.mp4", camera=sample / "camera.json",
                                   out_dir=args.out, name=sample.name, cycles=args.cycles, force=True,
                                   preview_size=tuple(args.preview_size) if args.preview_size else None,
                                   log=progress.say, progress=progress)
    except core.user_errors() as error:
        print(f"demo: error: {core.error_message(error)}", file=sys.stderr)
        return 2
    print(result.summary())
    truth = _truth_line(sample, result.features)
    if truth:
        print(truth)
    print(f"demo done in {time.perf_counter() - started:.1f} s; results in {args.out}: "
          + ", ".join(pipeline.MAKE_OUTPUTS.values()) + f" (Blender's output in {pipeline.MAKE_LOG})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
