"""Camera set-up study: how the side camera's placement and frame rate move the arm swing read.

The standard models are measured in the default studio (side camera 3.5 m from the walking
line, 560 px focal length at 640×480, 30 fps).  A kiosk's cameras stand elsewhere.  This
study renders one walk (the average motion on the Basis body) in several side-camera set-ups,
each at ``PHASES`` start phases (the walk started k / PHASES of a stride later, so its half
cycles fall elsewhere in the picture), and reads the arm swing of every render with
:func:`gait_core.measure_walk`.  What differs between the set-ups is the camera alone.

Two things change with the set-up:

- the walker's size in the picture (``focal × height / distance``, px), and
- how far off the optical axis the walker is still seen: the image's side at
  ``tan φ = (width / 2) / focal``; a half cycle's swept area depends strongly on the
  view angle (the arms beside the trunk shift against its outline, and the far arm comes out
  from behind it), so a camera that sees the walker further off the axis weighs more
  oblique half cycles in.

The set-ups pair these up: the same focal length at three distances and the same distance
at three focal lengths, plus two that keep the walker's size and change only the angle.

Frame rate: the 60 fps case of the accuracy benchmark (``mix_c``), when it is rendered, is
measured again on every 2nd, 3rd and 4th frame (each offset), which is the same walk filmed
at 30, 20 and 15 fps.

Not part of ``python3 build.py bench`` (42 renders, about 8 min on a cold cache here).
Run ``python -m benchmarks.study_camera``; it prints the tables and writes
``docs/camera_study.md``.  Renders are cached under ``build_tmp/bench/camera_study/``.
"""
from __future__ import annotations

import datetime as _dt
import sys
from pathlib import Path

import numpy as np

from . import bench_accuracy as acc

ROOT = Path(__file__).resolve().parents[1]
WORK = ROOT / "build_tmp" / "bench" / "camera_study"
OUT = ROOT / "docs" / "camera_study.md"
PHASES = 6
# (label, StudioConfig overrides of the side camera); the first is the standard models' studio.
SETUPS = (
    ("default: 3.5 m, 560 px", {}),
    ("3.5 m, 460 px", {"side_focal_px": 460}),
    ("3.5 m, 680 px", {"side_focal_px": 680}),
    ("2.9 m, 560 px", {"side_distance_m": 2.9}),
    ("4.25 m, 560 px", {"side_distance_m": 4.25}),
    ("2.9 m, 460 px", {"side_focal_px": 460, "side_distance_m": 2.9}),
    ("4.25 m, 680 px", {"side_focal_px": 680, "side_distance_m": 4.25}),
)
BASIS_HEIGHT_M = 1.70
DECIMATIONS = (1, 2, 3, 4)
FPS_CASE = "mix_c"


def _config(overrides: dict):
    from blend_assets.factory.studio_config import StudioConfig

    return StudioConfig(**overrides)


def _case_name(overrides: dict, phase: int) -> str:
    config = _config(overrides)
    slug = f"d{config.side_distance_m:g}_f{config.side_focal_px:g}".replace(".", "p")
    return f"camera_{slug}_p{phase}"


def cases() -> list:
    """The study's walks: every set-up at every start phase."""
    return [acc.StudioCase(name=_case_name(overrides, k), studio=dict(overrides), start_offset_strides=k / PHASES)
            for _label, overrides in SETUPS for k in range(PHASES)]


def _arms(features) -> tuple[float, float]:
    """Left and right arm swing (front + back), as the accuracy benchmark reads them."""
    values = acc.measured_values(features)
    return values["arm_swing_left"], values["arm_swing_right"]


def study_setups(*, log=print) -> list[dict]:
    folders = acc.ensure_renders(cases(), log=log, work=WORK)
    rows = []
    for label, overrides in SETUPS:
        config = _config(overrides)
        distance, focal = config.side_distance_m, config.side_focal_px
        walks = []
        for k in range(PHASES):
            folder = folders.get(_case_name(overrides, k))
            if folder is None:
                continue
            features = acc.measure_folder(folder).features
            walks.append(_arms(features))
        arms = np.array(walks, dtype=float).reshape(-1, 2)
        mean = arms.mean(axis=1)
        rows.append({"setup": label, "distance_m": distance, "focal_px": focal,
                     "walker_px": focal * BASIS_HEIGHT_M / distance,
                     "edge_tangent": config.width_px / 2 / focal, "walks": len(arms),
                     "left": arms[:, 0].tolist(), "right": arms[:, 1].tolist(),
                     "mean_px": float(mean.mean()) if len(mean) else None,
                     "se_px": float(mean.std(ddof=1) / np.sqrt(len(mean))) if len(mean) > 1 else None})
    return rows


def study_frame_rate(*, log=print) -> dict | None:
    """The 60 fps accuracy case read on every n-th frame (each offset); None if not rendered."""
    from gait_core import CameraSetup
    from gait_core.pipeline import measure_walk
    from gait_core.sources import open_frames

    case = next((c for c in acc.CASES if c.name == FPS_CASE), None)
    folder = None if case is None else acc.case_dir(case)
    if folder is None or not acc.is_rendered(folder):
        log(f"  {FPS_CASE} is not rendered (python3 build.py bench renders it): frame-rate table left out")
        return None

    def frames(path):
        with open_frames(path) as source:
            return np.array([image for _, image in source])

    side, front = frames(folder / "side.mp4"), frames(folder / "front.mp4")
    camera = CameraSetup.load(folder / "camera.json")
    fps = case.fps
    out = {"case": FPS_CASE, "describe": case.describe(), "rows": []}
    for step in DECIMATIONS:
        readings = []
        for offset in range(step):
            features = measure_walk(side=side[offset::step], front=front[offset::step], camera=camera,
                                    fps=fps / step).features
            readings.append((sum(_arms(features)) / 2, features.gait_period_frames))
        values = np.array(readings)
        out["rows"].append({"fps": fps / step, "frames_per_cycle": float(values[:, 1].mean()),
                            "readings_px": values[:, 0].tolist(), "mean_px": float(values[:, 0].mean())})
    return out


def markdown(setups: list[dict], frame_rate: dict | None) -> str:
    base = setups[0]["mean_px"] if setups and setups[0]["mean_px"] else None
    lines = ["# Camera set-up study: the arm swing read in other side-camera set-ups", "",
             f"Generated by `python -m benchmarks.study_camera` on "
             f"{_dt.datetime.now(_dt.timezone.utc).strftime('%Y-%m-%d')}; see that module for the method.  "
             f"One walk (the average motion, Basis body, {BASIS_HEIGHT_M:.2f} m) rendered at {PHASES} start "
             "phases in each side-camera set-up (640×480, 30 fps, camera 1 m high); arm swing = the mean of "
             "the two arms' front + back areas, GSV px; ± = standard error of the mean over the start phases.",
             "", "| side camera | walker in the picture | image side at tan φ | walks | arm swing | vs default |",
             "|---|---:|---:|---:|---:|---:|"]
    for row in setups:
        if row["mean_px"] is None:
            lines.append(f"| {row['setup']} | | | 0 | not rendered | |")
            continue
        versus = f"{100 * (row['mean_px'] / base - 1):+.1f} %" if base and row is not setups[0] else ""
        se = f" ± {row['se_px']:.1f}" if row["se_px"] is not None else ""
        lines.append(f"| {row['setup']} | {row['walker_px']:.0f} px | {row['edge_tangent']:.2f} | {row['walks']} | "
                     f"{row['mean_px']:.1f}{se} | {versus} |")
    lines += ["", "Each walk (left / right arm, GSV px):", ""]
    for row in setups:
        pairs = " · ".join(f"{a:.0f}/{b:.0f}" for a, b in zip(row["left"], row["right"]))
        lines.append(f"- {row['setup']}: {pairs}")
    if frame_rate is not None:
        top = frame_rate["rows"][0]["mean_px"]
        lines += ["", f"## Frame rate: `{frame_rate['case']}` ({frame_rate['describe']}) on every n-th frame", "",
                  "| frame rate | frames a cycle | readings (each offset) | mean | vs every frame |",
                  "|---:|---:|---|---:|---:|"]
        for row in frame_rate["rows"]:
            readings = " / ".join(f"{v:.0f}" for v in row["readings_px"])
            lines.append(f"| {row['fps']:g} fps | {row['frames_per_cycle']:.1f} | {readings} | {row['mean_px']:.1f} | "
                         f"{100 * (row['mean_px'] / top - 1):+.1f} % |")
    lines += ["", "## What to do about it", "",
              "Set the side camera up like the studio's, or calibrate the one you have: `python3 build.py calibrate "
              "--camera camera.json --out calibration.json` measures the standard average walk in a virtual copy of "
              "the camera (6 walks) and gives the solve per-sweep gains that refer a visitor's arm swing to the "
              "studio the standard models were measured in (`blend_assets/calibrate.py`; README, *Or calibrate the "
              "camera you have*)."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    setups = study_setups()
    frame_rate = study_frame_rate()
    text = markdown(setups, frame_rate)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(text, encoding="utf-8")
    print(text)
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
