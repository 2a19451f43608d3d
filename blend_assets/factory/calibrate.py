"""Camera calibration: the standard average walk, measured in a virtual copy of a side camera.

``python3 build.py calibrate --camera camera.json --out calibration.json`` renders the
standard models' ``motion/average`` model (the Basis body walking the average motion, as the
table's row was measured) in the virtual studio with the side camera of ``camera.json``
(distance, focal length, image size, camera height, frame rate), :data:`CALIBRATION_WALKS`
times, each walk started a further ``1 / CALIBRATION_WALKS`` of a stride later, measures the
walks as a person is measured, and writes a :class:`gait_core.calibration.CameraCalibration`:
per arm-swing feature the ratio of what this camera reads to the table's row.  Solving with it
(``addon.pipeline.solve(..., calibration=...)``, ``--calibration`` of ``python -m addon.cli``,
the panel's *Calibration* file) refers a person's arm swing to the standard models' studio
first.

Six walks, not the table's three: one walk reads a sweep up to a third apart from the next
(where its half cycles fall near the picture's sides), and with three walks the closed-loop
benchmark's 25 fps, 3.2 m, 620 px studio got gains that left its character's left arm 3.7 %
off; with six, both arms came within 1.1 % (that benchmark then compared 3 walks a side).

Only the side view is rendered (the arm swing is a side-view feature): about 12 s a walk at
25 fps, under 40 s for the six on 2 cores.  The renders are cached under
``build_tmp/calibration/<set-up>/<walk>/``, each stamped with a digest of the camera, the
walk, the render sources and the package versions, so running it again only measures.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from pathlib import Path

from . import build

ROOT = build.ROOT
WORK_DIR = ROOT / "build_tmp" / "calibration"
CALIBRATION_MODEL = "motion/average"
VIEWS = ("side",)
# The StudioConfig fields a camera.json's side view sets (studio_overrides).
CAMERA_FIELDS = ("side_distance_m", "side_focal_px", "width_px", "height_px", "side_camera_height_m", "fps")
CALIBRATION_WALKS = 6   # 3 (the table's own) left one outlier walk in the gains: mix_a's studio read its arms 3.7 % off
# The files of a complete calibration render (render.json, written last, stamps its digest).
RENDER_FILES = ("side.mp4", "camera.json", "truth.json", "render.json")

__all__ = ["studio_overrides", "is_studio_camera", "calibration_jobs", "calibrate", "main"]


def studio_overrides(camera, *, source: str = "camera") -> dict:
    """The virtual studio's settings (``StudioConfig`` fields) that copy ``camera``'s side view.

    Parameters
    ----------
    camera : gait_core.CameraSetup
    source : str
        What the errors name (the camera file).

    Raises
    ------
    gait_core.CameraParameterError
        No side camera, or an image size the studio cannot render (H.264 needs even sizes).
    """
    from gait_core.errors import CameraParameterError

    side = camera.side
    if side is None:
        raise CameraParameterError("has no side camera; the calibration copies the side camera.",
                                   source=source, hint='Add a "side" entry (distance_m, focal_px, ...).')
    overrides = {"side_distance_m": float(side.distance_m), "side_focal_px": float(side.focal_px)}
    if side.width_px is not None and side.height_px is not None:
        if side.width_px % 2 or side.height_px % 2:
            raise CameraParameterError(f"the side image is {side.width_px}×{side.height_px}; the virtual "
                                       "studio renders even sizes only.", source=source,
                                       hint="Give the size of the videos the camera records.")
        overrides.update(width_px=int(side.width_px), height_px=int(side.height_px))
    if side.camera_height_m is not None:
        overrides["side_camera_height_m"] = float(side.camera_height_m)
    if side.fps is not None:
        overrides["fps"] = float(side.fps)
    return overrides


def is_studio_camera(overrides: dict) -> bool:
    """The side camera these studio settings describe is the standard models' studio's own
    (a calibration would measure gains of 1 and add only its walks' noise)."""
    from .studio_config import StudioConfig

    here, studio = StudioConfig(**dict(overrides)), StudioConfig()
    return all(getattr(here, name) == getattr(studio, name) for name in CAMERA_FIELDS)


def calibration_jobs(walks: int = build.WALKS) -> list:
    """The calibration walks (:class:`blend_assets.factory.build.ModelJob`): the table's
    ``motion/average`` model, walk ``k`` of ``walks`` started ``(k - 1) / walks`` of a stride
    later (``walks = WALKS``: exactly the walks of the table's row)."""
    if isinstance(walks, bool) or not isinstance(walks, int) or walks < 1:
        raise ValueError(f"walks must be a whole number of at least 1, got {walks!r}")
    first = build.model_jobs([CALIBRATION_MODEL])[0]
    return [replace(first, walk=k, walks=None if walks == build.WALKS else walks) for k in range(1, walks + 1)]


def _render_digest(job, inputs: dict, overrides: dict) -> str:
    payload = {"model": build.render_digest(job, inputs), "studio": overrides, "views": list(VIEWS)}
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def _is_rendered(folder: Path, digest: str) -> bool:
    if not all((folder / name).is_file() for name in RENDER_FILES):
        return False
    try:
        return json.loads((folder / "render.json").read_text(encoding="utf-8")).get("render_sha256") == digest
    except ValueError:
        return False


def calibrate(camera_path, *, out=None, walks: int = CALIBRATION_WALKS, table_path=build.JSON_PATH,
              blend_path=build.BLEND_PATH, work_dir=WORK_DIR, jobs: int = 2, force: bool = False, log=print):
    """Render and measure the calibration walks for a camera; return (and write) the calibration.

    Parameters
    ----------
    camera_path : path
        The set-up's ``camera.json`` (its side view is copied).
    out : path, optional
        Write the calibration there (refuses to replace a file unless ``force``).
    walks : int
        Calibration walks, started evenly over a stride (:func:`calibration_jobs`).
    table_path, blend_path : path
        The standard models' table (its ``motion/average`` row is the reference) and the
        character ``.blend`` it was measured with.
    work_dir : path
        Render cache.
    jobs : int
        Walks rendered at once.
    force : bool
        Replace ``out`` if it exists.

    Returns
    -------
    gait_core.calibration.CameraCalibration
    """
    from gait_core import CameraSetup, combine_walks, measure_walk
    from gait_core.calibration import CALIBRATED_FEATURES, CameraCalibration
    from gait_core.errors import FeaturesFileError

    camera = CameraSetup.load(Path(camera_path))
    overrides = studio_overrides(camera, source=str(camera_path))
    if out is not None and Path(out).exists() and not force:
        from gait_core.errors import OutputFileError

        raise OutputFileError("exists already.", source=str(out), hint="Choose another --out, or pass --force.")
    try:
        table = json.loads(Path(table_path).read_text(encoding="utf-8"))
        reference = table["motion"][CALIBRATION_MODEL.split("/", 1)[1]]
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise FeaturesFileError(f"has no readable motion/average row ({type(error).__name__}: {error}).",
                                source=str(table_path), hint="Rebuild it with: python3 build.py assets") from None
    inputs = build.input_fingerprints()
    # One folder per camera set-up; each walk's render is stamped with its own digest.
    setup = hashlib.sha256(json.dumps({"studio": overrides, "views": list(VIEWS)}, sort_keys=True).encode())
    folders = []
    pending = []
    for job in calibration_jobs(walks):
        digest = _render_digest(job, inputs, overrides)
        folder = Path(work_dir) / setup.hexdigest()[:12] / job.key
        folders.append(folder)
        if not _is_rendered(folder, digest):
            pending.append((job, folder, digest))
    if pending:
        log(f"rendering {len(pending)} calibration walk(s), {min(jobs, len(pending))} at a time, in {Path(work_dir)}")

    def render(item):
        job, folder, digest = item
        started = time.perf_counter()
        result = build._run_worker("render", {"job": job.to_dict(), "blend_path": str(Path(blend_path).absolute()),
                                              "out_dir": str(folder.absolute()), "frames_margin": 0,
                                              "studio_overrides": overrides, "views": list(VIEWS)}, folder)
        result["render_sha256"] = digest
        (folder / "render.json").write_text(json.dumps(result, indent=1, sort_keys=True) + "\n", encoding="utf-8")
        log(f"  {job.key}: rendered in {time.perf_counter() - started:.0f} s")

    with ThreadPoolExecutor(max_workers=max(1, min(jobs, len(pending) or 1))) as pool:
        list(pool.map(render, pending))
    walks = [measure_walk(side=folder / "side.mp4", camera=CameraSetup.load(folder / "camera.json")).features
             for folder in folders]
    here = combine_walks(walks, names=[f.parent.name + "/" + f.name for f in folders])
    calibration = CameraCalibration.from_walks(
        here, reference, camera=camera.side.to_dict(),
        walks=[{name: getattr(walk, name) for name in CALIBRATED_FEATURES} for walk in walks],
        table_sha256=table.get("inputs_sha256"))
    if out is not None:
        calibration.save(out, force=force)
    return calibration


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python3 build.py calibrate", description=__doc__.splitlines()[0])
    parser.add_argument("--camera", required=True, type=Path, help="the set-up's camera.json")
    parser.add_argument("--out", required=True, type=Path, help="calibration file to write")
    parser.add_argument("--force", action="store_true", help="replace --out if it exists")
    parser.add_argument("--walks", type=int, default=CALIBRATION_WALKS,
                        help=f"calibration walks, started evenly over a stride (default {CALIBRATION_WALKS})")
    parser.add_argument("--jobs", type=int, default=2, help="walks rendered at once (default 2)")
    parser.add_argument("--work-dir", type=Path, default=WORK_DIR, help="render cache")
    return parser


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    from gait_core.errors import GaitInputError

    if args.jobs < 1 or args.walks < 1:
        print("error: --jobs and --walks must be at least 1", file=sys.stderr)
        return 2
    try:
        calibration = calibrate(args.camera, out=args.out, walks=args.walks, work_dir=args.work_dir, jobs=args.jobs,
                                force=args.force)
    except GaitInputError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except build.StandardModelError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    for name, gain in calibration.gains.items():
        print(f"  {name:<24} reads ×{gain:.3f} of the standard models' studio")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
