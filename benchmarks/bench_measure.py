"""Measurement speed and memory: one person (side + front, 640×480) against decode-only, on one core.

Two clip pairs: the virtual studio's default walk (H.264, the 4 m section plus its margins,
:data:`benchmarks.bench_accuracy.DEFAULT_CASE`) and a synthetic MPEG-4 Part 2 (mp4v) pair
from ``tools.synthetic``.  Every ratio is measured side by side in one run, on the same
files.  Throughput: the studio pair measured 100 times by a process pool of 2 (one person
per core, as a kiosk with two cores would run), each worker pinned to a core of its own,
free to move, and pinned without the measurement's one-thread limit on the math libraries
(:mod:`gait_core.threads`), against the one-core time.

Run through ``python3 build.py bench``; standalone: ``python -m benchmarks.bench_measure``.
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
WORK = ROOT / "build_tmp" / "bench" / "measure"
PER_PERSON_TARGET_S = 0.3
DECODE_RATIO_TARGET = 1.5
THROUGHPUT_ROUNDS = 3
# The cores this process may use before it pins itself to one (the pool gets them back).
_ALL_CPUS = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None


def _pin_to_one_core():
    """Measure on one core, as the target says (a kiosk runs one person per core)."""
    import cv2

    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    cv2.setNumThreads(1)


def make_videos(folder: Path, *, frames: int, repeat: int = 1) -> Path:
    """A synthetic side + front pair at 640×480, ``frames`` long, repeated ``repeat`` times."""
    import cv2

    from tools.synthetic import SyntheticWalker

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


def stage_breakdown(folder: Path, *, repeats: int = 5) -> dict:
    """Where a measurement's time goes, stage by stage (best of ``repeats``, milliseconds).

    The streamed measurement decodes, segments and places GSV frames by turns, frame by
    frame (with a reader thread decoding ahead), so its own stage timings lump them
    together.  Here each view's frames are decoded into memory first, then segmented
    (chroma key or background subtraction, outline snapping, blob selection, sub-pixel head
    and sole rows: ``SilhouetteExtractor``), then placed in the GSV, each stage timed
    alone; the analyses are timed on the measurement's own volumes, the gait period
    (autocorrelation of the side GSV) apart from the rest.
    """
    from gait_core import CameraSetup
    from gait_core.analysis import analyse_front
    from gait_core.gsv import _gsv_frames, choose_segmenter
    from gait_core.period import estimate_gait_period
    from gait_core.pipeline import _analyse_steady_side, measure_walk
    from gait_core.silhouette import SilhouetteExtractor
    from gait_core.sources import open_frames
    from gait_core.threads import single_threaded
    from gait_core.volume import GSV_HEIGHT_PX, GSV_WIDTH_PX

    camera = CameraSetup.load(folder / "camera.json")
    best: dict = {}

    def keep(stage, seconds):
        best[stage] = min(best.get(stage, math.inf), 1000.0 * seconds)

    with single_threaded():   # as the measurement itself runs
        result = measure_walk(side=folder / "side.mp4", front=folder / "front.mp4", camera=camera)
        side_camera = result.side_volume and replace(camera.side.with_image_size(
            result.side_volume.image_width_px, result.side_volume.image_height_px), fps=result.side_volume.fps)
        for _ in range(repeats):
            for view in ("side", "front"):
                started = time.perf_counter()
                with open_frames(folder / f"{view}.mp4") as source:
                    first = source.first_frame()
                    set_up = time.perf_counter()
                    segmenter = choose_segmenter(source, first)
                    set_up = time.perf_counter() - set_up
                    images = [image for _, image in source]
                keep(f"{view}: decode", time.perf_counter() - started - set_up)
                keep(f"{view}: segmenter set-up (first frame)", set_up)
                started = time.perf_counter()
                extractor = SilhouetteExtractor(segmenter, image_shape=first.shape[:2])
                silhouettes = []
                for image in images:
                    silhouettes += extractor.push(image)
                silhouettes += extractor.finish()
                keep(f"{view}: segmentation", time.perf_counter() - started)
                started = time.perf_counter()
                _floor_pass(images, silhouettes, segmenter)
                keep(f"{view}: floor", time.perf_counter() - started)
                found = [s for s in silhouettes if s is not None and s.bottom_px > s.top_px]
                outs = [(np.zeros((GSV_HEIGHT_PX, GSV_WIDTH_PX), bool),
                         np.zeros((GSV_HEIGHT_PX, GSV_WIDTH_PX), np.uint8)) for _ in found]
                started = time.perf_counter()
                _gsv_frames([(s.contours, s.origin, s.step, s.row_step, s.top_px, s.bottom_px, s.centroid_x_px,
                              s.edge_coverage, *out) for s, out in zip(found, outs)],
                            height_px=GSV_HEIGHT_PX, width_px=GSV_WIDTH_PX, cleared=True)
                keep(f"{view}: GSV placement", time.perf_counter() - started)
            if result.side_volume is not None:
                started = time.perf_counter()
                estimate_gait_period(result.side_volume.frames[result.side_volume.usable], fps=result.side_volume.fps)
                keep("side: gait period (of the usable frames)", time.perf_counter() - started)
                started = time.perf_counter()
                _analyse_steady_side(result.side_volume, side_camera)
                keep("side: whole analysis (period, key frames, features)", time.perf_counter() - started)
            if result.front_volume is not None:
                started = time.perf_counter()
                analyse_front(result.front_volume, height_m=result.side.walking_height_m,
                              period_frames=result.side.gait_period_frames)
                keep("front: analysis (key frames, width)", time.perf_counter() - started)
    return {"stages_ms": best, "frames": {"side": len(result.side_volume), "front": len(result.front_volume)}}


def _floor_pass(images, silhouettes, segmenter) -> None:
    """The least a measurement of this design does per frame, for reference: on each frame's
    own region and grid (the tracked box around its silhouette), copy the pixels out, key
    them, find the outer contours and warp the mask into the GSV; none of the outline
    snapping, blob selection, sub-pixel head and sole rows or soft GSV edges."""
    from gait_core.volume import GSV_HEIGHT_PX, GSV_WIDTH_PX

    gsv = np.zeros((GSV_HEIGHT_PX, GSV_WIDTH_PX), np.uint8)
    for image, found in zip(images, silhouettes):
        _floor_frame(image, found, segmenter, gsv)


def _floor_frame(image, found, segmenter, gsv) -> None:
    """:func:`_floor_pass`'s calls on one frame (``found``: its silhouette, or None)."""
    import cv2

    from gait_core.volume import GSV_HEIGHT_PX, GSV_WIDTH_PX

    if found is None or not found.bottom_px > found.top_px:
        return
    (y0, x0), row_step, step = found.origin, found.row_step, found.step
    height = found.bottom_px - found.top_px
    y1 = min(image.shape[0], math.ceil(found.bottom_px + 4 + 0.03 * height))
    x1 = min(image.shape[1], math.ceil(found.right_px + 6 + 0.06 * height))
    crop = np.ascontiguousarray(image[y0:y1:row_step, x0:x1])
    mask = segmenter.foreground(crop, origin=(y0, x0), step=(row_step, 1))
    if step > 1:
        mask = np.ascontiguousarray(mask[:, ::step])
    cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    scale = GSV_HEIGHT_PX / height
    warp = np.array([[step * scale, 0.0, (x0 - found.centroid_x_px) * scale + 0.5 * GSV_WIDTH_PX],
                     [0.0, row_step * scale, (y0 - found.top_px) * scale]])
    cv2.warpAffine(mask, warp, (GSV_WIDTH_PX, GSV_HEIGHT_PX), dst=gsv, flags=cv2.INTER_LINEAR)


def streamed_floor(folder: Path, *, repeats: int = 5) -> dict:
    """The floor as a measurement runs it: each frame decoded, then the floor's calls on it
    at once (decoding and work take turns, and compete for the caches, as in the
    measurement), both views; decode-only by turns with it, same files, same run.

    The regions come from one segmentation beforehand (untimed), so this is what the
    measurement would cost if everything but the floor's calls and decoding were free.
    """
    from gait_core.gsv import choose_segmenter
    from gait_core.silhouette import SilhouetteExtractor
    from gait_core.sources import open_frames
    from gait_core.threads import single_threaded
    from gait_core.volume import GSV_HEIGHT_PX, GSV_WIDTH_PX

    paths = [folder / "side.mp4", folder / "front.mp4"]
    views = []
    for path in paths:
        with open_frames(path) as source:
            first = source.first_frame()
            segmenter = choose_segmenter(source, first)
            extractor = SilhouetteExtractor(segmenter, image_shape=first.shape[:2])
            silhouettes = []
            for _, image in source:
                silhouettes += extractor.push(image)
            silhouettes += extractor.finish()
        views.append((path, segmenter, silhouettes))
    gsv = np.zeros((GSV_HEIGHT_PX, GSV_WIDTH_PX), np.uint8)
    decode_times, floor_times = [], []
    with single_threaded():   # as the measurement itself runs
        for _ in range(repeats):
            decode_times.append(decode_only(paths)[0])
            started = time.perf_counter()
            for path, segmenter, silhouettes in views:
                with open_frames(path) as source:
                    for (_, image), found in zip(source.stream(reuse_buffers=True), silhouettes):
                        _floor_frame(image, found, segmenter, gsv)
            floor_times.append(time.perf_counter() - started)
    decode_s, floor_s = min(decode_times), min(floor_times)
    return {"decode_only_s": decode_s, "floor_s": floor_s, "ratio_to_decode": floor_s / decode_s,
            "frames": sum(len(silhouettes) for _, _, silhouettes in views)}


_MEMORY_CHILD = r"""
import json, sys, tracemalloc
sys.path.insert(0, sys.argv[2])
from benchmarks.bench_measure import peak_rss_mb
from gait_core import CameraSetup
from gait_core.pipeline import measure_walk
folder, traced = sys.argv[1], sys.argv[3] == "traced"
if traced:  # tracemalloc's own book-keeping inflates RSS: RSS is read in an untraced run
    tracemalloc.start()
result = measure_walk(side=folder + "/side.mp4", front=folder + "/front.mp4",
                      camera=CameraSetup.load(folder + "/camera.json"))
print(json.dumps({"frames": len(result.side_volume) + len(result.front_volume),
                  "python_peak_mb": tracemalloc.get_traced_memory()[1] / 2**20 if traced else None,
                  "max_rss_mb": peak_rss_mb()}))
"""


def peak_rss_mb() -> float:
    """This process's own peak resident set size, MB.

    Linux keeps ``ru_maxrss`` across fork and exec, so a child started by a process holding
    900 MB reads at least 900 MB whatever it does itself (the clean-clone bench read 949 MB
    for a measurement whose own peak is 144 MB).  ``VmHWM`` in ``/proc/self/status`` is the peak of the
    process's own address space; ``ru_maxrss`` is the fallback elsewhere.
    """
    import resource

    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024   # kB
    except OSError:
        pass
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 2**20 if sys.platform == "darwin" else peak / 1024   # bytes on macOS, kB elsewhere


def peak_memory(folder: Path) -> dict:
    """Peak memory of one measurement in a fresh process (so earlier work does not count)."""
    def child(mode):
        done = subprocess.run([sys.executable, "-c", _MEMORY_CHILD, str(folder), str(ROOT), mode],
                              capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"the memory measurement of {folder} failed ({mode}):\n"
                               + "\n".join(done.stderr.strip().splitlines()[-5:]))
        return json.loads(done.stdout.strip().splitlines()[-1])

    traced, untraced = child("traced"), child("untraced")
    return {"frames": untraced["frames"], "python_peak_mb": traced["python_peak_mb"],
            "max_rss_mb": untraced["max_rss_mb"]}


def _pool_init(counter=None):
    """A pool worker: all cores, or with ``counter`` (a shared int) the next core to itself."""
    import cv2

    if _ALL_CPUS is not None:
        if counter is None:
            os.sched_setaffinity(0, set(_ALL_CPUS))
        else:
            with counter.get_lock():
                index = counter.value
                counter.value += 1
            os.sched_setaffinity(0, {_ALL_CPUS[index % len(_ALL_CPUS)]})
    cv2.setNumThreads(1)


def _pool_task(folder: str, libraries_own_threads: bool = False) -> float:
    from gait_core import CameraSetup
    from gait_core import pipeline

    options = dict(side=f"{folder}/side.mp4", front=f"{folder}/front.mp4",
                   camera=CameraSetup.load(f"{folder}/camera.json"))
    started = time.perf_counter()
    if libraries_own_threads:
        # The measurement without its one-thread limit on OpenBLAS and OpenCV (as before
        # gait_core.threads): for the side-by-side row only.
        pipeline._measure_walk(side_background=None, front_background=None, key="auto", key_tolerance=None,
                               fps=None, progress=None, cancel=None, **options)
    else:
        pipeline.measure_walk(**options)
    return time.perf_counter() - started


def throughput(folder: Path, *, people: int = 100, workers: int = 2, pinned: bool = False,
               libraries_own_threads: bool = False) -> dict:
    """Wall time for ``people`` measurements of one clip pair by a pool of ``workers`` processes.

    ``pinned``: each worker keeps to a core of its own.  A measurement runs two threads (the
    frame reader decodes ahead while the main thread segments).  ``libraries_own_threads``:
    measure without the measurement's one-thread limit on OpenBLAS and OpenCV (whose
    workers, spinning on the other core after each product, made one measurement in the pool
    take 1.4–1.8 times as long as alone).
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    context = multiprocessing.get_context("spawn")
    initargs = (context.Value("i", 0),) if pinned and _ALL_CPUS is not None else ()
    with ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_pool_init,
                             initargs=initargs) as pool:
        own = [libraries_own_threads] * workers
        list(pool.map(_pool_task, [str(folder)] * workers, own))   # warm up: imports, first calls
        started = time.perf_counter()
        latencies = list(pool.map(_pool_task, [str(folder)] * people, [libraries_own_threads] * people))
        wall = time.perf_counter() - started
    return _pool_figures(latencies, wall=wall, workers=workers, pinned=bool(initargs),
                         libraries_own_threads=libraries_own_threads)


def _pool_figures(latencies, *, wall: float, workers: int, pinned: bool, libraries_own_threads: bool) -> dict:
    """A pool run's figures from its wall time and each measurement's own time (seconds)."""
    people = len(latencies)
    return {"people": people, "workers": workers, "pinned": pinned,
            "libraries_own_threads": bool(libraries_own_threads), "wall_s": wall,
            "per_person_wall_s": wall / people,
            "people_per_min": 60.0 * people / wall, "latency_mean_s": float(sum(latencies) / people),
            "latency_max_s": float(max(latencies)),
            "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None}


def throughput_measure_many(folder: Path, *, people: int = 100, workers: int = 2) -> dict:
    """:func:`throughput` through ``gait_core.batch.measure_many``, as a user runs it: its pool
    (pinned) is started by the call, so the workers' start and first calls are included."""
    from gait_core import CameraSetup
    from gait_core.batch import Walk, measure_many

    walk = Walk(side=folder / "side.mp4", front=folder / "front.mp4", camera=CameraSetup.load(folder / "camera.json"))
    started = time.perf_counter()
    results = list(measure_many([walk] * people, workers=workers))
    wall = time.perf_counter() - started
    failed = [r.error for r in results if not r.ok]
    if failed:
        raise RuntimeError(f"measure_many failed on {len(failed)} of {people} walks: {failed[0]}")
    return _pool_figures([r.seconds for r in results], wall=wall, workers=workers, pinned=True,
                         libraries_own_threads=False)


def _pooled_rounds(runs: list) -> dict:
    """Rounds of :func:`throughput` as one: the median round's figures, every round's rate,
    and the latencies over all rounds."""
    middle = sorted(runs, key=lambda r: r["people_per_min"])[len(runs) // 2]
    people = sum(r["people"] for r in runs)
    return {**middle, "rounds_people_per_min": [r["people_per_min"] for r in runs],
            "latency_mean_s": sum(r["latency_mean_s"] * r["people"] for r in runs) / people,
            "latency_max_s": max(r["latency_max_s"] for r in runs),
            "load_average": runs[-1]["load_average"]}


def run(*, quick: bool = False, log=print) -> dict:
    from . import bench_accuracy as acc

    studio = acc.ensure_renders([acc.DEFAULT_CASE], log=log).get(acc.DEFAULT_CASE.name)
    out = {"load_average_start": list(os.getloadavg()) if hasattr(os, "getloadavg") else None}
    if studio is not None:
        # Before pinning: the pool's workers must not inherit a one-core mask.
        people = 10 if quick else 100
        # The pinned pools with and without the one-thread limit take turns, THROUGHPUT_ROUNDS
        # times: without it, a round is slow or not by where the libraries' workers happen to
        # run (438-621 people a minute here in five rounds of 60), and one round can miss that.
        rounds: dict = {"throughput_pinned": [], "throughput_own_threads": []}
        for _ in range(1 if quick else THROUGHPUT_ROUNDS):
            rounds["throughput_pinned"].append(throughput(studio, people=people, pinned=True))
            rounds["throughput_own_threads"].append(
                throughput(studio, people=people, pinned=True, libraries_own_threads=True))
        for key, runs in rounds.items():
            out[key] = _pooled_rounds(runs)
        out["throughput"] = throughput(studio, people=people)
        out["throughput_measure_many"] = throughput_measure_many(studio, people=people)
    _pin_to_one_core()
    short = make_videos(WORK / "150", frames=150)
    repeats = 2 if quick else 5
    out["one_person"] = time_one_person(short, repeats=repeats)
    if studio is not None:
        out["one_person_studio"] = time_one_person(studio, repeats=repeats)
        out["one_person_studio"]["source"] = str(studio.relative_to(ROOT))
        out["stages_studio"] = stage_breakdown(studio, repeats=repeats)
        out["streamed_floor_studio"] = streamed_floor(studio, repeats=repeats)
    memory = {"150": peak_memory(short)}
    if not quick:
        memory["1500"] = peak_memory(make_videos(WORK / "1500", frames=150, repeat=10))
    out["memory"] = memory
    if _ALL_CPUS is not None:   # later sections (and their child processes) get all cores back
        os.sched_setaffinity(0, set(_ALL_CPUS))
    return out


def _verdict(ok: bool) -> str:
    return "**PASS**" if ok else "**FAIL**"


_STAGE_ROWS = (  # label, key after "<view>: " in stage_breakdown's results
    ("decode (into memory)", "decode"),
    ("segmenter set-up (first frame)", "segmenter set-up (first frame)"),
    ("segmentation: key, outline snapping, blob, sub-pixel head and sole rows", "segmentation"),
    ("GSV placement", "GSV placement"),
)


def _analyses_ms(stages_ms: dict) -> dict:
    """Each view's analysis time, ms (None where that view was not analysed)."""
    return {"side": stages_ms.get("side: whole analysis (period, key frames, features)"),
            "front": stages_ms.get("front: analysis (key frames, width)")}


def _least(results: dict) -> tuple[float, float, float, float] | None:
    """The least any measurement of this design could take: ``(decode-only ms, decoding plus
    the floor's calls streamed ms, both views' analyses ms, (floor + analyses) / decode-only)``,
    or None without a streamed floor."""
    streamed, stages = results.get("streamed_floor_studio"), results.get("stages_studio")
    if not streamed or not stages:
        return None
    decode_ms, floor_ms = 1000.0 * streamed["decode_only_s"], 1000.0 * streamed["floor_s"]
    analyses_ms = sum(value or 0.0 for value in _analyses_ms(stages["stages_ms"]).values())
    return decode_ms, floor_ms, analyses_ms, (floor_ms + analyses_ms) / decode_ms


def _stages_markdown(results: dict) -> list[str]:
    stages, one = results.get("stages_studio"), results.get("one_person_studio")
    if not stages or not one:
        return []
    ms = stages["stages_ms"]
    views = ("side", "front")
    analysis = _analyses_ms(ms)
    lines = ["### Where the time goes: the studio default walk, stage by stage", "",
             "Each view's frames decoded into memory first, then each stage timed alone (best of the runs, one "
             "core; `stage_breakdown`). The streamed measurement above does the same work frame by frame.", "",
             "| stage | side | front |", "|---|---:|---:|"]
    for label, key in _STAGE_ROWS:
        lines.append(f"| {label} | " + " | ".join(f"{ms[f'{v}: {key}']:.1f} ms" for v in views) + " |")
    period = ms.get("side: gait period (of the usable frames)")
    lines.append("| analysis" + (f" (side: the gait period {period:.1f} ms of it)" if period is not None else "")
                 + " | " + " | ".join(f"{analysis[v]:.1f} ms" if analysis[v] is not None else "—" for v in views) + " |")
    beyond = {v: sum(ms[f"{v}: {key}"] for _, key in _STAGE_ROWS[1:]) + (analysis[v] or 0.0) for v in views}
    lines.append("| **all but decoding** | " + " | ".join(f"**{beyond[v]:.1f} ms**" for v in views) + " |")
    budget = 1000.0 * (DECODE_RATIO_TARGET - 1.0) * one["decode_only_s"]
    floor = {v: ms.get(f"{v}: floor") for v in views}
    if all(value is not None for value in floor.values()):
        lines.append("| for reference, the floor: region copy, key, outer contours, GSV warp (no snapping, blob "
                     "selection, sub-pixel rows, soft edges) | " + " | ".join(f"{floor[v]:.1f} ms" for v in views) + " |")
    lines += ["", f"At {DECODE_RATIO_TARGET:g} × decode-only ({1000 * one['decode_only_s']:.0f} ms here), everything "
              f"but decoding would have {budget:.0f} ms; it takes {sum(beyond.values()):.0f} ms."]
    if all(value is not None for value in floor.values()):
        least = sum(floor.values()) + sum(value or 0.0 for value in analysis.values())
        lines.append(f"The floor and the analyses alone take {least:.0f} ms: the features that the floor leaves "
                     "out (outline snapping for widths, sub-pixel head and sole rows for heights, soft GSV edges) "
                     f"have {budget - least:.0f} ms between them, and take "
                     f"{sum(beyond.values()) - least:.0f} ms.")
    streamed = _least(results)
    if streamed is not None:
        decode_ms, floor_ms, analyses, least = streamed
        lines += ["", "Streamed, as the measurement runs (`streamed_floor`: each frame decoded, then the floor's "
                  "calls on it at once, both views; decode-only by turns with it): decoding plus the floor takes "
                  f"{floor_ms:.0f} ms, {floor_ms / decode_ms:.2f} × decode-only ({decode_ms:.0f} ms); "
                  f"with the analyses ({analyses:.0f} ms), **{least:.2f} ×**."]
        taken = 1000.0 * one["measure_s"] - floor_ms - analyses
        if least > DECODE_RATIO_TARGET:
            lines.append(f"So even with everything else free (snapping, blob selection, sub-pixel rows, soft edges, "
                         f"tracking, the volume's assembly: {taken:.0f} ms today), a measurement of this design "
                         f"would miss {DECODE_RATIO_TARGET:g} × decode-only on this machine.")
        else:
            lines.append(f"At {DECODE_RATIO_TARGET:g} × decode-only, everything else (snapping, blob selection, "
                         f"sub-pixel rows, soft edges, tracking, the volume's assembly) would have "
                         f"{DECODE_RATIO_TARGET * decode_ms - floor_ms - analyses:.0f} ms; it takes {taken:.0f} ms.")
    lines.append("")
    return lines


def verdicts(results: dict) -> list[dict]:
    """The speed targets, on the studio pair where it was rendered (for the report's
    *Targets at a glance*)."""
    one = results.get("one_person_studio") or results["one_person"]
    pair = "studio pair" if results.get("one_person_studio") else "synthetic pair"
    ratio = f"{one['ratio_to_decode']:.2f} ×"
    least = _least(results)
    if least is not None:
        ratio += f" (decoding, the floor's calls and the analyses alone: {least[3]:.2f} ×; *Where the time goes*)"
    return [{"target": f"measurement ≤ {DECODE_RATIO_TARGET:g} × decode-only ({pair}, one core)",
             "figure": ratio, "ok": one["ratio_to_decode"] <= DECODE_RATIO_TARGET},
            {"target": f"≤ {PER_PERSON_TARGET_S:g} s per person ({pair}, one core)",
             "figure": f"{one['measure_s']:.3f} s", "ok": one["measure_s"] <= PER_PERSON_TARGET_S}]


def markdown(results: dict) -> str:
    pairs = [("studio default walk, H.264", results.get("one_person_studio")),
             ("synthetic, mp4v", results["one_person"])]
    pairs = [(name, t) for name, t in pairs if t is not None]
    lines = ["## Measurement speed (one person, side + front, 640×480, one core)", "",
             "Best of the runs; decode-only is timed on the same files in the same run. "
             + "; ".join(f"{name}: {t['frames']} frames in all" for name, t in pairs) + ".", "",
             "| stage | " + " | ".join(name for name, _ in pairs) + " |", "|---|" + "---:|" * len(pairs)]
    stages = list(dict.fromkeys(k for _, t in pairs for k in t["stages_s"]))
    for stage in stages:
        cells = [f"{t['stages_s'][stage]:.3f} s ({100 * t['stages_s'][stage] / t['measure_s']:.0f} %)"
                 if stage in t["stages_s"] else "—" for _, t in pairs]
        lines.append(f"| {stage.replace('_', ' ')} | " + " | ".join(cells) + " |")
    lines.append("| **whole measurement** | " + " | ".join(f"**{t['measure_s']:.3f} s**" for _, t in pairs) + " |")
    lines.append("| decode only (same files) | " + " | ".join(f"{t['decode_only_s']:.3f} s" for _, t in pairs) + " |")
    lines.append(f"| measurement / decode-only (target ≤ {DECODE_RATIO_TARGET:g} ×) | " + " | ".join(
        f"{t['ratio_to_decode']:.2f} × {_verdict(t['ratio_to_decode'] <= DECODE_RATIO_TARGET)}" for _, t in pairs) + " |")
    lines.append(f"| per person (target ≤ {PER_PERSON_TARGET_S:g} s) | " + " | ".join(
        f"{t['measure_s']:.3f} s {_verdict(t['measure_s'] <= PER_PERSON_TARGET_S)}" for _, t in pairs) + " |")
    lines.append("| frames per second, measurement | " + " | ".join(f"{t['frames_per_s']:.0f}" for _, t in pairs) + " |")
    lines.append("| frames per second, decode only | " + " | ".join(f"{t['decode_frames_per_s']:.0f}"
                                                                    for _, t in pairs) + " |")
    lines += ["", "Silhouette stages include decoding; analysis is period, key frames and features. "
              "Original work: 2.84 s per person (Pentium 4, 3.2 GHz).", ""]
    lines += _stages_markdown(results)
    runs = [(name, results[key]) for name, key in (
        ("one worker per core (pinned)", "throughput_pinned"), ("workers free to move", "throughput"),
        ("pinned, math libraries' own threads (before)", "throughput_own_threads"),
        ("`measure_many` (pinned; its pool's start included)", "throughput_measure_many")) if results.get(key)]
    if runs:
        tp = runs[0][1]
        one = results.get("one_person_studio") or results["one_person"]
        rounds = len(tp.get("rounds_people_per_min", ())) or 1
        lines += [f"### Throughput: the studio pair measured {tp['people']} times, process pool of {tp['workers']}"
                  + (f" ({rounds} rounds of the pinned pools, taking turns)" if rounds > 1 else ""), "",
                  "Pinned: each worker process keeps to a core of its own (`os.sched_setaffinity`), as a kiosk "
                  "should run them. Free: the scheduler moves the workers' threads (a measurement's frame "
                  "reader decodes ahead in a thread of its own) between the cores. A measurement limits "
                  "OpenBLAS and OpenCV to one thread while it runs (`gait_core.threads`); the third column "
                  "measures without that limit, as before: the libraries' workers, spinning after each "
                  "product on the other worker's core, slow both down. The fourth is the batch that users "
                  "run, `gait_core.batch.measure_many` (`python -m gait_core measure-many`): it pins its "
                  "workers, and starts its pool in the call, so its wall time includes the workers' start "
                  "and first calls (the other pools are warmed up first).", "",
                  "| | " + " | ".join(name for name, _ in runs) + " |", "|---|" + "---:|" * len(runs)]

        def row(label, cell):
            lines.append(f"| {label} | " + " | ".join(cell(t) for _, t in runs) + " |")

        row("wall time", lambda t: f"{t['wall_s']:.2f} s")
        row("people per minute", lambda t: f"{t['people_per_min']:.0f}")
        if any(len(t.get("rounds_people_per_min", ())) > 1 for _, t in runs):
            row("people per minute, each round (the median above)",
                lambda t: " / ".join(f"{v:.0f}" for v in t.get("rounds_people_per_min", [t["people_per_min"]])))
        row("wall time per person", lambda t: f"{t['per_person_wall_s']:.3f} s")
        row("mean / max time of one measurement in the pool (all rounds)",
            lambda t: f"{t['latency_mean_s']:.3f} / {t['latency_max_s']:.3f} s")
        row(f"speed-up over one core ({one['measure_s']:.3f} s each)",
            lambda t: f"{one['measure_s'] / t['per_person_wall_s']:.2f} ×")
        if all(t.get("load_average") for _, t in runs):
            row("machine load average (1/5/15 min) at the end",
                lambda t: "{:.1f} / {:.1f} / {:.1f}".format(*t["load_average"]))
        lines.append("")
    lines += ["### Peak memory of one measurement (fresh process, synthetic pair)", "",
              "| frames (side + front) | Python peak (tracemalloc) | peak RSS (the process's own, VmHWM) |", "|---:|---:|---:|"]
    for _, m in sorted(results["memory"].items(), key=lambda kv: int(kv[0])):
        lines.append(f"| {m['frames']} | {m['python_peak_mb']:.1f} MB | {m['max_rss_mb']:.0f} MB |")
    lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    out = run(quick="--quick" in sys.argv)
    print(markdown(out))
