"""``python3 build.py demo``: the main job on the bundled sample walk.

Measures the sample pair of walk videos in ``samples/`` and writes into ``out/demo/``:
``features.json`` (schema gait-features/1) and ``sheet.png`` (the measurement sheet).
``out/demo/`` belongs to the demo: its previous results are replaced, and it says so.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "samples" / "synthetic_walk"
OUT = ROOT / "out" / "demo"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="build.py demo", description=__doc__.splitlines()[0])
    parser.add_argument("--sample", type=Path, default=SAMPLE, help="folder with side.mp4, front.mp4, camera.json")
    parser.add_argument("--out", type=Path, default=OUT, help="output folder (default out/demo)")
    args = parser.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    from gait_core import CameraSetup, GaitInputError
    from gait_core.pipeline import measure_walk
    from gait_core.sheet import save_sheet

    args.out.mkdir(parents=True, exist_ok=True)
    replaced = [p.name for p in (args.out / "features.json", args.out / "sheet.png") if p.exists()]
    if replaced:
        print(f"demo: replacing the previous demo results in {args.out}: {', '.join(replaced)}")
    try:
        camera = CameraSetup.load(args.sample / "camera.json")
        started = time.perf_counter()
        result = measure_walk(side=args.sample / "side.mp4", front=args.sample / "front.mp4", camera=camera)
        elapsed = time.perf_counter() - started
        result.features.save(args.out / "features.json", force=True)
        save_sheet(result, args.out / "sheet.png", force=True)
    except GaitInputError as error:
        print(f"demo: error: {error.message}", file=sys.stderr)
        return 2
    print(result.summary())
    truth_path = args.sample / "truth.json"
    if truth_path.exists():
        truth = json.loads(truth_path.read_text(encoding="utf-8"))
        f = result.features
        print(f"truth: height {truth['height_m']:.3f} m (measured {f.height_m:.3f}), "
              f"speed {truth['speed_m_per_s']:.3f} m/s (measured {f.speed_m_per_s:.3f}), "
              f"period {truth['period_s']:.3f} s (measured {f.gait_period_s:.3f})")
    print(f"measured in {elapsed:.2f} s; wrote {args.out / 'features.json'} and {args.out / 'sheet.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
