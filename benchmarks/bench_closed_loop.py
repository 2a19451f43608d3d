"""Closed loop: measure a subject -> solve blend rates -> build the character -> render -> measure.

The subject is a studio render with known truth (:mod:`benchmarks.bench_accuracy`), inside
or outside the standard models' range.  Its measurement goes through the add-on's pipeline
exactly as a user's would (``addon.pipeline.solve`` and ``addon.pipeline.build``: the bundled
``gait_character.blend``, the walk mixed and time-scaled to the measured period, stride
matched, asymmetry on), the character is rendered in the *same* studio camera, and measured
again.  Per feature the difference subject vs re-measured character shows what the whole
chain keeps.

Targets (inside the range): every feature within 3 % (height within 1.5 cm).  Stoop (a small
angle) is judged against 3 % of the standard motion models' spread in it; the leg-phase
asymmetry (frames, near 0) is shown but not judged.

The subject walks ``START_PHASES`` (12) times: the same walk started a twelfth of a stride
further back each time (so a twelfth of a cycle later at every point of the picture), and
its features are those walks combined (:func:`gait_core.combine_walks`, the mean), as a
kiosk that lets a visitor walk past several times would measure them.  The character is
solved from them, rendered at the same twelve start phases and re-measured the same way.  One walk
is not enough to judge a character by: one render's arm swing depends on where its half
cycles fall in the picture (the arms' parallax near the image's sides), and the same walk
read an arm 6 % RMS, up to 19 %, apart from one start phase to the next.  With a one-walk
subject (the protocol up to December 2026) that error went into the solve and, again, into
the comparison: two characters read their arms up to 8 % from the subject where, against
the same chain run with the subject's own rates, they were within 1 %.  What one walk would
have read is reported beside the result (each walk against the mean of the walks), and so
is how sure each arm's difference is: walk k of the character against walk k of the subject,
the mean of those paired differences and its standard error, so a difference is called
inside or outside the target only when it is more than two standard errors from ±3 %.
Twelve walks, not six (the protocol of session 12) or three (before the studio's renders
became 2.5 times cheaper): even the mean of six walks moves by more than half the target
when the render changes by nothing a viewer could see.  mix_a's character built with arm
scales 1.000 and again with 0.999 read its left arm 1.7 % apart over the same six start
phases, and the six-walk bench judged it +3.6 % and +4.5 % (FAIL) on two runs whose
characters differed by 0.0002 in an arm scale; over twelve walks it reads −0.4 ± 0.9 %.
The paired standard errors went from 0.5–1.6 % to 0.4–1.4 %.  The later start phases, of the subject and of the character, are rendered from the side only
(:attr:`StudioCase.side_only`, about 40 % less render time): the front view gives the body
width alone, which the start phase does not change, so both sides' width is their first
walk's.

A judged subject filmed in a camera set-up other than the standard models' studio (mix_a:
3.2 m, 620 px, 25 fps) is solved with that set-up's camera calibration
(:mod:`blend_assets.calibrate`: the average walk rendered in a copy of the camera, 6 walks,
about 40 s on a cold cache), as a kiosk with that camera would be set up.  Without it mix_a's
character read its right arm 5.5 ± 0.6 % below the subject's: the standard models were
measured in another set-up, which reads the arm swing differently (docs/camera_study.md).

The subjects made to lie outside the range (:data:`OUTSIDE_BY_DESIGN`) walk once, and their
characters are rendered once: they are reported, not judged, and solved without a camera
calibration (six more renders each for numbers nobody judges).

With ``floor=True`` (``python3 build.py bench --floor``) a second build per rate-defined
subject takes the subject's *own* blend rates and arm scales (a perfect solve) through the
same pipeline, render and measurement: its differences are the floor that the instrument and
the pipeline (time scaling, stride matching) set, whatever the solver does.  It doubles the
in-range renders (about 3 min on a cold cache) for a diagnosis, so it is not run by default.

Renders are cached under ``build_tmp/bench/closed_loop/`` by a hash of the subject's
measured features, the add-on and generator sources and the bundled assets.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from . import bench_accuracy as acc

ROOT = Path(__file__).resolve().parents[1]
WORK = ROOT / "build_tmp" / "bench" / "closed_loop"
RENDER_VERSION = 2   # 2: the later start phases from the side only
START_PHASES = 12       # renders per character, started k / START_PHASES of a stride apart
QUICK_START_PHASES = 1
SUBJECTS = ("default", "mix_a", "arms_left_big", "bandai_normal", "child_1.30", "tall_2.00")
QUICK_SUBJECTS = ("default",)
# Subjects made to lie outside the standard models' range (a height beyond the body models',
# a real walk swinging its arms beyond the motion models'): reported, not judged, so they walk
# once (6 start phases would add 30 renders, about 3 min on a cold cache, to numbers nobody
# judges).  One walk reads an arm ~6 % RMS off the mean of three.
OUTSIDE_BY_DESIGN = ("bandai_normal", "child_1.30", "tall_2.00")
ADDON_SOURCES = ("addon/pipeline.py", "addon/services/character.py", "addon/services/walk.py",
                 "addon/services/assets.py", "addon/services/blend.py", "blend_assets/gait_character.blend",
                 "blend_assets/standard_models.json",
                 *sorted(f"gait_core/blend/{p.name}" for p in (ROOT / "gait_core" / "blend").glob("*.py")))  # the solver decides the character
RELATIVE_TARGET = 0.03
HEIGHT_TARGET_M = 0.015
FEATURES = (  # key, label, how compared
    ("height_m", "height", "abs_cm"),
    ("width_m", "width", "rel"),
    ("thickness_m", "thickness", "rel"),
    ("speed_m_per_s", "speed", "rel"),
    ("step_length_m", "step length", "rel"),
    ("gait_period_s", "period", "rel"),
    ("cadence_steps_per_min", "cadence", "rel"),
    ("arm_swing_left", "arm swing left", "rel"),
    ("arm_swing_right", "arm swing right", "rel"),
    ("stoop_back_slope_deg", "stoop (back slope)", "stoop"),
    ("leg_phase_asymmetry_frames", "leg-phase asymmetry", "shown"),
)


def _feature_values(features: dict) -> dict:
    """The measured values only: not the notes and sources, which name the subject's cache
    folder (whose key changes with the studio's sources) and so would re-render every
    character whenever the subjects are re-rendered."""
    return {name: value for name, value in features.items() if name not in ("details", "warnings")}


def _key(subject_features: dict, config: dict) -> str:
    digest = hashlib.sha256(json.dumps({"features": subject_features, "config": config,
                                        "version": RENDER_VERSION}, sort_keys=True).encode())
    for name in ADDON_SOURCES + tuple(f"blend_assets/{n}" for n in acc.GENERATOR_SOURCES):
        digest.update(name.encode() + acc.source_digest(ROOT / name))
    return digest.hexdigest()[:12]


_WORKER = ("import sys; sys.path.insert(0, sys.argv[1]); "
           "from benchmarks.bench_closed_loop import _worker; sys.exit(_worker(sys.argv[2]))")


def _worker(params_path) -> int:
    """Solve, build with the add-on's pipeline, render in the studio (own process, bpy)."""
    params = json.loads(Path(params_path).read_text())
    out = Path(params["out_dir"])
    from addon import pipeline
    from blend_assets.factory import studio

    _scene, config = acc.empty_studio_scene(params["studio"])   # the walk is keyed at its rate
    pipeline.ensure_registered()
    features_path = out / "subject_features.json"
    started = time.perf_counter()
    rates = pipeline.solve(features_path, calibration=params.get("calibration"))
    own = params.get("own_rates")
    if own is not None:   # the perfect solve: the subject's own rates and arm scales
        for kind in ("body", "motion"):
            rates[kind]["rates"] = {m: float(own[kind].get(m, 0.0)) for m in rates[kind]["rates"]}
        rates["asymmetry"].update(own["asymmetry"])
    solve_s = time.perf_counter() - started
    started = time.perf_counter()
    built = pipeline.build(features_path, rates, name="Subject", cycles=14)
    build_s = time.perf_counter() - started
    speed = float(built.walk["speed_m_per_s"])
    frames = None if params["full_crossing"] else acc.frames_in_view(config, speed)
    start_offset_strides = float(params.get("start_offset_strides", 0.0))
    if start_offset_strides:
        config = acc.started_later(config, start_offset_strides, stride_m=float(built.walk["stride_m"]))
    views = ("side",) if params.get("side_only") else ("side", "front")
    result = studio.render_walk(out, character=built.rig, config=config, frames=frames, views=views)
    (out / "build.json").write_text(json.dumps({"rates": rates, "walk": built.walk, "solve_s": solve_s,
                                                "build_s": build_s, "render_timing": result["timing"],
                                                "frames_requested": frames, "views": list(views),
                                                "start_offset_strides": start_offset_strides}, indent=1, default=str) + "\n")
    return 0


def needs_calibration(case) -> bool:
    """A judged subject filmed with a side camera other than the standard models' studio's: its
    solve takes that set-up's camera calibration, as a kiosk with such a camera would."""
    from blend_assets.factory.calibrate import CAMERA_FIELDS, is_studio_camera

    return case.name not in OUTSIDE_BY_DESIGN and not is_studio_camera(
        {k: v for k, v in case.studio.items() if k in CAMERA_FIELDS})


def calibrate_studio(case, camera_path: Path, *, log=print):
    """The camera calibration of the subject's studio (``blend_assets.calibrate``, renders cached
    under ``build_tmp/bench/closed_loop/calibration``)."""
    from blend_assets.factory import calibrate

    return calibrate.calibrate(camera_path, work_dir=WORK / "calibration", jobs=acc.jobs(),
                               log=lambda line: log(f"  {case.name}: {line.strip()}"))


def own_rates(case) -> dict | None:
    """The subject's own blend rates and asymmetry controls, or None (mocap, a scaled body,
    or arm scales that differ forward and backward, which the controls cannot express)."""
    if case.bvh or case.scale != 1.0:
        return None
    asym = dict(case.asymmetry)
    scales = {}
    for side, key in (("L", "left"), ("R", "right")):
        front, back = asym.pop(f"arm_front_{side}", 1.0), asym.pop(f"arm_back_{side}", 1.0)
        if front != back:
            return None
        scales[f"arm_swing_scale_{key}"] = float(front)
    phase = float(asym.pop("leg_phase", 0.0))
    if asym:
        return None
    body = dict(case.body) or {name: 0.25 for name in acc.BODY_MODELS}   # the Basis: their mean
    return {"body": body, "motion": dict(case.motion),
            "asymmetry": {**scales, "leg_phase_offset_cycles": phase}}


def _is_built(folder: Path) -> bool:
    """Rendered and complete: build.json (written last) and the views it lists."""
    if not all((folder / n).is_file() for n in ("side.mp4", "camera.json", "truth.json", "build.json")):
        return False
    try:
        views = json.loads((folder / "build.json").read_text()).get("views", ["side", "front"])
    except ValueError:
        return False
    return all((folder / f"{view}.mp4").is_file() for view in views)


def _phase_folders(out: Path, phases: int) -> list[Path]:
    """The character's renders: start phase 0 in ``out`` itself, phase k in ``out/phase-k``."""
    return [out] + [out / f"phase-{k}" for k in range(1, phases)]


def _compare(subject: dict, character: dict, stoop_spread: float | None) -> dict:
    out = {}
    for key, _label, how in FEATURES:
        s, c = subject.get(key), character.get(key)
        if s is None or c is None:
            out[key] = {"subject": s, "character": c, "diff": None, "ok": None}
            continue
        if how == "abs_cm":
            diff, ok = 100.0 * (c - s), abs(c - s) <= HEIGHT_TARGET_M
        elif how == "rel":
            diff = 100.0 * (c / s - 1.0) if s else None
            ok = diff is not None and abs(diff) <= 100 * RELATIVE_TARGET
        elif how == "stoop":
            diff = c - s
            ok = None if not stoop_spread else abs(diff) <= RELATIVE_TARGET * stoop_spread
        else:
            diff, ok = c - s, None
        out[key] = {"subject": s, "character": c, "diff": diff, "ok": ok}
    return out


def _stoop_spread() -> float | None:
    try:
        table = json.loads((ROOT / "blend_assets" / "standard_models.json").read_text())
        values = [m["stoop_back_slope_deg"] for m in table["motion"].values() if m.get("stoop_back_slope_deg") is not None]
        return float(max(values) - min(values)) if values else None
    except (OSError, KeyError, ValueError, TypeError):
        return None


def subject_walks(case, phases: int) -> list:
    """The subject's walks: the case itself and, for k = 1 .. phases - 1, the same walk started
    k / phases of a stride later (rendered and cached as accuracy cases of their own)."""
    return [case] + [dataclasses.replace(case, name=f"{case.name}.walk{k + 1}", start_offset_strides=k / phases,
                                         side_only=True)
                     for k in range(1, phases)]


def _combined(folders: list[Path], *, sheet=None):
    """Measure each render and combine them as one person's walks: (GaitFeatures, per-walk values)."""
    from gait_core import combine_walks

    each = [acc.measure_folder(folder, sheet=sheet if index == 0 else None).features
            for index, folder in enumerate(folders)]
    return combine_walks(each, names=[f.name for f in folders]), [acc.measured_values(f) for f in each]


def run(*, quick: bool = False, floor: bool = False, log=print) -> dict:
    names = QUICK_SUBJECTS if quick else SUBJECTS
    start_phases = QUICK_START_PHASES if quick else START_PHASES
    # A quick run keeps its renders apart: pruning would otherwise delete the full run's.
    work = WORK / "quick" if quick else WORK
    cases, _skipped = acc.available([c for c in acc.CASES if c.name in names])
    phases_of = {case.name: 1 if case.name in OUTSIDE_BY_DESIGN else start_phases for case in cases}
    walks_of = {case.name: subject_walks(case, phases_of[case.name]) for case in cases}
    calibrations = {}
    with ThreadPoolExecutor(max_workers=1) as background:
        # The calibrations render beside the subjects' later walks (their camera is walk 1's,
        # an accuracy case rendered before), so that neither pool's last renders run alone.
        ready = {case.name: background.submit(calibrate_studio, case, acc.case_dir(case) / "camera.json", log=log)
                 for case in cases if needs_calibration(case) and acc.is_rendered(acc.case_dir(case))}
        subject_folders = acc.ensure_renders([w for walks in walks_of.values() for w in walks], log=log)
        for case in cases:
            if not needs_calibration(case) or case.name not in subject_folders:
                continue
            try:
                calibrations[case.name] = ready[case.name].result() if case.name in ready else \
                    calibrate_studio(case, subject_folders[case.name] / "camera.json", log=log)
            except Exception as error:   # reported in the subject's row
                calibrations[case.name] = error
    stoop_spread = _stoop_spread()
    jobs, rows, keep = [], [], []
    for case in cases:
        phases = phases_of[case.name]
        row = {"subject": case.name, "describe": case.describe(), "phases": phases}
        rows.append(row)
        folders = [subject_folders.get(w.name) for w in walks_of[case.name]]
        if None in folders:
            row["error"] = "subject not rendered"
            continue
        try:
            measured, row["subject_walks"] = _combined(folders)
        except Exception as error:
            row["error"] = f"subject measurement failed: {type(error).__name__}: {error}"
            continue
        row["truth"] = acc.load_truth(folders[0])
        features = measured.to_dict()
        calibration_path = None
        if case.name in calibrations:
            calibration = calibrations[case.name]
            if isinstance(calibration, Exception):
                row["error"] = f"camera calibration failed: {type(calibration).__name__}: {calibration}"
                continue
            calibration_path = work / f"{case.name}.calibration.json"
            calibration.save(calibration_path, force=True)
            row["calibration"] = {"gains": calibration.gains, "walks": len(calibration.walks)}
        key = _key(_feature_values(features) | ({"calibration": row["calibration"]} if calibration_path else {}),
                   case.studio)
        out = work / f"{case.name}-{key}"
        row["folder"], row["subject_measured"] = str(out), acc.measured_values(measured)
        own = own_rates(case)
        builds = [(out, None)]
        if own is not None:
            own_key = _key({"features": _feature_values(features), "own": own}, case.studio)
            own_out = work / f"{case.name}.own-{own_key}"
            keep.append(own_out)   # kept (its stale keys pruned) by a run without the floor too
            if floor:
                row["own_folder"] = str(own_out)
                builds.append((own_out, own))
        for top, rates in builds:
            for phase, folder in enumerate(_phase_folders(top, phases)):
                if not _is_built(folder):
                    folder.mkdir(parents=True, exist_ok=True)
                    measured.save(folder / "subject_features.json", force=True)
                    jobs.append((case, folder, rates, phase / phases, phase > 0,
                                 None if rates is not None else calibration_path))
    # The longest renders first (both views, high frame rates), so none is left running alone.
    jobs.sort(key=lambda job: job[0].fps * (1 if job[4] else 2), reverse=True)
    if jobs:
        log(f"  building and rendering {len(jobs)} character render(s): "
            + ", ".join(c.name + (" (own rates)" if own else "") + (f" +{offset:.2f} stride" if offset else "")
                        for c, _, own, offset, _, _ in jobs))

    def render(job):
        case, out, own, offset, side_only, calibration = job
        started = time.perf_counter()
        try:
            acc._run_worker(_WORKER, {"out_dir": str(out), "studio": case.studio, "own_rates": own,
                                      "full_crossing": case.full_crossing, "start_offset_strides": offset,
                                      "side_only": side_only,
                                      "calibration": None if calibration is None else str(calibration)}, out)
            log(f"  {case.name}{' (own rates)' if own else ''}{f' +{offset:.2f} stride' if offset else ''}: "
                f"built and rendered in {time.perf_counter() - started:.0f} s")
        except RuntimeError as error:
            (out / "failed.txt").write_text(str(error))
            log(f"  {case.name}: {error}")

    with ThreadPoolExecutor(max_workers=acc.jobs()) as pool:
        list(pool.map(render, jobs))
    acc.prune(work, [Path(r["folder"]) for r in rows if "folder" in r] + keep)
    for row in rows:
        if "folder" not in row:
            continue
        out = Path(row.pop("folder"))
        phases = row["phases"]
        folders = _phase_folders(out, phases)
        unbuilt = [f for f in folders if not _is_built(f)]
        if unbuilt:
            failed = unbuilt[0] / "failed.txt"
            row["error"] = failed.read_text() if failed.exists() else f"character not rendered ({unbuilt[0]})"
            continue
        build = json.loads((out / "build.json").read_text())
        row["rates"] = {k: build["rates"][k]["rates"] for k in ("body", "motion")}
        row["asymmetry"] = {k: build["rates"]["asymmetry"].get(k) for k in
                            ("arm_swing_scale_left", "arm_swing_scale_right", "leg_phase_offset_cycles")}
        row["outside_range"] = build["rates"]["body"]["outside_range"] + build["rates"]["motion"]["outside_range"]
        row["inside"] = not row["outside_range"]
        row["walk"] = {k: build["walk"].get(k) for k in ("period_s", "stride_m", "speed_m_per_s", "speed_scale",
                                                         "measured_speed_m_per_s", "notes")}
        row["build_s"] = build["build_s"]
        try:
            character, row["character_phases"] = _combined(
                folders, sheet=acc.SHEETS / "closed_loop" / f"{row['subject']}.png")
            row["character_measured"] = acc.measured_values(character)
        except Exception as error:
            row["error"] = f"character measurement failed: {type(error).__name__}: {error}"
            continue
        row["compare"] = _compare(row["subject_measured"], row["character_measured"], stoop_spread)
        judged = [v["ok"] for v in row["compare"].values() if v["ok"] is not None]
        row["all_within"] = bool(judged) and all(judged)
        # What one walk of the subject alone reads against the mean of its walks.
        row["one_walk"] = [_compare(row["subject_measured"], walk, stoop_spread) for walk in row["subject_walks"]]
        own_out = Path(row.pop("own_folder")) if "own_folder" in row else None
        own_folders = [] if own_out is None else _phase_folders(own_out, phases)
        if own_folders and all(_is_built(f) for f in own_folders):
            try:
                own_features, row["own_phases"] = _combined(own_folders)
                own_mean = acc.measured_values(own_features)
                row["own_compare"] = _compare(row["subject_measured"], own_mean, stoop_spread)
                # Both sides the mean of the same start phases: the solve and transfer alone.
                row["against_floor"] = _compare(own_mean, row["character_measured"], stoop_spread)
            except Exception as error:
                row["own_error"] = f"{type(error).__name__}: {error}"
    inside = [r for r in rows if r.get("inside")]
    return {"rows": rows, "stoop_spread_deg": stoop_spread, "start_phases": start_phases,
            "inside_pass": bool(inside) and all(r.get("all_within") for r in inside),
            "inside_count": len(inside), "floor": floor}


def _difference_table(rows, key_of_compare) -> list[str]:
    """Markdown rows: one column per subject, the judged features' differences with marks."""
    lines = ["| feature | " + " | ".join(r["subject"] for r in rows) + " |", "|---|" + "---:|" * len(rows)]
    for key, label, how in FEATURES:
        if how == "shown":
            continue
        cells = []
        for r in rows:
            c = r[key_of_compare][key]
            unit = {"abs_cm": " cm", "rel": " %", "stoop": "°"}[how]
            mark = "" if c["ok"] is None else (" ✓" if c["ok"] else " ✗")
            cells.append("—" if c["diff"] is None else f"{c['diff']:+.2f}{unit}{mark}")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines


def _f(value, digits=2):
    return "—" if value is None else f"{value:.{digits}f}"


def _section(title: str, intro: str, last_column: str) -> list[str]:
    """Lines opening a per-subject table of arm swing left / right and stoop, walk by walk."""
    return ["", f"### {title}", "", intro, "",
            f"| subject | arm swing left | arm swing right | stoop | {last_column} |", "|---|---|---|---|---:|"]


def paired_arm_differences(subject_walks, other_walks) -> dict:
    """Per arm: ``other / subject - 1`` (%) walk by walk (walk k of each side started at the
    same phase), their mean and its standard error (None for fewer than 2 walks)."""
    out = {}
    for key in ("arm_swing_left", "arm_swing_right"):
        diffs = [100.0 * (o[key] / s[key] - 1.0) for s, o in zip(subject_walks, other_walks)
                 if s.get(key) and o.get(key) is not None]
        se = float(np.std(diffs, ddof=1) / np.sqrt(len(diffs))) if len(diffs) > 1 else None
        out[key] = {"diffs": diffs, "mean": float(np.mean(diffs)) if diffs else None, "se": se}
    return out


def _against_target(mean_pct: float, se_pct: float) -> str:
    """``inside`` / ``outside`` the ±3 % target by more than two standard errors, or ``undecided``."""
    margin = abs(mean_pct) - 100 * RELATIVE_TARGET
    return "outside" if margin > 2 * se_pct else "inside" if margin < -2 * se_pct else "undecided"


def _paired_section(rows) -> list[str]:
    """Markdown: the arm differences start phase by start phase, with the standard error of
    their mean (how far a difference can be from its expectation by the walks' noise alone)."""
    floor = any(len(r.get("own_phases") or ()) == len(r["character_phases"]) for r in rows)
    lines = ["", "### How sure: the arm differences start phase by start phase", "",
             "Walk k of the character (and of the floor) against walk k of the subject, both started at the same "
             "phase, so most of what the position in the picture adds cancels: character / subject − 1 per "
             "start phase, their mean ± its standard error, and what that says about the target: *inside* or "
             "*outside* when the mean lies more than two standard errors inside or outside ±3 %, *undecided* "
             "when these walks cannot tell.", "",
             "| subject | arm L, phase by phase | arm L, mean ± se | arm R, phase by phase | arm R, mean ± se |"
             + (" floor arm L / R, mean ± se |" if floor else ""),
             "|---|---|---:|---|---:|" + ("---:|" if floor else "")]

    def cells(pair):
        out = []
        for key in ("arm_swing_left", "arm_swing_right"):
            v = pair[key]
            out += [" / ".join(f"{d:+.1f} %" for d in v["diffs"]),
                    "—" if v["mean"] is None else f"{v['mean']:+.2f}" + ("" if v["se"] is None else f" ± {v['se']:.2f}")
                    + " %" + ("" if v["se"] is None else f" ({_against_target(v['mean'], v['se'])})")]
        return out

    for r in rows:
        line = f"| {r['subject']} | " + " | ".join(cells(paired_arm_differences(r["subject_walks"], r["character_phases"])))
        if floor:
            own = r.get("own_phases") or ()
            if len(own) == len(r["character_phases"]):
                pair = paired_arm_differences(r["subject_walks"], own)
                line += " | " + " / ".join("—" if pair[k]["mean"] is None else
                                           f"{pair[k]['mean']:+.2f} ± {pair[k]['se']:.2f} %"
                                           for k in ("arm_swing_left", "arm_swing_right"))
            else:
                line += " | —"
        lines.append(line + " |")
    return lines


def verdicts(results: dict) -> list[dict]:
    """The inside-the-range target (for the report's *Targets at a glance*)."""
    inside = [r for r in results["rows"] if r.get("inside")]
    within = sum(1 for r in inside if r.get("all_within"))
    return [{"target": "subjects inside the standard models' range: every feature within 3 % (height 1.5 cm)",
             "figure": f"{within} of {results['inside_count']} subjects",
             "ok": bool(results["inside_pass"])}]


def markdown(results: dict) -> str:
    rows = results["rows"]
    phases = results.get("start_phases", 1)
    lines = ["## Closed loop: subject → measure → solve → build (add-on pipeline) → render → measure", "",
             "The character is built by `addon.pipeline.solve` + `addon.pipeline.build` (bundled assets, walk "
             "time-scaled to the measured period, stride matched, asymmetry on; a judged subject filmed in a camera "
             "set-up other than the standard models' studio is solved with that set-up's camera calibration, "
             "`python3 build.py calibrate`) and rendered in the subject's own studio camera, "
             + (f"at the same {phases} start phases as the subject's walks (started "
                + ", ".join(f"{k}/{phases}" for k in range(phases))
                + " of a stride later in the cycle; the later ones from the side only, so the width is the "
                "first walk's); each side's features are its walks combined "
                "(`gait_core.combine_walks`: the mean); the subjects made to lie outside the range ("
                + ", ".join(s for s in OUTSIDE_BY_DESIGN if any(r["subject"] == s for r in rows))
                + ") walk once, and so does their character (reported, not judged). "
                if phases > 1 else "once, as the subject walked once. ")
             + "Difference = character − subject (height in cm, stoop in degrees, others in %). "
             f"Target inside the standard models' range: every feature within {100 * RELATIVE_TARGET:.0f} % "
             f"(height {100 * HEIGHT_TARGET_M:.1f} cm; stoop {100 * RELATIVE_TARGET:.0f} % of the motion models' "
             f"spread = {_f(None if results['stoop_spread_deg'] is None else RELATIVE_TARGET * results['stoop_spread_deg'])}°). "
             "Inside/outside = the solver's `outside_range` (features outside the models' min–max).", ""]
    header = "| feature | " + " | ".join(f"{r['subject']}" for r in rows) + " |"
    lines += [header, "|---|" + "---:|" * len(rows)]
    status = []
    for r in rows:
        if "error" in r:
            status.append("error")
        else:
            where = "inside" if r["inside"] else "outside: " + ", ".join(r["outside_range"])
            walks = "" if r.get("phases", phases) == phases else f" ({r['phases']} walk)"
            status.append(f"{where}; **{'PASS' if r['all_within'] else 'FAIL'}**{walks}")
    lines.append("| range; result | " + " | ".join(status) + " |")
    for key, label, how in FEATURES:
        cells = []
        for r in rows:
            if "compare" not in r:
                cells.append("—")
                continue
            c = r["compare"][key]
            if c["diff"] is None:
                cells.append("not measured")
                continue
            unit = {"abs_cm": " cm", "rel": " %", "stoop": "°", "shown": " fr"}[how]
            mark = "" if c["ok"] is None else (" ✓" if c["ok"] else " ✗")
            cells.append(f"{_f(c['subject'], 3)} → {_f(c['character'], 3)} ({c['diff']:+.2f}{unit}){mark}")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += ["", "| subject | setting | body rates | motion rates | arm scales L / R | build s | walk speed scale | notes |",
              "|---|---|---|---|---|---:|---:|---|"]
    for r in rows:
        if "rates" not in r:
            lines.append(f"| {r['subject']} | {r['describe']} | {r.get('error', '')[:200]} | | | | | |")
            continue
        body = ", ".join(f"{k} {v:.2f}" for k, v in r["rates"]["body"].items() if v > 0.005)
        motion = ", ".join(f"{k} {v:.2f}" for k, v in r["rates"]["motion"].items() if v > 0.005)
        notes = list(r["walk"].get("notes") or [])
        if r.get("calibration"):
            gains = r["calibration"]["gains"]
            notes.insert(0, f"camera calibration ({r['calibration']['walks']} walks): arm gains front L/R "
                            f"×{gains['arm_swing_front_left']:.3f}/×{gains['arm_swing_front_right']:.3f}, back L/R "
                            f"×{gains['arm_swing_back_left']:.3f}/×{gains['arm_swing_back_right']:.3f}")
        notes = "; ".join(notes)
        scales = r.get("asymmetry") or {}
        arms = f"{_f(scales.get('arm_swing_scale_left'))} / {_f(scales.get('arm_swing_scale_right'))}"
        lines.append(f"| {r['subject']} | {r['describe']} | {body} | {motion} | {arms} | {_f(r['build_s'])} | "
                     f"{_f(r['walk']['speed_scale'])} | {notes} |")
    walk_rows = [r for r in rows if len(r.get("one_walk") or ()) > 1]
    if walk_rows:
        lines += _section("What one walk reads: each of the subject's walks against the mean of its walks",
                          "The subject's walk k − the combined subject (arm swing in %, stoop in degrees). A "
                          "one-walk measurement carries this into the solve, and a one-walk comparison carries "
                          "it again.", "largest arm difference")
        for r in walk_rows:
            cells, largest = [], 0.0
            for key, unit in (("arm_swing_left", " %"), ("arm_swing_right", " %"), ("stoop_back_slope_deg", "°")):
                diffs = [w[key]["diff"] for w in r["one_walk"]]
                cells.append(" / ".join("—" if d is None else f"{d:+.1f}{unit}" for d in diffs))
                if unit == " %":
                    largest = max([largest] + [abs(d) for d in diffs if d is not None])
            lines.append(f"| {r['subject']} | " + " | ".join(cells) + f" | {largest:.1f} % |")
    phase_rows = [r for r in rows if len(r.get("character_phases") or ()) > 1]
    if phase_rows:
        lines += _section("One render against another: the character at each start phase",
                          "Arm swing (GSV px) and stoop (degrees) read on each render of the same character; "
                          "spread = (max − min) / mean. What one render alone would have judged: the first value.",
                          "arm spread L / R")
        for r in phase_rows:
            cells = []
            for key, digits in (("arm_swing_left", 0), ("arm_swing_right", 0), ("stoop_back_slope_deg", 2)):
                cells.append(" / ".join(_f(v.get(key), digits) for v in r["character_phases"]))
            spreads = []
            for key in ("arm_swing_left", "arm_swing_right"):
                values = [v.get(key) for v in r["character_phases"]]
                spreads.append("—" if None in values or not np.mean(values) else
                               f"{100 * (max(values) - min(values)) / np.mean(values):.1f} %")
            lines.append(f"| {r['subject']} | " + " | ".join(cells) + f" | {' / '.join(spreads)} |")
    paired_rows = [r for r in phase_rows if len(r.get("subject_walks") or ()) == len(r["character_phases"])]
    if paired_rows:
        lines += _paired_section(paired_rows)
    own_rows = [r for r in rows if "own_compare" in r]
    if own_rows:
        lines += ["", "### The floor: the same chain with the subject's own rates (a perfect solve)", "",
                  "Each rate-defined subject's own body and motion rates and arm scales, built, rendered and "
                  "measured exactly as above (the mean over the same start phases). What remains is what the measurement reads differently on two "
                  "renders of the same walk (the pixel grid, the frames sampled, the walk time-scaled to the "
                  "measured period and stride): no solver can do better than this.", "",
                  ] + _difference_table(own_rows, "own_compare")
        floor_rows = [r for r in own_rows if "against_floor" in r]
        if floor_rows:
            lines += ["", "### The character against the floor (not judged)", "",
                      "Character − floor, both over the same start phases: what the solve and the transfer "
                      "to the character add beyond the chain itself (the marks apply the same targets).", ""] + _difference_table(floor_rows, "against_floor")
    if not results.get("floor"):
        lines += ["", "The floor (each rate-defined subject built with its own rates: what no solver can beat) "
                  "is run with `python3 build.py bench --floor`."]
    lines += ["", f"Inside the range: {results['inside_count']} subject(s); "
              f"**{'PASS' if results['inside_pass'] else 'FAIL'}** (every judged feature within target).", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    print(markdown(run(quick="--quick" in sys.argv, floor="--floor" in sys.argv)))
