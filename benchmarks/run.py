"""``python3 build.py bench [--quick]``: run every benchmark, write BENCHMARKS.md and benchmarks/latest.json.

Each section is a module with ``run(quick=...) -> dict`` and ``markdown(results) -> str``.
Numbers come from this machine in this run; ratios are measured side by side.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import importlib
import json
import os
import platform
import sys
import time
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# Accuracy first: it renders (and caches) the studio walks that later sections reuse.
SECTIONS = ("benchmarks.bench_accuracy", "benchmarks.bench_real", "benchmarks.bench_closed_loop",
            "benchmarks.bench_measure", "benchmarks.bench_blend", "benchmarks.bench_blender")


def machine() -> dict:
    import numpy

    import gait_core

    info = {"date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "python": platform.python_version(), "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(), "cores": os.cpu_count(),
            "numpy": numpy.__version__, "gait_core": gait_core.__version__}
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as cpuinfo:
            for line in cpuinfo:
                if line.startswith("model name"):
                    info["processor"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        import cv2
        info["opencv"] = cv2.__version__
    except ImportError:
        pass
    return info


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="build.py bench", description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a smoke run: fewer repeats and cases")
    parser.add_argument("--only", action="append", help="run only the sections whose name contains this")
    parser.add_argument("--floor", action="store_true",
                        help="closed loop: also build each rate-defined subject with its own rates (the floor)")
    args = parser.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    results, texts = {"machine": machine(), "quick": args.quick}, []
    for name in SECTIONS:
        if args.only and not any(part in name for part in args.only):
            continue
        started = time.perf_counter()
        print(f"bench: {name} ...", flush=True)
        try:
            module = importlib.import_module(name)
            options = {"floor": True} if args.floor and name.endswith("closed_loop") else {}
            section = module.run(quick=args.quick, **options)
            text = module.markdown(section)
        except Exception:  # one broken section must not hide the others' numbers
            error = traceback.format_exc()
            print(error, file=sys.stderr, flush=True)
            section = {"error": error}
            last = error.strip().splitlines()[-1]
            text = f"## {name}\n\n**Section failed** ({time.perf_counter() - started:.0f} s): `{last}`\n"
        section["bench_seconds"] = time.perf_counter() - started
        results[name.rsplit(".", 1)[-1]] = section
        texts.append(text)
        print(text, flush=True)
    m = results["machine"]
    header = ["# Benchmarks", "",
              f"Written by `python3 build.py bench{' --quick' if args.quick else ''}` on {m['date']}: "
              f"{m['processor']}, {m['cores']} cores, Python {m['python']}, numpy {m['numpy']}, "
              f"OpenCV {m.get('opencv', '?')}, gait_core {m['gait_core']}. "
              "Machine-readable: [benchmarks/latest.json](benchmarks/latest.json).", ""]
    (ROOT / "BENCHMARKS.md").write_text("\n".join(header + texts) + "\n", encoding="utf-8")
    (ROOT / "benchmarks" / "latest.json").write_text(json.dumps(results, indent=2, default=float) + "\n",
                                                     encoding="utf-8")
    print("bench: wrote BENCHMARKS.md and benchmarks/latest.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
