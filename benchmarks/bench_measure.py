"""Measurement speed and memory: one person (side + front, 640×480) against decode-only, on one core.

Run through ``python3 build.py bench``; standalone: ``python -m benchmarks.bench_measure``.
Every ratio is measured side by side in one run, on the same files.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
WORK = ROOT / "build_tmp" / "bench" / "measure"


def _pin_to_one_core():
    """Measure on one core, as the target says (a kiosk runs one person per core)."""
    import cv2

    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    cv2.setNumThreads(1)


def make_videos(folder: Path, *, frames: int, repeat: int = 1) -> Path:
    """A synthetic side + front pair at 640×480, ``frames`` long, repeated ``repeat`` times."""
    import cv2

    from gait_core.synthetic import SyntheticWalker

    folder.mkdir(parents=True, exist_ok=True)
    marker = folder / f"done-{frames}x{repeat}"
    if marker.exists():
        return folder
    walker = SyntheticWalker(height_m=1.72, n_frames=frames, period_s=1.1, speed_m_per_s=1.0,
                             start_x_m=2.4)
    for view in ("side", "front"):
        _, bgr = walker.render(view, frames=range(frames))
        writer = cv2.VideoWriter(str(folder / f"{view}.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), walker.fps,
                                 (bgr.shape[2], bgr.shape[1]))
        for _ in range(repeat):
            for image in bgr:
                writer.write(image)
        writer.release()
    (folder / "camera.json").write_text(json.dumps(walker.camera_setup().to_dict()))
    marker.write_text("ok")
    return folder


def decode_only(paths) -> tuple[float, int]:
    from gait_core.sources import open_frames

    started, count = time.perf_counter(), 0
    for path in paths:
        with open_frames(path) as frames:
            for _ in frames:
                count += 1
    return time.perf_counter() - started, count


def time_one_person(folder: Path, *, repeats: int = 5) -> dict:
    """Best-of-``repeats`` timings of decode-only and of the whole measurement, same files."""
    from gait_core import CameraSetup
    from gait_core.pipeline import measure_walk

    camera = CameraSetup.load(folder / "camera.json")
    paths = [folder / "side.mp4", folder / "front.mp4"]
    decode_times, runs = [], []
    for _ in range(repeats):
        decode_s, count = decode_only(paths)
        decode_times.append(decode_s)
        started = time.perf_counter()
        result = measure_walk(side=paths[0], front=paths[1], camera=camera)
        total = time.perf_counter() - started
        runs.append((total, result.timings_s))
    best = min(range(repeats), key=lambda i: runs[i][0])
    total, stages = runs[best]
    decode_s = min(decode_times)
    return {"frames": count, "decode_only_s": decode_s, "measure_s": total, "stages_s": stages,
            "ratio_to_decode": total / decode_s, "frames_per_s": count / total,
            "decode_frames_per_s": count / decode_s}


_MEMORY_CHILD = r"""
import json, resource, sys, tracemalloc
sys.path.insert(0, sys.argv[2])
from gait_core import CameraSetup
from gait_core.pipeline import measure_walk
folder, traced = sys.argv[1], sys.argv[3] == "traced"
if traced:  # tracemalloc's own book-keeping inflates RSS: RSS is read in an untraced run
    tracemalloc.start()
result = measure_walk(side=folder + "/side.mp4", front=folder + "/front.mp4",
                      camera=CameraSetup.load(folder + "/camera.json"))
print(json.dumps({"frames": len(result.side_volume) + len(result.front_volume),
                  "python_peak_mb": tracemalloc.get_traced_memory()[1] / 2**20 if traced else None,
                  "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def peak_memory(folder: Path) -> dict:
    """Peak memory of one measurement in a fresh process (so earlier work does not count)."""
    def child(mode):
        output = subprocess.run([sys.executable, "-c", _MEMORY_CHILD, str(folder), str(ROOT), mode],
                                check=True, capture_output=True, text=True).stdout
        return json.loads(output.strip().splitlines()[-1])

    traced, untraced = child("traced"), child("untraced")
    return {"frames": untraced["frames"], "python_peak_mb": traced["python_peak_mb"],
            "max_rss_mb": untraced["max_rss_mb"]}


def run(*, quick: bool = False) -> dict:
    _pin_to_one_core()
    short = make_videos(WORK / "150", frames=150)
    timing = time_one_person(short, repeats=2 if quick else 5)
    memory = {"150": peak_memory(short)}
    if not quick:
        memory["1500"] = peak_memory(make_videos(WORK / "1500", frames=150, repeat=10))
    return {"one_person": timing, "memory": memory}


def markdown(results: dict) -> str:
    t = results["one_person"]
    lines = ["## Measurement speed (one person, side + front, 640×480, one core)", "",
             f"{t['frames']} frames in all (two synthetic 150-frame MPEG-4 videos), best of the runs.", "",
             "| stage | seconds | share |", "|---|---:|---:|"]
    for stage, seconds in t["stages_s"].items():
        lines.append(f"| {stage.replace('_', ' ')} | {seconds:.3f} | {100 * seconds / t['measure_s']:.0f} % |")
    lines += [f"| **whole measurement** | **{t['measure_s']:.3f}** | 100 % |", "",
              "| | value | target |", "|---|---:|---:|",
              f"| decode only (same files) | {t['decode_only_s']:.3f} s | |",
              f"| measurement / decode-only | {t['ratio_to_decode']:.2f} × | ≤ 1.5 × |",
              f"| measurement per person | {t['measure_s']:.3f} s | ≤ 0.3 s |",
              f"| frames per second (measurement) | {t['frames_per_s']:.0f} | |",
              f"| frames per second (decode only) | {t['decode_frames_per_s']:.0f} | |",
              f"| original work (Pentium 4, 3.2 GHz) | 2.84 s | |", "",
              "Silhouette stages include decoding; analysis is period, key frames and features.", "",
              "### Peak memory of one measurement (fresh process)", "",
              "| frames (side + front) | Python peak (tracemalloc) | max RSS |", "|---:|---:|---:|"]
    for _, m in sorted(results["memory"].items(), key=lambda kv: int(kv[0])):
        lines.append(f"| {m['frames']} | {m['python_peak_mb']:.1f} MB | {m['max_rss_mb']:.0f} MB |")
    lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    out = run(quick="--quick" in sys.argv)
    print(markdown(out))
