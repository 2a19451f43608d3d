"""Real footage: the six CASIA-B normal walks of one person, walk-to-walk spread of the features.

CASIA-B (subject 001, 90° view, 320×240, 25 fps) gives no ground truth and no camera, but
six walks of one person must agree with each other.  Each walk is measured as a user would,
with the empty-room clip for background subtraction (``side_background``, ``key='none'``).
The camera numbers only scale metric values (the spread is reported in pixels and frames,
which they do not touch).  Spread = coefficient of variation (sample standard deviation
over the mean); for the stoop slope, whose mean can be near 0°, also the standard deviation.

Run through ``python3 build.py bench``; standalone: ``python -m benchmarks.bench_real``.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "casia_b_090"
PERIOD_CV_TARGET = 0.03
# CASIA-B publishes no calibration; any plausible camera (it only scales metres).
CAMERA = {"distance_m": 4.0, "focal_px": 300.0}
FEATURES = (
    ("gait_period_frames", "period", "frames"),
    ("cadence_steps_per_min", "cadence", "steps/min"),
    ("step_length_px", "step length", "px"),
    ("arm_swing_left", "arm swing left (front + back)", "GSV px"),
    ("arm_swing_right", "arm swing right (front + back)", "GSV px"),
    ("stoop_back_slope_deg", "stoop (back slope)", "°"),
    ("height_px", "height", "px"),
)


def _sum(a, b):
    return None if a is None or b is None else a + b


def measure_walks(*, walks=range(1, 7)) -> list[dict]:
    """Measure CASIA walks ``001-nm-0<k>-090.avi``; one dict of pixel-domain values per walk."""
    from gait_core import CameraSetup, ViewCamera
    from gait_core.pipeline import measure_walk

    camera = CameraSetup(side=ViewCamera(**CAMERA))
    background = DATA / "001-bkgrd-090.avi"
    out = []
    for k in walks:
        path = DATA / f"001-nm-{k:02d}-090.avi"
        started = time.perf_counter()
        result = measure_walk(side=path, camera=camera, side_background=background, key="none")
        seconds = time.perf_counter() - started
        f, side = result.features, result.side
        step_px = None
        if side.speed_px_per_frame is not None and f.gait_period_frames is not None:
            step_px = abs(side.speed_px_per_frame) * f.gait_period_frames / 2
        out.append({
            "walk": path.name, "frames_used": f.frames_used_side, "seconds": seconds,
            "gait_period_frames": f.gait_period_frames, "cadence_steps_per_min": f.cadence_steps_per_min,
            "step_length_px": step_px,
            "arm_swing_left": _sum(f.arm_swing_front_left, f.arm_swing_back_left),
            "arm_swing_right": _sum(f.arm_swing_front_right, f.arm_swing_back_right),
            "stoop_back_slope_deg": f.stoop_back_slope_deg, "height_px": side.height_px,
            "leg_phase_asymmetry_frames": f.leg_phase_asymmetry_frames,
            "period_peak": side.period.peak_value if side.period else None,
            "direction": f.walking_direction_side, "warnings": list(f.warnings),
        })
    return out


def spread(values) -> dict:
    """Mean, sample SD and coefficient of variation of the values that were measured."""
    data = np.array([v for v in values if v is not None], float)
    if len(data) < 2:
        return {"n": int(len(data)), "mean": None, "sd": None, "cv": None}
    mean, sd = float(data.mean()), float(data.std(ddof=1))
    return {"n": int(len(data)), "mean": mean, "sd": sd, "cv": sd / abs(mean) if mean else None,
            "min": float(data.min()), "max": float(data.max())}


def run(*, quick: bool = False) -> dict:
    if not DATA.is_dir():
        return {"skipped": f"{DATA} is missing (see ../shared/data/README.md)"}
    walks = measure_walks(walks=range(1, 4) if quick else range(1, 7))
    stats = {key: spread([w[key] for w in walks]) for key, _label, _unit in FEATURES}
    cv = stats["gait_period_frames"]["cv"]
    return {"walks": walks, "spread": stats, "camera": CAMERA,
            "period_cv_target": PERIOD_CV_TARGET,
            "period_pass": cv is not None and cv <= PERIOD_CV_TARGET}


def _fmt(value, digits=2):
    return "—" if value is None else f"{value:.{digits}f}"


def verdicts(results: dict) -> list[dict]:
    """The period-spread target (for the report's *Targets at a glance*)."""
    if "skipped" in results:
        return [{"target": "CASIA-B walk-to-walk period CV", "figure": f"skipped: {results['skipped']}", "ok": None}]
    cv = results["spread"]["gait_period_frames"]["cv"]
    return [{"target": f"CASIA-B walk-to-walk period CV ≤ {100 * results['period_cv_target']:.0f} %",
             "figure": "—" if cv is None else f"{100 * cv:.1f} %", "ok": bool(results["period_pass"])}]


def markdown(results: dict) -> str:
    lines = ["## Real footage: six CASIA-B walks of one person (walk-to-walk spread)", ""]
    if "skipped" in results:
        return "\n".join(lines + [f"Skipped: {results['skipped']}.", ""])
    walks = results["walks"]
    lines += [f"{len(walks)} normal walks of subject 001 (90°, 320×240, 25 fps), background subtraction "
              "with the empty-room clip. No ground truth: the walks must agree with each other. "
              "Spread = sample SD / mean.", "",
              "| feature | unit | mean | SD | spread (CV) | min – max | target |", "|---|---|---:|---:|---:|---:|---|"]
    for key, label, unit in FEATURES:
        s = results["spread"][key]
        target = ""
        if key == "gait_period_frames":
            verdict = "PASS" if results["period_pass"] else "FAIL"
            target = f"≤ {100 * results['period_cv_target']:.0f} % — **{verdict}**"
        cv = "—" if s["cv"] is None else f"{100 * s['cv']:.1f} %"
        rng = "—" if s["mean"] is None else f"{s['min']:.2f} – {s['max']:.2f}"
        lines.append(f"| {label} | {unit} | {_fmt(s['mean'])} | {_fmt(s['sd'])} | {cv} | {rng} | {target} |")
    lines += ["", "| walk | frames used | period (frames) | step (px) | arm L / R | stoop ° | "
                  "leg asymmetry (frames) | autocorr. peak |", "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for w in walks:
        lines.append(f"| {w['walk']} | {w['frames_used']} | {_fmt(w['gait_period_frames'])} | "
                     f"{_fmt(w['step_length_px'], 1)} | {_fmt(w['arm_swing_left'], 0)} / "
                     f"{_fmt(w['arm_swing_right'], 0)} | {_fmt(w['stoop_back_slope_deg'], 1)} | "
                     f"{_fmt(w['leg_phase_asymmetry_frames'], 1)} | {_fmt(w['period_peak'])} |")
    lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    print(markdown(run(quick="--quick" in sys.argv)))
