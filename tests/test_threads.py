"""A measurement keeps the math libraries to one thread while it runs, and gives back what was set."""
from __future__ import annotations

import json
import subprocess
import sys
import threading
from pathlib import Path

import cv2
import pytest

from gait_core import CameraSetup
from gait_core.pipeline import measure_walk
from gait_core.threads import blas_thread_counts, single_threaded

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "samples" / "studio_walk"


@pytest.fixture
def several_threads():
    """The libraries' thread counts as a user's process has them: more than one each."""
    counts = blas_thread_counts()
    if not counts or max(counts.values()) < 2:
        pytest.skip(f"no multi-threaded OpenBLAS in this process ({counts or 'none found'})")
    before_cv = cv2.getNumThreads()
    cv2.setNumThreads(2)
    yield counts, 2
    cv2.setNumThreads(before_cv)


def test_a_measurement_runs_its_math_libraries_on_one_thread_and_gives_them_back(several_threads):
    counts, cv_threads = several_threads
    seen = []

    def cancel():   # polled once per frame while the measurement runs
        seen.append((blas_thread_counts(), cv2.getNumThreads()))
        return False

    result = measure_walk(side=SAMPLE / "side.mp4", front=SAMPLE / "front.mp4",
                          camera=CameraSetup.load(SAMPLE / "camera.json"), cancel=cancel)
    assert result.features.height_m is not None
    assert len(seen) > 100
    assert all(set(blas.values()) == {1} and cv == 1 for blas, cv in seen)
    assert blas_thread_counts() == counts and cv2.getNumThreads() == cv_threads


def test_a_failed_measurement_gives_the_threads_back_too(several_threads, tmp_path):
    counts, cv_threads = several_threads
    broken = tmp_path / "side.mp4"
    broken.write_bytes(b"not a video")
    with pytest.raises(Exception):
        measure_walk(side=broken, camera=CameraSetup.load(SAMPLE / "camera.json"))
    assert blas_thread_counts() == counts and cv2.getNumThreads() == cv_threads


def test_measurements_in_two_threads_restore_the_counts_only_when_both_are_done(several_threads):
    counts, cv_threads = several_threads
    first_inside, second_inside, first_done = threading.Event(), threading.Event(), threading.Event()
    seen = {}

    def first():
        with single_threaded():
            first_inside.set()
            second_inside.wait(5)
        first_done.set()

    def second():
        first_inside.wait(5)
        with single_threaded():
            second_inside.set()
            first_done.wait(5)
            seen["after the first left"] = (blas_thread_counts(), cv2.getNumThreads())

    threads = [threading.Thread(target=first), threading.Thread(target=second)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(10)
    blas, cv = seen["after the first left"]
    assert set(blas.values()) == {1} and cv == 1
    assert blas_thread_counts() == counts and cv2.getNumThreads() == cv_threads


_LATE_LIBRARY = r"""
import json, os, sys
import cv2
from gait_core import CameraSetup
from gait_core.pipeline import measure_walk
from gait_core.threads import _openblas_libraries, blas_thread_counts


def mapped_openblas():   # the process's own account, not gait_core's
    with open("/proc/self/maps") as maps:
        return {os.path.basename(line.split()[-1]) for line in maps if "openblas" in line.lower()}


sample, = sys.argv[1:]
camera = CameraSetup.load(f"{sample}/camera.json")
measure_walk(side=f"{sample}/side.mp4", front=f"{sample}/front.mp4", camera=camera)
before = mapped_openblas()
import scs   # cvxpy's solver: a copy of OpenBLAS of its own, loaded after the first measurement
late = sorted(mapped_openblas() - before)
for _, _, setter in _openblas_libraries():
    setter(2)
set_to = blas_thread_counts()   # (a build limited to one thread stays at 1)
seen = []
measure_walk(side=f"{sample}/side.mp4", front=f"{sample}/front.mp4", camera=camera,
             cancel=lambda: seen.append(blas_thread_counts()) and False)
print(json.dumps({"late": late, "set_to": set_to, "inside": seen[len(seen) // 2], "after": blas_thread_counts()}))
"""


def test_a_library_loaded_after_the_first_measurement_is_limited_too():
    done = subprocess.run([sys.executable, "-c", _LATE_LIBRARY, str(SAMPLE)], capture_output=True, text=True,
                          cwd=ROOT, timeout=300)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.strip().splitlines()[-1])
    if not report["late"]:
        pytest.skip("scs brings no OpenBLAS of its own here")
    assert set(report["late"]) <= set(report["inside"]), report
    assert set(report["inside"].values()) == {1}, report
    assert report["after"] == report["set_to"], report
