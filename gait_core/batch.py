"""Measure many walks: one worker process per core, each kept to a core of its own.

A measurement is sequential work on one core (:func:`gait_core.measure_walk`), so a batch (a
kiosk's visitors, a folder of recordings) is measured fastest by one process per core, each
pinned to a core so that the workers' threads do not compete (:func:`measure_many`).  The
workers are fresh interpreters (``python -m gait_core._batch_worker``), neither forked (a fork
copies OpenCV's thread pool in whatever state it is) nor started by :mod:`multiprocessing`
(whose spawn re-imports the caller's script).  Why, in full: ``docs/method_notes.md``
(*gait_core.batch*).

>>> from gait_core.batch import Walk
>>> Walk(side="visitor_0001/side.mp4", front="visitor_0001/front.mp4").name
'visitor_0001'
"""
from __future__ import annotations

import os
import pickle
import queue
import signal
import subprocess
import sys
import threading
import time
import traceback
from collections import deque
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable, Iterable, Iterator

from .camera import CameraSetup
from .errors import GaitInputError, InputFileError, MeasurementCancelled
from .features import GaitFeatures

__all__ = ["Walk", "WalkResult", "measure_many", "walk_from_folder", "default_workers"]

# What a walk folder may hold (walk_from_folder), by file name without its extension.
VIDEO_SUFFIXES = (".mp4", ".mov", ".avi", ".mkv", ".m4v", ".webm", ".mpg", ".mpeg")


@dataclass(frozen=True)
class Walk:
    """One walk to measure: the recordings and, optionally, their own camera set-up.

    Attributes
    ----------
    side, front : path or None
        Side-view and front-view recordings (video file or frame folder); at least one.
    side_background, front_background : path or None
        Empty-scene clips for background subtraction (see :func:`gait_core.measure_walk`).
    camera : CameraSetup or None
        This walk's cameras; None: the batch's ``camera``.
    name : str
        Shown in reports and used for output file names; default: the folder of the first
        recording.
    """

    side: str | os.PathLike | None = None
    front: str | os.PathLike | None = None
    side_background: str | os.PathLike | None = None
    front_background: str | os.PathLike | None = None
    camera: CameraSetup | None = None
    name: str = field(default="")

    def __post_init__(self):
        if not self.name:
            first = self.side if self.side is not None else self.front
            object.__setattr__(self, "name", Path(first).parent.name or Path(first).stem if first else "walk")


@dataclass(frozen=True)
class WalkResult:
    """The outcome of one walk of a batch.

    Attributes
    ----------
    index : int
        Position of the walk in the batch.
    walk : Walk
    features : GaitFeatures or None
        None when the walk could not be measured.
    error : str or None
        Why not: the one-line message of the input error (file, problem, hint).
    seconds : float
        Wall time of the measurement in its worker, seconds.
    details : str or None
        For an internal error (a bug in gait_core, not in the input): its traceback, for
        the bug report.
    """

    index: int
    walk: Walk
    features: GaitFeatures | None
    error: str | None
    seconds: float
    details: str | None = None

    @property
    def ok(self) -> bool:
        """The walk was measured (``features`` is set)."""
        return self.features is not None


def default_workers() -> int:
    """The CPU cores this process may run on (its affinity mask where the OS has one).

    Returns
    -------
    int
        At least 1.
    """
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):   # not on Linux
        return max(1, os.cpu_count() or 1)


def walk_from_folder(folder: str | os.PathLike, *, camera: CameraSetup | None = None) -> Walk:
    """The walk recorded in ``folder``.

    Parameters
    ----------
    folder : str or os.PathLike
        Holds ``side.<video>`` and/or ``front.<video>`` (mp4, mov, avi, mkv, ...), optionally
        ``side_background.<video>`` / ``front_background.<video>`` and a ``camera.json``.
    camera : CameraSetup, optional
        The cameras of a folder without its own ``camera.json`` (which takes precedence).

    Returns
    -------
    Walk

    Raises
    ------
    InputFileError
        The folder is missing or holds neither a side nor a front recording.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise InputFileError("is not a folder." if folder.exists() else "folder not found.", source=str(folder),
                             hint="Give folders that hold side.mp4 and/or front.mp4.")

    def find(stem):
        found = sorted(p for p in folder.iterdir() if p.stem == stem and p.suffix.lower() in VIDEO_SUFFIXES)
        return found[0] if found else None

    side, front = find("side"), find("front")
    if side is None and front is None:
        raise InputFileError("holds no side.<video> or front.<video> recording.", source=str(folder),
                             hint="Name the recordings side.mp4 and front.mp4 (any video format).")
    own_camera = folder / "camera.json"
    if own_camera.is_file():
        camera = CameraSetup.load(own_camera)
    return Walk(side=side, front=front, side_background=find("side_background"),
                front_background=find("front_background"), camera=camera, name=folder.name)


# --------------------------------------------------------------------------- workers

def _measure_one(job) -> WalkResult:
    index, walk, options = job
    from .pipeline import measure_walk

    started = time.perf_counter()
    try:
        measured = measure_walk(side=walk.side, front=walk.front, camera=walk.camera,
                                side_background=walk.side_background, front_background=walk.front_background,
                                **options)
    except GaitInputError as error:
        return WalkResult(index, walk, None, error.message, time.perf_counter() - started)
    except Exception as error:   # a bug in gait_core: reported with the walk, the batch goes on
        return WalkResult(index, walk, None, f"internal error ({type(error).__name__}: {error}); "
                          "please report it with this walk's files.", time.perf_counter() - started,
                          details=traceback.format_exc())
    return WalkResult(index, walk, measured.features, None, time.perf_counter() - started)


def worker_main(argv: list[str]) -> int:
    """A worker process (``python -m gait_core._batch_worker [--core K]``).

    Pickled jobs in on stdin, pickled :class:`WalkResult` s out on the original stdout
    (anything printed goes to stderr), until stdin closes.

    Parameters
    ----------
    argv : list of str
        ``[]`` or ``["--core", K]``: pin the process to core ``K`` first.

    Returns
    -------
    int
        The exit code, 0.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # Ctrl-C is the parent's to handle
    if len(argv) == 2 and argv[0] == "--core" and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {int(argv[1])})    # before any library starts a thread
    results = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    jobs = sys.stdin.buffer
    from . import pipeline  # noqa: F401  (imported while the parent is still starting the others)

    pickle.dump(_READY, results)
    results.flush()
    while True:
        try:
            job = pickle.load(jobs)
        except EOFError:
            return 0
        pickle.dump(_measure_one(job), results)
        results.flush()


_READY = "gait_core batch worker ready"   # a worker's first word: it started
_FAILED_TO_START = object()


class _Worker:
    """One worker process, fed one job at a time; a reader thread hands its results (None:
    it died) to the batch's queue."""

    def __init__(self, core: int | None, results: queue.Queue):
        here = Path(__file__).resolve().parents[1]
        path = [str(here)] + [p for p in sys.path if p and p != str(here)]
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(path))
        command = [sys.executable, "-m", "gait_core._batch_worker"] + ([] if core is None else ["--core", str(core)])
        self.core = core
        self.job = None
        self.process = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env)
        threading.Thread(target=self._read, args=(results,), daemon=True).start()

    def _read(self, results: queue.Queue) -> None:
        try:
            started = pickle.load(self.process.stdout) == _READY
        except Exception:
            started = False
        if not started:
            results.put((self, _FAILED_TO_START))
            return
        while True:
            try:
                result = pickle.load(self.process.stdout)
            except Exception:   # end of file (the process died or was stopped), or garbage
                results.put((self, None))
                return
            results.put((self, result))

    def give(self, job) -> None:
        self.job = job
        try:
            pickle.dump(job, self.process.stdin)
            self.process.stdin.flush()
        except (BrokenPipeError, OSError):
            pass   # it died: its reader reports that

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
        try:
            self.process.stdin.close()
        except OSError:
            pass
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()


def measure_many(walks: Iterable[Walk], *, camera: CameraSetup | None = None, workers: int | None = None,
                 pin_workers: bool = True, key="auto", key_tolerance: float | None = None,
                 fps: float | None = None, cancel: Callable[[], bool] | None = None) -> Iterator[WalkResult]:
    """Measure many walks in parallel, one worker process per core; results in walk order.

    A walk that cannot be measured (a missing file, nobody in the video, ...) gives a
    result with its error message; the batch goes on.  So it does when a worker process
    dies (killed by the system, a crash in a native library): a fresh worker takes its
    place and measures its walk again; a walk whose worker dies twice is reported as
    failed.  Stopping the iteration early (or Ctrl-C) stops the workers.

    Parameters
    ----------
    walks : iterable of Walk
    camera : CameraSetup, optional
        The cameras of every walk that has none of its own.
    workers : int, optional
        Worker processes; default :func:`default_workers` (one per core).  1 measures in
        this process, one walk after another.
    pin_workers : bool
        Keep each worker process to a core of its own (Linux; elsewhere ignored).
    key, key_tolerance, fps
        As for :func:`gait_core.measure_walk`, for every walk.
    cancel : callable() -> bool, optional
        Polled between walks; returning True stops the workers and raises
        :class:`~gait_core.MeasurementCancelled`.

    Yields
    ------
    WalkResult
        One per walk, in the order of ``walks``.

    Examples
    --------
    >>> from pathlib import Path
    >>> import gait_core
    >>> from gait_core.batch import measure_many, walk_from_folder
    >>> sample = Path(gait_core.__file__).parents[1] / "samples" / "studio_walk"
    >>> walks = [walk_from_folder(sample)]   # side.mp4, front.mp4, camera.json
    >>> [(r.walk.name, round(r.features.height_m, 1)) for r in measure_many(walks, workers=1)]
    [('studio_walk', 1.8)]
    """
    jobs = [(index, walk if walk.camera is not None or camera is None else replace(walk, camera=camera),
             {"key": key, "key_tolerance": key_tolerance, "fps": fps})
            for index, walk in enumerate(walks)]
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise GaitInputError(f"workers must be 1 or more (got {workers}).", source="measure_many")
    if workers == 1 or len(jobs) <= 1:
        for job in jobs:
            if cancel is not None and cancel():
                raise MeasurementCancelled("the batch was cancelled.")
            yield _measure_one(job)
        return
    cores = sorted(os.sched_getaffinity(0)) if pin_workers and hasattr(os, "sched_setaffinity") else None
    results: queue.Queue = queue.Queue()
    workers = [_Worker(None if cores is None else cores[k % len(cores)], results)
               for k in range(min(workers, len(jobs)))]
    idle, pending = list(workers), deque(jobs)
    retried: set = set()
    done: dict = {}
    next_index = 0
    try:
        while next_index < len(jobs):
            while idle and pending:
                idle.pop().give(pending.popleft())
            worker, result = results.get()
            if worker not in workers:
                continue   # a replaced worker's last word
            if result is _FAILED_TO_START:
                raise RuntimeError("gait_core's batch worker could not start (`python -m gait_core._batch_worker` "
                                   f"with {sys.executable}, exit code {worker.process.wait()}); its error, if "
                                   "it printed one, is above.  Check that this Python can import gait_core and "
                                   "its dependencies, or measure with workers=1.")
            if result is None:
                # The process died (killed by the system, a crash in a native library): a
                # fresh one takes its place, and its walk gets a second try; a walk that
                # kills its worker twice is reported as failed.
                job = worker.job
                worker.stop()
                replacement = _Worker(worker.core, results)
                workers[workers.index(worker)] = replacement
                idle.append(replacement)
                if job is not None and job[0] not in done:
                    if job[0] in retried:
                        done[job[0]] = WalkResult(job[0], job[1], None, "the process measuring this walk died "
                                                  "twice (killed by the system, or a crash in a video decoder "
                                                  "or math library).", 0.0)
                    else:
                        retried.add(job[0])
                        pending.appendleft(job)
            else:
                worker.job = None
                done[result.index] = result
                idle.append(worker)
            while next_index in done:
                if cancel is not None and cancel():
                    raise MeasurementCancelled("the batch was cancelled.")
                yield done.pop(next_index)
                next_index += 1
    finally:   # also when the caller stops early, on Ctrl-C or on an error
        for worker in workers:
            worker.stop()
