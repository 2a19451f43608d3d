"""The whole chain in batch (``python -m addon.batch``): throughput, scaling, Dask overhead, memory.

The recordings (100 for measurement alone, 20 for the chain, 6 for the chain with make's
default preview; ``--quick``: 20, 2, 2) are copies of the two bundled samples (``samples/studio_walk``,
``samples/synthetic_walk``), one person folder each, alternating.  Measurement alone is
``gait_core.measure_many`` over the same folders; the chain runs are ``addon.batch.run_batch``
into a fresh output folder each: the local pool with 1 and 2 workers, a Dask
``LocalCluster`` of 2 single-thread worker processes on loopback (the same jobs), and the
chain with ``make``'s default preview (640×480, 4 cycles) against a 64×48, 1-cycle one
(``make`` always renders a preview: the small one stands for "without preview").  Peak
memory is each person's Blender process's own (``wait4``'s ``ru_maxrss``).

Targets (issue 28): measurement ≥ 400 people a minute on 2 cores; Dask ≤ 10 % slower than
the local pool.  The machine's load average is recorded around each run: on a machine
busier than its cores (other jobs running) the figures measure the other jobs, and the
targets are not judged.
"""
from __future__ import annotations

import json
import os
import shutil
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
WORK = ROOT / "build_tmp" / "bench" / "batch"
MEASURE_TARGET_PER_MIN = 400.0
DASK_OVERHEAD_TARGET = 0.10
OVERLOADED = 1.5   # load average per core above which a run is not judged


def _load_per_core() -> float | None:
    try:
        return os.getloadavg()[0] / (os.cpu_count() or 1)
    except (AttributeError, OSError):
        return None


def _recordings(count: int) -> Path:
    source = WORK / f"visitors_{count}"
    if source.is_dir() and len(list(source.iterdir())) == count:
        return source
    shutil.rmtree(source, ignore_errors=True)
    samples = [ROOT / "samples" / "studio_walk", ROOT / "samples" / "synthetic_walk"]
    for k in range(count):
        folder = source / f"visitor_{k:03d}"
        folder.mkdir(parents=True)
        for name in ("side.mp4", "front.mp4", "camera.json"):
            shutil.copy2(samples[k % 2] / name, folder / name)
    return source


def _measure_only(source: Path, workers: int) -> dict:
    from gait_core.batch import measure_many, walk_from_folder

    walks = [walk_from_folder(f) for f in sorted(source.iterdir())]
    started = time.perf_counter()
    ok = sum(1 for r in measure_many(walks, workers=workers) if r.ok)
    wall = time.perf_counter() - started
    return {"people": len(walks), "ok": ok, "wall_s": wall, "per_min": 60 * len(walks) / wall}


def _chain(source: Path, name: str, *, jobs: int = 2, scheduler: str | None = None, preview=(64, 48),
           cycles: int = 1, log=print) -> dict:
    from addon.batch import ChainOptions, run_batch

    out = WORK / "out" / name
    shutil.rmtree(out, ignore_errors=True)
    log(f"bench_batch: {name} ...")
    started = time.perf_counter()
    report = run_batch(source, out, jobs=jobs, scheduler=scheduler, quiet=True,
                       options=ChainOptions(cycles=cycles, preview_size=tuple(preview)))
    wall = time.perf_counter() - started
    people = [p for p in report["people"] if p["status"] == "done"]
    stages = sorted({k for p in people for k in p["seconds"]})
    result = {"people": len(report["people"]), "done": len(people), "wall_s": wall,
              "per_min": 60 * len(report["people"]) / wall,
              "mean_s": {k: statistics.fmean(p["seconds"][k] for p in people if k in p["seconds"]) for k in stages},
              "peak_memory_mib": max((p["peak_memory_mib"] or 0) for p in people) if people else None}
    started = time.perf_counter()
    again = run_batch(source, out, jobs=jobs, scheduler=scheduler, quiet=True,
                      options=ChainOptions(cycles=cycles, preview_size=tuple(preview)))
    result["rerun_s"] = time.perf_counter() - started
    result["rerun_skipped"] = again["counts"]["skipped"]
    return result


def run(*, quick: bool = False, log=print) -> dict:
    try:
        import distributed
    except ImportError:
        distributed = None
    WORK.mkdir(parents=True, exist_ok=True)
    load_at_start = _load_per_core()
    measure_source = _recordings(20 if quick else 100)
    source = _recordings(2 if quick else 20)
    preview_source = _recordings(2 if quick else 6)   # 640×480 previews: ~15 s a person on a quiet machine
    results = {"measure": _measure_only(measure_source, 2)}
    results["local_1"] = _chain(source, "local_1", jobs=1, log=log)
    results["local_2"] = _chain(source, "local_2", jobs=2, log=log)
    if distributed is not None:
        with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                      dashboard_address=":0") as cluster:
            results["dask_2"] = _chain(source, "dask_2", scheduler=cluster.scheduler_address, log=log)
    results["local_2_preview"] = _chain(preview_source, "local_2_preview", jobs=2, preview=(640, 480), cycles=4,
                                        log=log)
    results["targets"] = {"measure_per_min": MEASURE_TARGET_PER_MIN, "dask_overhead": DASK_OVERHEAD_TARGET}
    results["load_per_core"] = {"start": load_at_start, "end": _load_per_core()}
    return results


def _dask_overhead(results: dict) -> float | None:
    if "dask_2" not in results:
        return None
    return results["dask_2"]["wall_s"] / results["local_2"]["wall_s"] - 1.0


def _overloaded(results: dict) -> float | None:
    """The highest load average per core seen around the runs, if above :data:`OVERLOADED`."""
    loads = [v for v in (results.get("load_per_core") or {}).values() if v is not None]
    return max(loads) if loads and max(loads) > OVERLOADED else None


def verdicts(results: dict) -> list[dict]:
    if "error" in results:
        return [{"target": "batch chain", "figure": f"not run: {results['error']}", "ok": None}]
    measure = results["measure"]["per_min"]
    overhead = _dask_overhead(results)
    busy = _overloaded(results)
    note = "" if busy is None else f" (not judged: load {busy:.1f} a core)"
    return [{"target": f"measurement only ≥ {MEASURE_TARGET_PER_MIN:.0f} people a minute (2 workers)",
             "figure": f"{measure:.0f} a minute{note}",
             "ok": None if busy is not None else measure >= MEASURE_TARGET_PER_MIN},
            {"target": f"Dask against the local pool ≤ {100 * DASK_OVERHEAD_TARGET:.0f} % slower",
             "figure": "not run (no distributed)" if overhead is None else f"{100 * overhead:+.1f} %{note}",
             "ok": None if overhead is None or busy is not None else overhead <= DASK_OVERHEAD_TARGET}]


def markdown(results: dict) -> str:
    lines = ["## Batch: the whole chain (python -m addon.batch)", ""]
    if "error" in results:
        return "\n".join(lines + [f"Not run: {results['error']}.", ""])
    m = results["measure"]
    rows = [("measurement only (measure_many, 2 pinned workers)", m["people"], m["wall_s"], m["per_min"], None, "")]
    labels = [("local_1", "chain, 64×48 1-cycle preview, local pool of 1"),
              ("local_2", "chain, 64×48 1-cycle preview, local pool of 2"),
              ("dask_2", "chain, 64×48 1-cycle preview, Dask LocalCluster 2×1"),
              ("local_2_preview", "chain, 640×480 4-cycle preview (make's default), local pool of 2")]
    for key, label in labels:
        if key in results:
            r = results[key]
            rows.append((label, r["people"], r["wall_s"], r["per_min"], r["peak_memory_mib"],
                         f"re-run {r['rerun_s']:.1f} s ({r['rerun_skipped']} skipped)"))
    lines += ["Copies of the two bundled samples, one folder a person; each chain run into a fresh folder, then "
              "run again over its own outputs (everyone skipped: no Blender started).", "",
              "| run | people | wall s | people a minute | peak memory per Blender process | re-run |",
              "|---|---:|---:|---:|---:|---|"]
    lines += [f"| {label} | {n} | {wall:.1f} | {rate:.1f} | {'' if mem is None else f'{mem:.0f} MiB'} | {note} |"
              for label, n, wall, rate, mem, note in rows]
    scaling = results["local_1"]["wall_s"] / results["local_2"]["wall_s"]
    overhead = _dask_overhead(results)
    verdict = verdicts(results)

    def judged(v):
        return "not judged" if v["ok"] is None else f"**{'PASS' if v['ok'] else 'FAIL'}**"

    lines += ["", f"Scaling 1 → 2 workers: {scaling:.2f} ×. "
              + ("" if overhead is None else f"Dask against the local pool: {100 * overhead:+.1f} % wall time "
                 f"(target ≤ {100 * DASK_OVERHEAD_TARGET:.0f} %: {judged(verdict[1])}). ")
              + f"Measurement only: {m['per_min']:.0f} a minute (target ≥ {MEASURE_TARGET_PER_MIN:.0f}: "
              f"{judged(verdict[0])}).", ""]
    busy = _overloaded(results)
    if busy is not None:
        lines += [f"**The machine was busy with other work** (load average {busy:.1f} a core around the runs): "
                  "these figures measure that, not the batch; run `python3 build.py bench --only batch` on a "
                  "quiet machine.", ""]
    stages = results["local_2"]["mean_s"]
    lines += ["Mean seconds a person (local pool of 2, small preview): "
              + ", ".join(f"{k} {v:.2f}" for k, v in stages.items()) + ".", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    results = run(quick="--quick" in sys.argv)
    (WORK / "latest.json").write_text(json.dumps(results, indent=1) + "\n")
    print(markdown(results))
