"""Motion library, leave one out: a studio's own mocap walks as motion models.

The shared Bandai (normal, active, elderly, exhausted) and Xia (neutral, old) walks are built
into one motion library (``blend_assets.factory.motion_library``: Blender's BVH importer,
retargeted onto the standard character, one phase-aligned cycle, measured in the studio).
Each walk in turn is the subject: its studio features are solved over the other five walks
alone (``merge_motion_library(..., alone=True, exclude=[walk])``) and over the built-in seven
alone; each solved character is rendered in the studio at the subject's period and measured
again, and its features are compared with the subject's (the closed-loop residual).  All on
the Basis body, side camera, one studio walk per render (CPU is shared).

    .venv/bin/python -m benchmarks.bench_motion_library [--quick]
"""
from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
WALKS = {
    "bandai_normal": "bandai_walk/dataset-2_walk_normal_001.bvh",
    "bandai_active": "bandai_walk/dataset-2_walk_active_001.bvh",
    "bandai_elderly": "bandai_walk/dataset-2_walk_elderly_001.bvh",
    "bandai_exhausted": "bandai_walk/dataset-2_walk_exhausted_001.bvh",
    "xia_neutral": "xia_walk/neutral_01_000.bvh",
    "xia_old": "xia_walk/old_13_000.bvh",
}
QUICK_HELD_OUT = ("bandai_normal", "xia_old")
WORK = ROOT / "build_tmp" / "bench_motion_library"
# feature -> how it is compared (relative %, or degrees for the back slope)
COMPARED = ("gait_period_s", "speed_per_height", "step_per_height", "arm_swing", "stoop_back_slope_deg")


def _arm_swing(f):
    arms = [f.get(f"arm_swing_front_{s}", 0) + f.get(f"arm_swing_back_{s}", 0) for s in ("left", "right")]
    return sum(arms) / 2.0


def compared(features: dict) -> dict:
    """The closed loop's features of one measurement (ratios to the measured height)."""
    h = features["height_m"]
    return {"gait_period_s": features["gait_period_s"], "speed_per_height": features["speed_m_per_s"] / h,
            "step_per_height": features["step_length_m"] / h, "arm_swing": _arm_swing(features),
            "stoop_back_slope_deg": features["stoop_back_slope_deg"]}


def residuals(subject: dict, character: dict) -> dict:
    """Character minus subject: % for the ratios and the arm swing, degrees for the back slope."""
    s, c = compared(subject), compared(character)
    return {k: (c[k] - s[k]) if k == "stoop_back_slope_deg" else 100.0 * (c[k] / s[k] - 1.0) for k in COMPARED}


def _child(work: Path, held_out: list[str]) -> dict:
    """In a bpy process: build the library, then each held-out walk's two closed loops."""
    import bpy

    import gait_core
    from gait_core.blend import load_standard_models, merge_motion_library

    from blend_assets import motion_library as ml
    from blend_assets.factory import motion_library as fml

    bpy.ops.wm.read_factory_settings(use_empty=True)
    work.mkdir(parents=True, exist_ok=True)
    library_path = work / "library.json"
    timings = {}
    if not library_path.exists():
        started = time.perf_counter()
        fml.build_library([DATA / p for p in WALKS.values()], library_path, names=list(WALKS), walks=1,
                          work_dir=work / "library", force=True)
        timings["library_build_s"] = time.perf_counter() - started
    library = ml.load_motion_library(library_path)
    ml.register_motion_library(library)
    table = load_standard_models()
    rows = {}
    for name in held_out:
        subject = dict(library.motions[name].features)
        person = {**subject, "schema": "gait-features/1"}
        row = {"subject": subject, "solves": {}}
        for arm, models in (("library", merge_motion_library(table, library_path, alone=True, exclude=[name])),
                            ("built_in", table)):
            rates = gait_core.solve_person(person, models)
            motion_rates = {k: v for k, v in rates.motion.rates.items() if v > 1e-4}
            cache = work / "loops" / name / arm
            result_file = cache / "result.json"
            if result_file.exists() and json.loads(result_file.read_text()).get("rates") == motion_rates:
                measured = json.loads(result_file.read_text())
            else:
                started = time.perf_counter()
                measured = fml.measure_motion(motion_rates, cache, walks=1, period_s=subject["gait_period_s"])
                measured = {"rates": motion_rates, "features": measured["features"],
                            "seconds": time.perf_counter() - started}
                result_file.write_text(json.dumps(measured))
            row["solves"][arm] = {"rates": motion_rates, "features": measured["features"],
                                  "solve_residual": rates.motion.residual,
                                  "residual": residuals(subject, measured["features"])}
        rows[name] = row
    return {"rows": rows, "timings": timings, "library": {k: m.info for k, m in library.motions.items()},
            "library_build": dict(library.data.get("build") or {})}


def run(*, quick: bool = False, log=print) -> dict:
    missing = [p for p in WALKS.values() if not (DATA / p).is_file()]
    if missing:
        return {"skipped": f"shared data missing: {missing[0]}"}
    held_out = list(QUICK_HELD_OUT if quick else WALKS)
    out = WORK / "result.json"
    code = ("import sys, json; from pathlib import Path; from benchmarks.bench_motion_library import _child; "
            "r = _child(Path(sys.argv[1]), sys.argv[3:]); Path(sys.argv[2]).write_text(json.dumps(r))")
    started = time.perf_counter()
    with open(WORK.parent / "bench_motion_library.log", "w") as log_file:
        subprocess.run([sys.executable, "-c", code, str(WORK), str(out), *held_out], cwd=ROOT, check=True,
                       stdout=log_file, stderr=subprocess.STDOUT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    result = json.loads(out.read_text())
    result["seconds"] = time.perf_counter() - started
    return result


def _fmt_rates(rates):
    return ", ".join(f"{k} {v:.2f}" for k, v in sorted(rates.items(), key=lambda kv: -kv[1]) if v >= 0.01)


def markdown(results: dict) -> str:
    if "skipped" in results:
        return f"## Motion library (leave one out)\n\nSkipped: {results['skipped']}.\n"
    lines = ["## Motion library (leave one out)", "",
             "Each shared mocap walk is the subject (its studio features), solved over the other library walks "
             "alone and over the built-in seven alone; the solved character is rendered in the studio at the "
             "subject's period and measured again. Residual = character − subject (% of the subject's value; "
             "back slope in degrees). Basis body, side camera, one studio walk per render.", "",
             "| held out | solved over | rates | period % | speed/height % | step/height % | arm swing % | "
             "back slope ° |", "|---|---|---|---:|---:|---:|---:|---:|"]
    means = {}
    for name, row in results["rows"].items():
        for arm in ("library", "built_in"):
            solve = row["solves"][arm]
            r = solve["residual"]
            for k, v in r.items():
                means.setdefault(arm, {}).setdefault(k, []).append(abs(v))
            lines.append(f"| {name} | {'other library walks' if arm == 'library' else 'built-in seven'} | "
                         f"{_fmt_rates(solve['rates'])} | " + " | ".join(f"{r[k]:+.1f}" for k in COMPARED) + " |")
    lines += ["", "| abs residual, mean (median), solved over | period % | speed/height % | step/height % | "
              "arm swing % | back slope ° |", "|---|---:|---:|---:|---:|---:|"]
    for arm, values in means.items():
        lines.append(f"| {'other library walks' if arm == 'library' else 'built-in seven'} | "
                     + " | ".join(f"{statistics.mean(values[k]):.1f} ({statistics.median(values[k]):.1f})"
                                  for k in COMPARED) + " |")
    build_s = results.get("timings", {}).get("library_build_s") or results.get("library_build", {}).get("seconds")
    if build_s:
        lines += ["", f"Library build (6 walks: import, retarget, cut, one studio walk each, measure): {build_s:.0f} s."]
    lines += ["", f"Run: {results.get('seconds', 0):.0f} s."]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    results = run(quick="--quick" in sys.argv)
    print(markdown(results))
