"""Measuring a walk from the panel's inputs, in a background thread.

Three steps, split by thread:

1. :func:`request_from_settings` (main thread) turns ``scene.gait_character`` into a
   :class:`MeasureRequest` of plain values (absolute paths, a ``CameraSetup``) and checks what
   can be checked cheaply: the videos exist, the camera numbers are plausible, the output
   files do not exist (unless *Overwrite*).  Bad input raises gait_core's typed errors.
2. :func:`run_measurement` (worker thread, no ``bpy``) calls gait_core's measurement with a
   ``progress`` callback that also carries the cancel request, then writes the features JSON
   and the measurement sheet together, all or nothing (``gait_core.features.write_files_atomic``).
   Nothing is written before the measurement is complete, so cancelling leaves no files, and
   a failed write (full disk, read-only folder) leaves neither file.
3. :class:`MeasureSession` (main thread) starts the job, copies its progress into the scene
   on every :meth:`MeasureSession.step`, and stores the result JSON in the scene at the end.

:func:`measure_to_files` is the measurement step itself, shared with ``addon.pipeline.measure``.
"""
from __future__ import annotations

import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from . import core, jobs, paths, results

__all__ = ["MeasureRequest", "MeasureOutcome", "MeasureSession", "StepResult", "request_from_settings",
           "run_measurement", "measure_to_files", "measure_backend", "key_from_settings", "camera_from_settings"]


@dataclass(frozen=True)
class MeasureRequest:
    """Everything the worker needs, as plain values (picklable, no ``bpy``)."""

    side: Path | None
    front: Path | None
    side_background: Path | None
    front_background: Path | None
    camera: Any                      # gait_core.camera.CameraSetup
    key: Any                         # "auto" | "green" | "blue" | "none" | (B, G, R)
    key_tolerance: float | None
    fps: float | None
    features_path: Path
    sheet_path: Path
    overwrite: bool = False


@dataclass
class MeasureOutcome:
    """What the worker returns: the features and the files it wrote."""

    features: Any                    # gait_core.GaitFeatures
    features_path: Path
    sheet_path: Path | None
    summary: str = ""
    warnings: list[str] = field(default_factory=list)


# ------------------------------------------------------------------ settings -> request
def key_from_settings(settings):
    """The chroma-key option in gait_core's form (``"auto"`` ... or ``(B, G, R)`` 0–255)."""
    mode = settings.key_mode
    if mode == 'CUSTOM':
        red, green, blue = (min(max(float(c), 0.0), 1.0) for c in settings.key_colour[:3])
        # gait_core (OpenCV) orders channels B, G, R; the colour picker gives R, G, B.
        return (round(blue * 255), round(green * 255), round(red * 255))
    return mode.lower()


def camera_from_settings(settings, *, side: bool, front: bool):
    """A ``CameraSetup`` from the camera file or the panel's numbers."""
    camera = core.gait_core().camera
    camera_file = paths.abspath(settings.camera_file)
    if camera_file is not None:
        return camera.CameraSetup.load(camera_file)
    fps = float(settings.fps) if settings.fps > 0 else None
    side_view = camera.ViewCamera(distance_m=float(settings.side_distance_m),
                                  focal_px=float(settings.focal_px), fps=fps) if side else None
    front_view = camera.ViewCamera(distance_m=float(settings.front_distance_m),
                                   focal_px=float(settings.focal_px), fps=fps) if front else None
    return camera.CameraSetup(side=side_view, front=front_view)


def _existing_file(path: Path | None, *, what: str, hint: str) -> Path | None:
    if path is None:
        return None
    errors = core.gait_core().errors
    if not path.exists():
        raise errors.InputFileError(f"{what} not found.", source=str(path), hint=hint)
    if not (path.is_file() or path.is_dir()):
        raise errors.InputFileError(f"{what} is not a file or a folder of frames.", source=str(path), hint=hint)
    return path


def request_from_settings(settings) -> MeasureRequest:
    """Check the panel's inputs and freeze them into a :class:`MeasureRequest` (main thread)."""
    errors = core.gait_core().errors
    side = _existing_file(paths.abspath(settings.side_video), what="side video",
                          hint="Pick the side-view walk video in the Inputs panel.")
    front = _existing_file(paths.abspath(settings.front_video), what="front video",
                           hint="Pick the front-view walk video in the Inputs panel, or clear it.")
    if side is None and front is None:
        raise errors.InputFileError("no video to measure.", source="Inputs",
                                    hint="Pick a side-view (and a front-view) walk video.")
    side_background = _existing_file(paths.abspath(settings.side_background), what="side background clip",
                                     hint="Pick the empty-scene clip of the side camera, or clear it.")
    front_background = _existing_file(paths.abspath(settings.front_background), what="front background clip",
                                      hint="Pick the empty-scene clip of the front camera, or clear it.")
    camera = camera_from_settings(settings, side=side is not None, front=front is not None)
    if settings.fps < 0:
        raise errors.CameraParameterError(f"fps must be 0 (from the video) or positive, got {settings.fps!r}.",
                                          source="camera", hint="Set FPS to 0 to use the video's frame rate.")
    folder = paths.output_dir(settings)
    stem = paths.safe_stem((settings.output_name or "").strip() or (side or front).stem)
    features_path = paths.check_writable(folder / f"{stem}.features.json", overwrite=settings.overwrite)
    sheet_path = paths.check_writable(folder / f"{stem}.sheet.png", overwrite=settings.overwrite)
    return MeasureRequest(
        side=side, front=front, side_background=side_background, front_background=front_background,
        camera=camera, key=key_from_settings(settings),
        key_tolerance=float(settings.key_tolerance) if settings.key_tolerance > 0 else None,
        fps=float(settings.fps) if settings.fps > 0 else None,
        features_path=features_path, sheet_path=sheet_path, overwrite=bool(settings.overwrite))


# ------------------------------------------------------------------ worker
def measure_backend() -> Callable:
    """gait_core's measurement function (``gait_core.pipeline.measure_walk``).

    Imported in the worker thread on first use (cv2 / scipy take a second or two), so the
    UI never waits for it.
    """
    return core.gait_core_module("pipeline").measure_walk


def measure_to_files(*, side, front, camera, features_path: Path | None = None, sheet_path: Path | None = None,
                     force: bool = False, progress: Callable | None = None, cancel: Callable | None = None,
                     backend: Callable | None = None, **options):
    """Measure a walk and write its features and sheet, both or neither (no ``bpy``).

    The one measurement step of the panel (in a worker thread) and of ``addon.pipeline``.

    Parameters
    ----------
    side, front : Path or None
        The walk videos (or frame folders).
    camera : gait_core.camera.CameraSetup
    features_path, sheet_path : Path, optional
        Where to write ``gait-features/1`` JSON and the sheet PNG (None: not written).
    force : bool
        Replace existing files.
    progress : callable(fraction, stage), optional
    cancel : callable() -> bool, optional
        Polled by the measurement; checked once more before anything is written.
    backend : callable, optional
        The measurement function (default :func:`measure_backend`).
    **options
        ``key``, ``key_tolerance``, ``fps``, ``side_background``, ``front_background``.

    Returns
    -------
    (result, sheet_written, notes)
        The ``gait_core.Measurement`` (or None when cancelled before writing), the sheet's
        path if it was written, and notes for the user (a sheet that could not be drawn).
    """
    backend = backend or measure_backend()
    result = backend(side=side, front=front, camera=camera, progress=progress, cancel=cancel, **options)
    gait_features = core.gait_core().GaitFeatures
    # A stand-in backend may return bare features: there is no sheet to draw then.
    features = result if isinstance(result, gait_features) else getattr(result, "features", None)
    if not isinstance(features, gait_features):
        raise TypeError(f"the measurement returned {type(result).__name__}, not a Measurement")
    # Last chance to stop: from here on the files are written completely or not at all.
    if cancel is not None and cancel():
        return None, None, []
    notes: list[str] = []
    payloads = {}
    sheet_written = None
    if sheet_path is not None and features is not result:
        from .sheet import sheet_png

        try:
            payloads[Path(sheet_path)] = sheet_png(result)
            sheet_written = Path(sheet_path)
        except Exception as error:  # a broken sheet must not cost the user the measurement
            print(f"Gait Character: the measurement sheet failed\n{traceback.format_exc()}")
            notes.append(f"measurement sheet not written ({type(error).__name__}: {error}).")
    if features_path is not None:
        payloads[Path(features_path)] = features.to_json().encode("utf-8")
    if payloads:
        # Features and sheet together, all or nothing (a full disk leaves neither behind).
        core.gait_core_module("features").write_files_atomic(payloads, force=force)
    return result, sheet_written, notes


def run_measurement(request: MeasureRequest, progress: Callable, is_cancelled: Callable, *,
                    backend: Callable | None = None) -> MeasureOutcome | None:
    """Measure and write the outputs of the panel's request (worker thread; never touches ``bpy``).

    Parameters
    ----------
    request : MeasureRequest
    progress : callable
        ``progress(fraction, stage)``; raises ``MeasurementCancelled`` after a cancel request.
    is_cancelled : callable
        ``() -> bool``, passed to the measurement as ``cancel``.
    backend : callable, optional
        The measurement function; default :func:`measure_backend`.

    Returns
    -------
    MeasureOutcome, or None when cancelled before anything was written.
    """
    progress(0.0, "starting")
    result, sheet_path, notes = measure_to_files(
        side=request.side, front=request.front, camera=request.camera, features_path=request.features_path,
        sheet_path=request.sheet_path, force=request.overwrite, progress=progress, cancel=is_cancelled,
        backend=backend, side_background=request.side_background, front_background=request.front_background,
        key=request.key, key_tolerance=request.key_tolerance, fps=request.fps)
    if result is None:
        return None
    progress(1.0, "results written")
    features = getattr(result, "features", result)
    summary = result.summary() if callable(getattr(result, "summary", None)) else ""
    return MeasureOutcome(features=features, features_path=request.features_path,
                          sheet_path=sheet_path, summary=summary, warnings=[*features.warnings, *notes])


# ------------------------------------------------------------------ main-thread session
@dataclass(frozen=True)
class StepResult:
    """What one :meth:`MeasureSession.step` found: the state and what to tell the user."""

    state: str                      # jobs.RUNNING / FINISHED / CANCELLED / FAILED
    level: str = 'INFO'             # report level for the final message
    message: str = ""


class MeasureSession:
    """One measurement of one scene, driven from the main thread.

    ``MeasureSession.start(scene)`` checks the inputs and starts the worker; each ``step``
    (a modal timer tick, or a loop in ``execute``) copies the progress into
    ``scene.gait_character`` and, when the worker has ended, stores the result and says
    what to report.
    """

    def __init__(self, scene_name: str, job: jobs.BackgroundJob, request: MeasureRequest):
        self.scene_name = scene_name
        self.job = job
        self.request = request

    @classmethod
    def start(cls, scene, *, backend: Callable | None = None) -> "MeasureSession":
        settings = scene.gait_character
        existing = jobs.active(scene.name)
        if existing is not None and not existing.done:
            raise core.gait_core().errors.GaitInputError(
                "a measurement is running already.", source=scene.name,
                hint="Wait for it, or press Cancel in the Measure panel.")
        request = request_from_settings(settings)

        def target(progress, is_cancelled):
            return run_measurement(request, progress, is_cancelled, backend=backend)

        job = jobs.BackgroundJob(target, name=f"gait-measure-{scene.name}")
        jobs.start(scene.name, job)
        settings.progress = 0.0
        settings.status = "Measuring…"
        return cls(scene.name, job, request)

    def cancel(self) -> None:
        self.job.cancel()

    def step(self, *, wait_s: float = 0.0) -> StepResult:
        """Sync progress into the scene; when the job has ended, collect it (main thread)."""
        import bpy

        if wait_s > 0:
            self.job.wait(wait_s)
        snap = self.job.snapshot()
        scene = bpy.data.scenes.get(self.scene_name)
        settings = scene.gait_character if scene is not None else None
        if snap.state == jobs.RUNNING:
            if settings is not None:
                settings.progress = snap.fraction
                stage = snap.stage or "measuring"
                settings.status = f"Cancelling… ({stage})" if snap.cancel_requested else f"{stage[:1].upper()}{stage[1:]}"
            return StepResult(jobs.RUNNING)
        jobs.forget(self.scene_name, self.job)
        return self._collect(snap, settings)

    def _collect(self, snap: jobs.JobSnapshot, settings) -> StepResult:
        outcome = self.job.result
        if snap.state == jobs.FINISHED and outcome is not None:
            if settings is None:
                return StepResult(jobs.FINISHED, 'WARNING',
                                  f"measured, but scene {self.scene_name!r} is gone; features are in "
                                  f"{outcome.features_path}")
            results.store_features(settings, outcome.features, features_path=str(outcome.features_path),
                                   sheet_path=str(outcome.sheet_path or ""))
            settings.progress = 1.0
            settings.status = f"Measured in {snap.elapsed_s:.1f} s"
            written = outcome.features_path.name + (f" and {outcome.sheet_path.name}" if outcome.sheet_path else "")
            count = len(outcome.warnings)
            warning = f"; {count} warning{'s' if count != 1 else ''}, first: {outcome.warnings[0]}" if count else ""
            return StepResult(jobs.FINISHED, 'WARNING' if outcome.warnings else 'INFO',
                              f"Measured {written} in {outcome.features_path.parent}{warning}")
        if settings is not None:
            settings.progress = 0.0
        if snap.state in (jobs.CANCELLED, jobs.FINISHED):
            if settings is not None:
                settings.status = "Cancelled"
            return StepResult(jobs.CANCELLED, 'INFO', "Measurement cancelled; nothing was written")
        error = self.job.error
        from .wording import in_panel_words

        message = in_panel_words(core.error_message(error))
        if not isinstance(error, core.user_errors()):
            # A bug, not the user's fault: keep the traceback on the console for the report.
            print(f"Gait Character: measurement failed\n{self.job.error_traceback}")
            message = f"Measurement failed ({type(error).__name__}: {message}); details on the console"
        if settings is not None:
            settings.status = "Failed"
        return StepResult(jobs.FAILED, 'ERROR', message)
