"""Background jobs: a callable run in a worker thread with progress and cooperative cancel.

The worker never touches ``bpy`` (Blender data is not thread-safe): it gets plain Python
inputs and reports through :meth:`BackgroundJob.progress`, which is what the measurement's
``progress(fraction, stage)`` callback is bound to.  The main thread (the modal operator's
timer, or the blocking ``execute``) polls :meth:`BackgroundJob.snapshot` and copies the
numbers into the scene for the panel.

Cancelling sets a flag.  The job sees it at its next ``progress`` call (which then raises
``gait_core.errors.MeasurementCancelled``) or when it polls ``is_cancelled``; the measurement
writes its output files only after its last progress step, so a cancelled job leaves no
files behind.
"""
from __future__ import annotations

import threading
import time
import traceback
from dataclasses import dataclass
from typing import Any, Callable

__all__ = ["BackgroundJob", "JobSnapshot", "PENDING", "RUNNING", "FINISHED", "CANCELLED", "FAILED",
           "start", "active", "cancel", "cancel_all", "forget"]

PENDING, RUNNING, FINISHED, CANCELLED, FAILED = "PENDING", "RUNNING", "FINISHED", "CANCELLED", "FAILED"


@dataclass(frozen=True)
class JobSnapshot:
    """A consistent view of a job's state for the main thread."""

    state: str
    fraction: float
    stage: str
    elapsed_s: float
    cancel_requested: bool


def _cancelled_error():
    from .core import gait_core

    return gait_core().errors.MeasurementCancelled


class BackgroundJob:
    """Run ``target(progress, is_cancelled)`` in a daemon thread.

    Parameters
    ----------
    target : callable
        ``target(progress, is_cancelled) -> result``; ``progress(fraction, stage="")`` with
        ``fraction`` in [0, 1]; ``is_cancelled()`` -> bool.
    name : str
        Thread name (shows in debuggers and error messages).
    """

    def __init__(self, target: Callable[[Callable, Callable], Any], *, name: str = "gait-job"):
        self._target = target
        self._name = name
        self._lock = threading.Lock()
        self._cancel = threading.Event()
        self._done = threading.Event()
        self._thread: threading.Thread | None = None
        self._state = PENDING
        self._fraction = 0.0
        self._stage = ""
        self._started_at = 0.0
        self._ended_at: float | None = None
        self.result: Any = None
        self.error: BaseException | None = None
        self.error_traceback: str = ""

    # ----------------------------------------------------------- worker side
    def progress(self, fraction: float, stage: str = "") -> None:
        """Record progress; raises ``MeasurementCancelled`` once cancel was requested."""
        if self._cancel.is_set():
            raise _cancelled_error()("cancelled by the user")
        try:
            value = float(fraction)
        except (TypeError, ValueError):
            value = 0.0
        value = min(max(value, 0.0), 1.0) if value == value else 0.0  # NaN -> 0
        with self._lock:
            # The bar never runs backwards, even if a stage restarts its own count.
            self._fraction = max(self._fraction, value)
            if stage:
                self._stage = str(stage)

    def is_cancelled(self) -> bool:
        return self._cancel.is_set()

    def _run(self) -> None:
        cancelled_type = _cancelled_error()
        try:
            result = self._target(self.progress, self.is_cancelled)
        except cancelled_type:
            state = CANCELLED
        except BaseException as error:  # reported to the user by the main thread
            self.error = error
            self.error_traceback = traceback.format_exc()
            state = FAILED
        else:
            self.result = result
            state = CANCELLED if self._cancel.is_set() and result is None else FINISHED
        with self._lock:
            self._state = state
            if state == FINISHED:
                self._fraction = 1.0
            self._ended_at = time.perf_counter()
        self._done.set()

    # ------------------------------------------------------------- main side
    def start(self) -> "BackgroundJob":
        if self._thread is not None:
            raise RuntimeError(f"job {self._name} was started already")
        # Import gait_core (light) here, in the main thread, before the worker needs its
        # MeasurementCancelled type.
        _cancelled_error()
        with self._lock:
            self._state = RUNNING
            self._started_at = time.perf_counter()
        self._thread = threading.Thread(target=self._run, name=self._name, daemon=True)
        self._thread.start()
        return self

    def cancel(self) -> None:
        self._cancel.set()

    @property
    def done(self) -> bool:
        return self._done.is_set()

    def wait(self, timeout_s: float | None = None) -> bool:
        """Block until the job ends or ``timeout_s`` passes; True if it ended."""
        return self._done.wait(timeout_s)

    def snapshot(self) -> JobSnapshot:
        with self._lock:
            end = self._ended_at if self._ended_at is not None else time.perf_counter()
            return JobSnapshot(self._state, self._fraction, self._stage,
                               max(0.0, end - self._started_at) if self._started_at else 0.0,
                               self._cancel.is_set())


# ---------------------------------------------------------------- registry
# One job per key (the scene's name): the panel and the Cancel button find it here.
_ACTIVE: dict[str, BackgroundJob] = {}
_REGISTRY_LOCK = threading.Lock()


def start(key: str, job: BackgroundJob) -> BackgroundJob:
    """Start ``job`` as the active job of ``key``; refuses while another one is running."""
    with _REGISTRY_LOCK:
        running = _ACTIVE.get(key)
        if running is not None and not running.done:
            raise RuntimeError("busy")
        _ACTIVE[key] = job
    return job.start()


def active(key: str) -> BackgroundJob | None:
    """The job of ``key`` that is running, or finished but not yet collected."""
    with _REGISTRY_LOCK:
        return _ACTIVE.get(key)


def cancel(key: str) -> bool:
    """Ask the job of ``key`` to stop; True if there was a running job."""
    job = active(key)
    if job is None or job.done:
        return False
    job.cancel()
    return True


def forget(key: str, job: BackgroundJob | None = None) -> None:
    """Drop ``key``'s job from the registry (after its result was collected)."""
    with _REGISTRY_LOCK:
        if job is None or _ACTIVE.get(key) is job:
            _ACTIVE.pop(key, None)


def cancel_all(*, timeout_s: float = 5.0) -> list[str]:
    """Cancel every job and wait up to ``timeout_s`` in total; returns keys still running."""
    with _REGISTRY_LOCK:
        jobs = dict(_ACTIVE)
    for job in jobs.values():
        job.cancel()
    deadline = time.perf_counter() + timeout_s
    still_running = []
    for key, job in jobs.items():
        if not job.wait(max(0.0, deadline - time.perf_counter())):
            still_running.append(key)
    with _REGISTRY_LOCK:
        for key in jobs:
            if key not in still_running:
                _ACTIVE.pop(key, None)
    return still_running
