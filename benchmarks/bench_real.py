"""Real footage: CASIA-B walks of three people, one row per walk.

CASIA-B (90° view, 320×240, 25 fps) gives no ground truth and no camera, but one person's
walks must agree with each other, with a bag or a coat too, and every walk must be either a
plausible person or warned about (``gait_core.plausibility``).  Each walk is measured as a
user would: subject 001 with its empty-room clip for background subtraction
(``side_background``, ``key='none'``), subjects 003 and 004, who have none, with the
background estimated from the walk itself.  The camera numbers only scale metric values;
the walk-to-walk spread is reported in pixels and frames, which they do not touch.

Targets: subject 001's six normal walks agree on the period within 3 % (CV); its bag and
coat walks give the height and the period within 3 % of the normal walks' mean; every walk
is within a plausible range or carries a plausibility warning.  Segmentation: subject 001's
normal walks measured both ways (empty-room clip, background from the walk) side by side.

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
CARRY_TARGET = 0.03          # bag / coat against the normal walks' mean: height and period
# CASIA-B publishes no calibration; any plausible camera (it only scales metres).
CAMERA = {"distance_m": 4.0, "focal_px": 300.0}
NORMAL = tuple(f"001-nm-{k:02d}" for k in range(1, 7))
CARRYING = ("001-bg-01", "001-cl-01")
OTHERS = ("003-nm-01", "004-nm-01")
FEATURES = (
    ("gait_period_frames", "period", "frames"),
    ("cadence_steps_per_min", "cadence", "steps/min"),
    ("step_length_px", "step length", "px"),
    ("arm_swing_left", "arm swing left (front + back)", "GSV px"),
    ("arm_swing_right", "arm swing right (front + back)", "GSV px"),
    ("stoop_back_slope_deg", "stoop (back slope)", "°"),
    ("trunk_lean_deg", "trunk lean", "°"),
    ("height_px", "walking height", "px"),
    ("height_m", "height", "m"),
)


def _sum(a, b):
    return None if a is None or b is None else a + b


def measure_one(name: str, *, empty_room: bool = True) -> dict:
    """Measure CASIA walk ``<name>-090.avi``; its features as a flat dict, warnings included.

    ``empty_room``: use ``001-bkgrd-090.avi`` for subject 001 (the others never have one).
    """
    from gait_core import CameraSetup, ViewCamera
    from gait_core.pipeline import measure_walk
    from gait_core.plausibility import PREFIX

    camera = CameraSetup(side=ViewCamera(**CAMERA))
    background = DATA / "001-bkgrd-090.avi" if empty_room and name.startswith("001-") else None
    path = DATA / f"{name}-090.avi"
    started = time.perf_counter()
    result = measure_walk(side=path, camera=camera, side_background=background, key="none")
    seconds = time.perf_counter() - started
    f, side = result.features, result.side
    step_px = None
    if side.speed_px_per_frame is not None and f.gait_period_frames is not None:
        step_px = abs(side.speed_px_per_frame) * f.gait_period_frames / 2
    warnings = [w for w in f.warnings if "no front view" not in w]
    # A second reading of the period, independent of the autocorrelation: the walk's own
    # steps (the front leg's reaches, one a step), twice their mean spacing.
    reach = np.asarray(side.leg_reach_time, float)
    steps_period = float(2.0 * np.mean(np.diff(reach))) if len(reach) >= 3 else None
    return {
        "walk": name, "background": "empty-room clip" if background else "from the walk",
        "frames_used": f.frames_used_side, "seconds": seconds,
        "gait_period_frames": f.gait_period_frames, "cadence_steps_per_min": f.cadence_steps_per_min,
        "steps_period_frames": steps_period, "step_length_px": step_px, "height_m": f.height_m,
        "height_px": side.height_px,
        "thickness_m": f.thickness_m, "step_length_m": f.step_length_m,
        "arm_swing_left": _sum(f.arm_swing_front_left, f.arm_swing_back_left),
        "arm_swing_right": _sum(f.arm_swing_front_right, f.arm_swing_back_right),
        "stoop_back_slope_deg": f.stoop_back_slope_deg, "trunk_lean_deg": f.trunk_lean_deg,
        "leg_phase_asymmetry_frames": f.leg_phase_asymmetry_frames,
        "period_peak": side.period.peak_value if side.period else None,
        "direction": f.walking_direction_side, "warnings": warnings,
        "implausible": [w[len(PREFIX):] for w in warnings if w.startswith(PREFIX)],
    }


def measure_walks(*, walks=range(1, 7)) -> list[dict]:
    """Subject 001's normal walks ``001-nm-0<k>`` (kept for callers of the old section)."""
    return [measure_one(f"001-nm-{k:02d}") for k in walks]


def spread(values) -> dict:
    """Mean, sample SD and coefficient of variation of the values that were measured."""
    data = np.array([v for v in values if v is not None], float)
    if len(data) < 2:
        return {"n": int(len(data)), "mean": None, "sd": None, "cv": None}
    mean, sd = float(data.mean()), float(data.std(ddof=1))
    return {"n": int(len(data)), "mean": mean, "sd": sd, "cv": sd / abs(mean) if mean else None,
            "min": float(data.min()), "max": float(data.max())}


def plausible_ranges(walk: dict) -> list[str]:
    """Out-of-range values of a walk, in words (an empty list: every checked value is human)."""
    from gait_core.plausibility import HEIGHT_RANGE_M, STEP_PER_HEIGHT, THICKNESS_PER_HEIGHT

    out = []
    height = walk["height_m"]
    if height is None or not HEIGHT_RANGE_M[0] <= height <= HEIGHT_RANGE_M[1]:
        out.append(f"height {height}")
    for key, bounds in (("step_length_m", STEP_PER_HEIGHT), ("thickness_m", THICKNESS_PER_HEIGHT)):
        if height and walk[key] is not None and not bounds[0] <= walk[key] / height <= bounds[1]:
            out.append(f"{key} / height {walk[key] / height:.2f}")
    if walk["gait_period_frames"] is None or not 0.8 * 25 <= walk["gait_period_frames"] <= 1.6 * 25:
        out.append(f"period {walk['gait_period_frames']}")
    return out


def run(*, quick: bool = False) -> dict:
    if not DATA.is_dir():
        return {"skipped": f"{DATA} is missing (see ../shared/data/README.md)"}
    normal = NORMAL[:3] if quick else NORMAL
    walks = [measure_one(name) for name in normal + CARRYING + OTHERS]
    by_name = {w["walk"]: w for w in walks}
    for w in walks:
        w["out_of_range"] = plausible_ranges(w)
        w["plausible_or_warned"] = not w["out_of_range"] or bool(w["implausible"])
    normals = [by_name[n] for n in normal]
    stats = {key: spread([w[key] for w in normals]) for key, _label, _unit in FEATURES}
    carrying = {}
    for name in CARRYING:
        w = by_name[name]
        rel = {key: (w[key] / stats[key]["mean"] - 1.0) if w[key] is not None and stats[key]["mean"] else None
               for key in ("height_m", "gait_period_frames")}
        steps = spread([n["steps_period_frames"] for n in normals])["mean"]
        own = w["steps_period_frames"]
        rel["steps_period_frames"] = (own / steps - 1.0) if own and steps else None
        rel["normal_period_range"] = [stats["gait_period_frames"]["min"], stats["gait_period_frames"]["max"]]
        carrying[name] = {**rel, "pass": all(rel[k] is not None and abs(rel[k]) <= CARRY_TARGET
                                             for k in ("height_m", "gait_period_frames"))}
    # Segmentation: the same normal walks with the background estimated from the walk itself.
    from_walk = [measure_one(name, empty_room=False) for name in normal[:3]]
    segmentation = [{"walk": a["walk"], "height_px_empty_room": a["height_px"], "height_px_from_walk": b["height_px"],
                     "period_empty_room": a["gait_period_frames"], "period_from_walk": b["gait_period_frames"],
                     "implausible_from_walk": b["implausible"]}
                    for a, b in zip(normals, from_walk)]
    cv = stats["gait_period_frames"]["cv"]
    return {"walks": walks, "spread": stats, "camera": CAMERA, "carrying": carrying,
            "segmentation": segmentation,
            "period_cv_target": PERIOD_CV_TARGET, "carry_target": CARRY_TARGET,
            "period_pass": cv is not None and cv <= PERIOD_CV_TARGET,
            "carry_pass": all(c["pass"] for c in carrying.values()),
            "plausible_pass": all(w["plausible_or_warned"] for w in walks)}


def _fmt(value, digits=2):
    return "—" if value is None else f"{value:.{digits}f}"


def _pct(value):
    return "—" if value is None else f"{100 * value:+.1f} %"


def verdicts(results: dict) -> list[dict]:
    """The real footage's targets (for the report's *Targets at a glance*)."""
    if "skipped" in results:
        return [{"target": "CASIA-B walk-to-walk period CV", "figure": f"skipped: {results['skipped']}", "ok": None}]
    cv = results["spread"]["gait_period_frames"]["cv"]
    out = [{"target": f"CASIA-B walk-to-walk period CV ≤ {100 * results['period_cv_target']:.0f} %",
            "figure": "—" if cv is None else f"{100 * cv:.1f} %", "ok": bool(results["period_pass"])}]
    if "carrying" in results:
        figures = "; ".join(f"{name}: height {_pct(c['height_m'])}, period {_pct(c['gait_period_frames'])}"
                            for name, c in results["carrying"].items())
        out.append({"target": f"CASIA-B bag / coat walks: height and period within "
                              f"{100 * results['carry_target']:.0f} % of the normal walks",
                    "figure": figures, "ok": bool(results["carry_pass"])})
        bad = [w["walk"] for w in results["walks"] if not w["plausible_or_warned"]]
        out.append({"target": "CASIA-B: every walk plausible or warned about",
                    "figure": f"{len(results['walks']) - len(bad)} of {len(results['walks'])}"
                              + (f" (not: {', '.join(bad)})" if bad else ""), "ok": bool(results["plausible_pass"])})
    return out


def markdown(results: dict) -> str:
    lines = ["## Real footage: CASIA-B walks of three people", ""]
    if "skipped" in results:
        return "\n".join(lines + [f"Skipped: {results['skipped']}.", ""])
    walks = results["walks"]
    normal = [w for w in walks if w["walk"].startswith("001-nm")]
    lines += [f"{len(normal)} normal walks of subject 001, its bag and coat walks (empty-room clip for the "
              "background), and one walk each of subjects 003 and 004 (no empty-room clip: background from "
              "the walk); 90°, 320×240, 25 fps, camera taken as "
              f"{results['camera']['distance_m']:g} m / {results['camera']['focal_px']:g} px (it only scales metres). "
              "No ground truth: one person's walks must agree, and every walk must be plausible or warned about.", "",
              "Spread of subject 001's normal walks (sample SD / mean):", "",
              "| feature | unit | mean | SD | spread (CV) | min – max | target |",
              "|---|---|---:|---:|---:|---:|---|"]
    for key, label, unit in FEATURES:
        s = results["spread"][key]
        target = ""
        if key == "gait_period_frames":
            verdict = "PASS" if results["period_pass"] else "FAIL"
            target = f"≤ {100 * results['period_cv_target']:.0f} % — **{verdict}**"
        cv = "—" if s["cv"] is None else f"{100 * s['cv']:.1f} %"
        rng = "—" if s["mean"] is None else f"{s['min']:.2f} – {s['max']:.2f}"
        lines.append(f"| {label} | {unit} | {_fmt(s['mean'])} | {_fmt(s['sd'])} | {cv} | {rng} | {target} |")
    if "carrying" in results:
        lines += ["", f"Carrying (against the normal walks' mean; target ±{100 * results['carry_target']:.0f} %):", "",
                  "| walk | height | period | period from its steps (against the normal walks' steps) | "
                  "verdict |", "|---|---:|---:|---:|---|"]
        for name, c in results["carrying"].items():
            lines.append(f"| {name} | {_pct(c['height_m'])} | {_pct(c['gait_period_frames'])} | "
                         f"{_pct(c.get('steps_period_frames'))} | **{'PASS' if c['pass'] else 'FAIL'}** |")
        low, high = next(iter(results["carrying"].values()))["normal_period_range"]
        lines += ["", f"The normal walks' periods themselves span {low:.2f}–{high:.2f} frames; a walk whose "
                      "period misses the target by its steps too walked at another cadence (not a measuring error)."]
    lines += ["", "Per walk:", "",
              "| walk | background | frames | period (frames) | height m (px) | step (px) | arm L / R | "
              "back slope ° | trunk lean ° | plausibility |",
              "|---|---|---:|---:|---:|---:|---:|---:|---:|---|"]
    for w in walks:
        if w.get("implausible"):
            verdict = "warned: " + "; ".join(x.split(";")[0] for x in w["implausible"])
        elif w.get("out_of_range"):
            verdict = "**out of range, not warned**: " + ", ".join(w["out_of_range"])
        else:
            verdict = "plausible"
        lines.append(f"| {w['walk']} | {w['background']} | {w['frames_used']} | {_fmt(w['gait_period_frames'])} | "
                     f"{_fmt(w['height_m'])} ({_fmt(w['height_px'], 1)}) | {_fmt(w['step_length_px'], 1)} | "
                     f"{_fmt(w['arm_swing_left'], 0)} / {_fmt(w['arm_swing_right'], 0)} | "
                     f"{_fmt(w['stoop_back_slope_deg'], 1)} | {_fmt(w['trunk_lean_deg'], 1)} | {verdict} |")
    if results.get("segmentation"):
        lines += ["", "Segmentation: subject 001's walks with the empty-room clip and with the background "
                      "estimated from the walk itself (the path for 003 and 004):", "",
                  "| walk | walking height px: clip / from walk | period: clip / from walk | plausibility from walk |",
                  "|---|---:|---:|---|"]
        for s in results["segmentation"]:
            lines.append(f"| {s['walk']} | {_fmt(s['height_px_empty_room'], 1)} / "
                         f"{_fmt(s['height_px_from_walk'], 1)} | "
                         f"{_fmt(s['period_empty_room'])} / {_fmt(s['period_from_walk'])} | "
                         f"{'; '.join(s['implausible_from_walk']) or 'plausible'} |")
    lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    print(markdown(run(quick="--quick" in sys.argv)))
